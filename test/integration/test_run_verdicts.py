"""Verdicts and summaries of whole runs over real DDS: a failed verdict exits 3, an interrupted run never passes,
and a run that fails (a node killed, nodes not ready) still writes summary.json saying what happened."""
import json
import re
import subprocess
import sys

import pytest
import yaml

from robust_control_ros.ros import bringup
from robust_control_ros.scenario import load_scenario

from .conftest import NodeProcess, start_run_until_recording

#: This file's own domain (the 50-59 range of test/integration), away from the node tests running beside it.
DOMAIN_ID = '56'


@pytest.fixture
def own_domain(ros_env, monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', DOMAIN_ID)
    return dict(ros_env, ROS_DOMAIN_ID=DOMAIN_ID)


@pytest.fixture
def node_processes(monkeypatch):
    """The node processes the runner starts, in order (the runner's own class, recorded as they start)."""
    started = []

    class Recorded(bringup.NodeProcess):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            started.append(self)

    monkeypatch.setattr(bringup, 'NodeProcess', Recorded)
    return started


def at_plant_time(monkeypatch, runspec, seconds, action):
    """Call ``action()`` once, when the run's plant time is ``seconds`` past the experiment's first progress row.

    The runner asks the runspec for its progress text with the newest plant row (stamp, t, ...) on every turn
    of its loop once the experiment began (with ``progress=True``); the hook watches that row's plant time.
    """
    progress_text = runspec.progress_text
    state = {'t0': None, 'done': False}

    def watching(scenario, row):
        state['t0'] = row[1] if state['t0'] is None else state['t0']
        if not state['done'] and row[1] - state['t0'] >= seconds:
            state['done'] = True
            action()
        return progress_text(scenario, row)

    monkeypatch.setattr(runspec, 'progress_text', watching)


def _failed(summary):
    return [c['criterion'] for c in summary['criteria'] if not c['passed']]


@pytest.mark.slow
def test_a_barrier_run_above_its_current_rating_fails_its_verdict_and_exits_3(own_domain, tmp_path):
    """barrier_open with a rating i_aM of 1 A, which the opening draws many times over: the run completes,
    the current criterion fails, ``robust-control run`` prints the verdict and exits 3 (it exited 0)."""
    path = tmp_path / 'barrier_low_rating.yaml'
    path.write_text(yaml.safe_dump({'extends': 'barrier_open', 'name': 'barrier_low_rating',
                                    'description': 'barrier_open rated 1 A', 'params': {'i_aM': 1.0}}))
    out = tmp_path / 'run'
    result = subprocess.run([sys.executable, '-m', 'robust_control_ros.cli', 'run', str(path), '--out', str(out),
                             '--quiet'], env=own_domain, capture_output=True, text=True, timeout=600)
    assert result.returncode == 3, result.stderr
    assert 'Traceback' not in result.stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['passed'] is False and 'error' not in summary and summary['interrupted'] is False
    current = next(c for c in summary['criteria'] if c['criterion'].startswith('max period-mean current'))
    assert current['passed'] is False and current['value'] > 1.0
    assert current['criterion'] in _failed(summary)
    assert 'max period-mean current <= i_aM = 1 A' in result.stdout
    assert result.stdout.rstrip().splitlines()[-1].startswith('scenario: FAIL')


@pytest.mark.slow
def test_a_controller_killed_during_the_opening_leaves_a_summary_naming_it(own_domain, tmp_path, monkeypatch,
                                                                           node_processes):
    """SIGKILL to barrier_controller 1 s of plant time into the opening: the run stops with RunError as before,
    and now writes summary.json first: not passed, the error naming the node and its exit status, the
    partial opening summarised from the bag (no summary.json was written)."""
    from robust_control_ros.barrier import runspec

    def kill_controller():
        controller = next(p for p in node_processes if p.name == 'barrier_controller')
        controller.process.kill()

    at_plant_time(monkeypatch, runspec, 1.0, kill_controller)
    out = tmp_path / 'run'
    with pytest.raises(bringup.RunError, match='node barrier_controller exited with status -9') as raised:
        bringup.run_scenario(load_scenario('barrier_open'), out, progress=True, env=own_domain)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary == json.loads(json.dumps(raised.value.summary))
    assert summary['passed'] is False and summary['interrupted'] is False
    assert summary['error'].startswith('node barrier_controller exited with status -9')
    assert summary['node_exit_status']['barrier_controller'] == -9
    assert summary['verdict_reason'].startswith('the run failed: node barrier_controller exited with status -9')
    assert summary['messages']['/barrier/plant_state'] > 50           # what the bag holds is summarised
    assert summary['metrics']['periods'] > 50
    assert 'opening completed: last active t_ref >= 4.98 s' in _failed(summary)


def test_nodes_that_are_not_ready_in_time_leave_a_summary_saying_so(own_domain, tmp_path, monkeypatch):
    """The start-up wait runs out (here after 1 s, before the nodes are up): RunError as before, and a
    summary.json with passed false and the error (none was written)."""
    monkeypatch.setattr(bringup, 'STARTUP_TIMEOUT_S', 1.0)
    out = tmp_path / 'run'
    with pytest.raises(bringup.RunError, match='nodes not ready within 1 s'):
        bringup.run_scenario(load_scenario('barrier_open'), out, progress=False, env=own_domain)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['passed'] is False and summary['error'].startswith('nodes not ready within 1 s')
    assert summary['verdict_reason'].startswith('the run failed: nodes not ready')
    assert set(summary['node_exit_status']) == {'plant_simulator', 'barrier_controller'}


@pytest.mark.slow
def test_an_interrupted_multi_case_pmsm_run_is_not_passed(own_domain, tmp_path, monkeypatch):
    """pmsm_s2 (four cases of 4 s) interrupted 1 s of plant time into its first case: that case's emax
    criterion holds on the second recorded, and the case said passed: true; now it is not passed and says how
    far it got, and the scenario is not passed either."""
    import threading

    from robust_control_ros.pmsm import runspec
    interrupt = threading.Event()
    at_plant_time(monkeypatch, runspec, 1.0, interrupt.set)
    out = tmp_path / 'run'
    summary = bringup.run_cases(load_scenario('pmsm_s2'), out, progress=True, env=own_domain, interrupt=interrupt)
    assert summary['interrupted'] is True and summary['passed'] is False
    assert list(summary['cases']) == ['+++']
    case = summary['cases']['+++']
    assert case['interrupted'] is True and case['passed'] is False
    reached = re.fullmatch(r'interrupted after (\d+\.\d\d) s of plant time of 4 s', case['verdict_reason'])
    assert reached and 1.0 <= float(reached.group(1)) < 4.0, case['verdict_reason']
    assert summary['verdict_reason'].endswith('1 of 4 cases ran (interrupted)')
    on_disk = json.loads((out / 'summary.json').read_text())
    assert on_disk['passed'] is False and on_disk['cases']['+++']['passed'] is False
    assert json.loads((out / 'ppp' / 'summary.json').read_text())['verdict_reason'] == case['verdict_reason']


@pytest.mark.slow
def test_a_run_refuses_a_namespace_another_run_holds(own_domain, tmp_path):
    """A plant simulator already up in /barrier (another user's run on the same domain): the second run used to
    take it for its own and call its services; now it stops before any start request, names the node, and fails."""
    other = NodeProcess('robust_control_ros.nodes.plant_simulator',
                        ['-r', '__ns:=/barrier', '-p', 'scenario:=barrier_open'], own_domain)
    try:
        _wait_until_up(('plant_simulator', '/barrier'), int(DOMAIN_ID))      # the other run is already up
        out = tmp_path / 'run'
        # (a node SIGKILLed by an earlier test stays in the DDS graph for its 20 s lease: it may be named too)
        with pytest.raises(bringup.RunError, match='another run holds /barrier: .*plant_simulator'):
            bringup.run_scenario(load_scenario('barrier_open'), out, progress=False, env=own_domain)
        summary = json.loads((out / 'summary.json').read_text())
        assert summary['passed'] is False and summary['error'].startswith('another run holds /barrier')
        assert other.process.poll() is None, 'the other run is left alone'
    finally:
        other.stop()


def _wait_until_up(node, domain_id, timeout_s=60.0):
    """Wait until ``(name, namespace)`` is in the DOMAIN_ID's ROS graph."""
    import time
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        probe = rclpy.create_node('namespace_probe', context=context)
        deadline = time.monotonic() + timeout_s
        while node not in probe.get_node_names_and_namespaces():
            assert time.monotonic() < deadline, f'{node} did not come up'
            time.sleep(0.1)
        probe.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_two_quick_ctrl_c_close_the_bag_without_a_traceback(own_domain, tmp_path):
    """A second Ctrl-C used to raise KeyboardInterrupt wherever the runner was, often in the middle of closing
    the bag, which was left without its MCAP footer and metadata; now the second one kills the nodes, the bag is
    closed and reads back, summary.json says the run was aborted, exit 130 and no traceback."""
    import signal
    import time

    from robust_control_ros.bags import read_bag
    out = tmp_path / 'run'
    process, _ = start_run_until_recording(['run', 'barrier_open', '--out', str(out)], own_domain, timeout_s=120)
    try:
        time.sleep(1.0)
        process.send_signal(signal.SIGINT)
        time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        _, err_text = process.communicate(timeout=90)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, err_text
    assert 'Traceback' not in err_text, err_text
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['aborted'] is True and summary['passed'] is False, summary
    assert (out / 'bag' / 'metadata.yaml').is_file()
    bag = read_bag(out / 'bag')
    assert len(bag['/barrier/plant_state']) > 20, {topic: len(rows) for topic, rows in bag.items()}
