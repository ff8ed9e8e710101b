"""`robust-control soak` end to end: a short soak of barrier_open over DDS on this host (domain 82).

The soak keeps the nodes up, opens the barrier again after each opening, samples every process and folds the
nodes' /diagnostics into windows; these tests check that all of that happened, not how fast.
"""
import json
import math
import os
import signal
import subprocess
import sys
import time

import pytest

#: This test's DDS domain (no other test uses it).
DOMAIN_ID = '82'


@pytest.fixture
def soak_env(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', DOMAIN_ID)
    monkeypatch.setenv('PYTHONUNBUFFERED', '1')
    monkeypatch.setenv('MPLBACKEND', 'Agg')
    return dict(os.environ)


def _soak(out, env, *extra):
    command = [sys.executable, '-m', 'robust_control_ros.soak_command', 'soak', 'barrier_open', '--out', str(out),
               '--sample-every', '0.5', '--window', '3', *extra]
    return subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finite(value):
    return isinstance(value, (int, float)) and math.isfinite(value)


@pytest.mark.parametrize('execution, processes, bag', [
    ('separate', {'plant_simulator', 'barrier_controller'}, False),
    ('composed', {'control_loop'}, True)])
def test_soak_samples_every_process_and_repeats_the_opening(tmp_path, soak_env, execution, processes, bag):
    soak = _soak(tmp_path / 'soak', soak_env, '--minutes', '0.3', '--execution', execution,
                 *(['--bag'] if bag else []))
    out, err = soak.communicate(timeout=400)
    assert soak.returncode in (0, 3), err          # goals met or missed: both are a soak that ran
    report = json.loads((tmp_path / 'soak' / 'soak.json').read_text())
    assert report['execution'] == execution
    assert 'error' not in report
    sampled = {name for name, p in report['processes'].items() if p['samples'] >= 2}
    assert sampled >= processes | {'soak_runner'}
    assert all(code == 0 for code in report['node_exit_status'].values()), report['node_exit_status']
    assert report['experiments'] >= 2 and report['completed'] >= 1
    assert report['refusals'] == 0
    # the loop statistics of the plant and the controller, windowed, finite
    nodes = {status.split(':')[0] for status in report['loop']}
    assert {'plant_simulator', 'barrier_controller'} <= nodes
    for status, node in report['loop'].items():
        assert node['reports'] > 0
        for key, stat in node['statistics'].items():
            assert stat['value'] and all(_finite(v) for v in stat['value']), (status, key)
    plant = next(node for status, node in report['loop'].items() if status.startswith('plant_simulator'))
    assert 'loop.period_error_p99_us' in plant['statistics'] and 'loop.missed_deadlines' in plant['statistics']
    for process in report['processes'].values():
        assert all(_finite(v) and v > 0 for v in process['rss_mb'])
    assert all(_finite(goal['value']) for goal in report['goals'])
    assert (report['passed'] and soak.returncode == 0) or (report['missed'] and soak.returncode == 3)
    for name in ('soak.txt', 'rss.png', 'loop.png'):
        assert (tmp_path / 'soak' / name).stat().st_size > 0
    assert 'verdict:' in out
    if bag:
        from robust_control_ros.bags import inspect_bag
        state = inspect_bag(tmp_path / 'soak' / 'bag', times=False)
        assert state.healthy and report['bag'] == str(tmp_path / 'soak' / 'bag')
        assert '/barrier/plant_state' in {t.name for t in state.topics}
    else:
        assert report['bag'] is None and not (tmp_path / 'soak' / 'bag').exists()
    if execution == 'composed':     # the loop's own process, started by control_loop, is sampled too
        assert any(name.startswith('control_loop/') and p['samples'] >= 2 for name, p in report['processes'].items())


def test_ctrl_c_ends_the_soak_early_and_writes_the_report(tmp_path, soak_env):
    soak = _soak(tmp_path / 'soak', soak_env, '--minutes', '10')
    deadline = time.monotonic() + 300
    line = ''
    while time.monotonic() < deadline and 'soaking for' not in line:
        line = soak.stderr.readline()
        if not line and soak.poll() is not None:
            break
    assert 'soaking for' in line
    time.sleep(8.0)
    soak.send_signal(signal.SIGINT)
    out, err = soak.communicate(timeout=120)
    assert soak.returncode == 130, err
    report = json.loads((tmp_path / 'soak' / 'soak.json').read_text())
    assert report['interrupted'] is True
    assert report['duration_s'] < 600.0
    assert report['experiments'] >= 1
    assert all(code == 0 for code in report['node_exit_status'].values())
    assert {'soak_runner', 'plant_simulator', 'barrier_controller'} <= set(report['processes'])
