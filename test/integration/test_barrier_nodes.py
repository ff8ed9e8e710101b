"""Barrier nodes in separate processes over real DDS: the closed loop, bad input, parameters, shutdown."""
import json
import math
from collections import Counter
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from robust_control_ros.barrier import topics
from robust_control_ros.records import labelled_rows, node_loop_statistics
from robust_control_ros.bags import read_bag
from robust_control_ros.ros.bringup import run_scenario
from robust_control_ros.scenario import load_scenario

from .conftest import start_run_until_recording

PLANT = 'robust_control_ros.nodes.plant_simulator'
CONTROLLER = 'robust_control_ros.nodes.barrier_controller'


def _array(values, labels=None):
    msg = Float64MultiArray()
    msg.data = [float(v) for v in values]
    if labels:
        msg.layout.dim = [MultiArrayDimension(label=','.join(labels), size=len(values), stride=len(values))]
    return msg


def _rows(msgs):
    out = []
    for msg in msgs:
        labels = msg.layout.dim[0].label.split(',')
        out.append(dict(zip(labels, msg.data)))
    return out


class _Diagnostics:
    """Latest /diagnostics status of a node, by status-name fragment."""

    def __init__(self, probe):
        self.latest = {}
        self.worst = {}
        probe.create_subscription(DiagnosticArray, '/diagnostics', self._on, 10)

    def _on(self, array):
        for status in array.status:
            self.latest[status.name] = status
            level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
            self.worst[status.name] = max(level, self.worst.get(status.name, 0))

    def worst_level(self, fragment):
        return max((level for name, level in self.worst.items() if fragment in name), default=-1)

    def find(self, fragment):
        for name, status in self.latest.items():
            if fragment in name:
                return status
        return None

    def value(self, fragment, key):
        status = self.find(fragment)
        if status is None:
            return None
        for item in status.values:
            if item.key == key:
                return item.value
        return None


def _trajectory_lags(bag, period=0.01):
    """Periods by which the controller's trajectory time t_ref lags the plant time t of the measurement it
    answered (joined on the stamp), per active controller row in order: one value for a consistent clock."""
    topics = read_bag(bag, ['/barrier/controller_state', '/barrier/plant_state'])
    plant_t = {round(row['stamp'], 5): row['t'] for row in labelled_rows(topics['/barrier/plant_state'])}
    active = [row for row in labelled_rows(topics['/barrier/controller_state']) if row['active'] == 1.0]
    lags = [round((plant_t[round(row['stamp'], 5)] - row['t_ref']) / period)
            for row in active if round(row['stamp'], 5) in plant_t]
    assert len(lags) >= 450, f'{len(lags)} of {len(active)} active controller rows matched a plant row'
    return lags


def _no_traceback(err):
    assert 'Traceback' not in err, err


def test_plant_rejects_bad_commands_with_safe_duty_and_diagnostics(start_node, probe):
    # a long command watchdog, so that only the rejection itself can zero the duty in the first part
    plant = start_node(PLANT, '-r', '__ns:=/t_plant', '-p', 'plant.n_sub:=100', '-p', 'plant.command_timeout:=1.0')
    states = []
    probe.create_subscription(Float64MultiArray, '/t_plant/plant_state', lambda m: states.append(m), 100)
    diagnostics = _Diagnostics(probe)
    pub = probe.create_publisher(Float64MultiArray, '/t_plant/commands', 10)
    command = {'msg': None}
    probe.create_timer(0.005, lambda: command['msg'] is not None and pub.publish(command['msg']))
    assert probe.spin_until(lambda: len(states) > 5, timeout=60.0), 'plant never published plant_state'

    def applied():
        return _rows(states[-1:])[0]['delta']

    cases = {'NaN': [math.nan], 'Inf': [math.inf], 'wrong length': [0.4, 0.4], 'empty': [],
             'above 1': [1.5], 'negative': [-0.2]}
    for name, bad in cases.items():
        command['msg'] = _array([0.4], topics.COMMAND_LABELS)
        assert probe.spin_until(lambda: abs(applied() - 0.4) < 1e-12), f'valid duty not applied before {name}'
        command['msg'] = _array(bad, topics.COMMAND_LABELS)
        assert probe.spin_until(lambda: applied() == 0.0, timeout=0.3), f'{name}: duty not forced to 0'
        probe.spin_until(lambda: False, timeout=0.1)
        assert applied() == 0.0, f'{name}: a rejected command must keep duty 0'
    assert plant.process.poll() is None, 'plant died on bad input'
    assert probe.spin_until(lambda: (diagnostics.value('plant_simulator', 'fault.rejected_command') or '0') != '0',
                            timeout=5.0)
    assert int(diagnostics.value('plant_simulator', 'fault.rejected_command')) >= len(cases)
    assert diagnostics.worst_level('plant_simulator') >= 1, 'a rejected command must raise the level to WARN'

    # a stale command stream: the last valid duty is dropped after the watchdog time
    command['msg'] = _array([0.4], topics.COMMAND_LABELS)
    assert probe.spin_until(lambda: abs(applied() - 0.4) < 1e-12)
    command['msg'] = None
    t_stop = time.monotonic()
    assert probe.spin_until(lambda: applied() == 0.0, timeout=3.0), 'stale commands did not lead to duty 0'
    assert 0.9 < time.monotonic() - t_stop < 1.5, 'duty must drop when the command watchdog (1 s) expires'
    assert probe.spin_until(lambda: (diagnostics.value('plant_simulator', 'commands.trips') or '0') != '0',
                            timeout=5.0), 'watchdog trip not reported on /diagnostics'
    code, _, err = plant.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)


def test_controller_rejects_bad_measurements_and_aborts_on_stale_input(start_node, probe):
    controller = start_node(CONTROLLER, '-r', '__ns:=/t_ctrl')
    commands = []
    probe.create_subscription(Float64MultiArray, '/t_ctrl/commands', lambda m: commands.append(m.data[0]), 100)
    diagnostics = _Diagnostics(probe)
    pub = probe.create_publisher(JointState, '/t_ctrl/joint_states', 10)
    client = probe.create_client(Trigger, '/t_ctrl/barrier_controller/open')
    assert probe.spin_until(client.service_is_ready, timeout=30.0)

    def measurement(theta, omega):
        msg = JointState()
        msg.header.stamp = probe.get_clock().now().to_msg()
        msg.name = ['motor', 'bar']
        msg.position = [theta, theta / 300]
        msg.velocity = [omega, omega / 300]
        msg.effort = [0.0, 0.0]
        return msg

    for _ in range(100):        # until the links are matched: one sample sent too early is lost
        pub.publish(measurement(0.0, math.nan))
        if probe.spin_until(lambda: len(commands) >= 1, timeout=0.1):
            break
    assert commands, 'the controller answered no measurement'
    assert commands[-1] == 0.0
    assert probe.spin_until(lambda: (diagnostics.value('barrier_controller', 'fault.rejected_measurement')
                                     or '0') != '0', timeout=5.0)

    future = client.call_async(Trigger.Request())
    assert probe.spin_until(future.done, timeout=5.0) and future.result().success
    n0 = len(commands)
    for _ in range(20):
        pub.publish(measurement(0.0, 0.0))
        probe.spin_until(lambda: False, timeout=0.01)
    assert probe.spin_until(lambda: len(commands) >= n0 + 15, timeout=5.0)
    assert max(commands[n0:]) > 0.0, 'an opening from rest must ask for current'
    n1 = len(commands)
    assert probe.spin_until(lambda: len(commands) > n1 and commands[-1] == 0.0, timeout=2.0), \
        'no duty-0 command after the measurements stopped'
    assert probe.spin_until(lambda: (diagnostics.value('barrier_controller', 'fault.stale_measurement')
                                     or '0') != '0', timeout=5.0)
    assert controller.process.poll() is None
    code, _, err = controller.stop(signal.SIGINT)
    assert code == 0
    _no_traceback(err)


@pytest.mark.parametrize('override, field, expected', [
    ('plant.n_sub:=0', 'plant.n_sub', '[1, 100000]'),
    ('params.R_a:=-1.0', 'params.R_a', '100'),
    ('plant.sensing.delay:=3', 'plant.sensing.delay', '[0, 1]'),
    ('plant.nsub:=5', 'plant.nsub', 'is not a parameter'),
    ('plant.n_sub:=ten', 'plant.n_sub', 'integer'),
])
def test_bad_parameter_is_refused_with_a_message_naming_it(ros_env, override, field, expected):
    result = subprocess.run([sys.executable, '-m', PLANT, '--ros-args', '-r', '__ns:=/t_param', '-p', override],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert field in result.stderr and expected in result.stderr, result.stderr
    _no_traceback(result.stderr)


def test_the_plant_refuses_a_parameter_change_it_cannot_apply(start_node, probe):
    """``ros2 param set /barrier/plant_simulator plant.mode bogus`` was answered "successful" and ignored."""
    start_node(PLANT, '-r', '__ns:=/t_plant_param')
    setter = probe.create_client(SetParameters, '/t_plant_param/plant_simulator/set_parameters')
    assert probe.spin_until(setter.service_is_ready, timeout=60.0)
    request = SetParameters.Request()
    request.parameters = [Parameter(name='plant.mode', value=ParameterValue(
        type=ParameterType.PARAMETER_STRING, string_value='bogus'))]
    for _ in range(12):         # a ready service can lose its first replies while its writers match this probe
        future = setter.call_async(request)
        if probe.spin_until(future.done, timeout=5.0):
            break
    assert future.done(), 'set_parameters never answered'
    result = future.result().results[0]
    assert not result.successful and 'read-only' in result.reason, result.reason


def test_runtime_gain_change_is_validated(start_node, probe):
    start_node(CONTROLLER, '-r', '__ns:=/t_gain')
    setter = probe.create_client(SetParameters, '/t_gain/barrier_controller/set_parameters')
    getter = probe.create_client(GetParameters, '/t_gain/barrier_controller/get_parameters')
    assert probe.spin_until(lambda: setter.service_is_ready() and getter.service_is_ready(), timeout=30.0)
    # a ready service can still lose its first replies while the node's reply writers match this probe: ask
    # (a read, which changes nothing) until one answer comes back, then every call below must be answered
    for _ in range(12):
        first = getter.call_async(GetParameters.Request(names=['controller.k_p']))
        if probe.spin_until(first.done, timeout=5.0):
            break
    assert first.done(), 'get_parameters never answered'

    def set_kp(value):
        request = SetParameters.Request()
        request.parameters = [Parameter(name='controller.k_p', value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=value))]
        future = setter.call_async(request)
        assert probe.spin_until(future.done, timeout=5.0)
        return future.result().results[0]

    def get_kp():
        future = getter.call_async(GetParameters.Request(names=['controller.k_p']))
        assert probe.spin_until(future.done, timeout=5.0)
        return future.result().values[0].double_value

    for bad in (-1.0, math.nan, math.inf):
        result = set_kp(bad)
        assert not result.successful
        assert 'controller.k_p' in result.reason, result.reason
        assert get_kp() == pytest.approx(6.8059)
    assert set_kp(5.0).successful
    assert get_kp() == 5.0


def test_bar_opens_without_slamming_the_stop_over_dds(ros_env, tmp_path):
    """The closed loop through the ROS nodes opens the bar and stops gently: no hard impact, one speed peak."""
    summary = run_scenario(load_scenario('barrier_open'), tmp_path / 'run', progress=False, env=ros_env)
    assert summary['node_exit_status'] == {'plant_simulator': 0, 'barrier_controller': 0}
    metrics = summary['metrics']
    assert metrics['periods'] == 500
    assert metrics['periods_without_controller_record'] <= 2
    assert metrics['t99'] is not None and metrics['t99'] < 4.5
    assert metrics['final_angle_deg'] > 89.0
    assert metrics['impact_ok'] is True
    if metrics['impact_speed_bar'] is not None:
        assert metrics['impact_speed_bar'] <= 0.05
    assert metrics['speed_peaks'] == 1
    assert metrics['max_current_mean'] < 1.2 * 20.0
    stats = summary['loop_statistics']
    plant = next(v for k, v in stats.items() if 'plant_simulator' in k)
    assert plant['loop.rate_hz'] == pytest.approx(100.0, rel=0.05)
    assert any('barrier_controller' in k for k in stats)
    for name in ('angle.png', 'speed.png', 'current.png', 'duty.png'):
        assert (tmp_path / 'run' / name).stat().st_size > 10_000
    on_disk = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert on_disk['metrics']['t99'] == metrics['t99']


def test_a_late_start_request_still_records_the_whole_opening(ros_env, tmp_path, late_start_requests):
    """On a loaded machine the open request can reach the controller many periods after the runner sent it
    (CI saw 30 periods); the run counts from the controller's first active row, so it still holds the whole
    5 s opening.  Here every start request leaves the runner 0.3 s late, while the plant rows keep coming."""
    late_start_requests(0.3)
    summary = run_scenario(load_scenario('barrier_open'), tmp_path / 'run', progress=False, env=ros_env)
    metrics = summary['metrics']
    assert metrics['periods'] == 500 and metrics['periods_without_controller_record'] <= 2
    assert metrics['final_angle_deg'] > 89.0


def test_a_stalled_plant_tick_does_not_shift_the_controllers_trajectory_time(ros_env, tmp_path, slow_call):
    """Every 100th period the plant process stalls 25 ms (a loaded machine): deadlines are skipped, but the
    lock-step plant still advances one period a tick and stamps its plant time, so the controller's trajectory
    time (the stamp rounded to a period) advances one period per measurement.  Stamped with the wall clock, the
    sample after a stall looked three periods younger and the law compared θ_m of t_k with θ_ref of t_k+3."""
    env = slow_call(ros_env, 'plant_simulator', 'robust_control_ros.ros.plants.barrier:BarrierPlantModel.step',
                    100, 0.025)
    # the clock is the point here, not the watchdogs: a 25 ms stall on a loaded machine can exceed their 50 ms
    relaxed = {'controller': {'measurement_timeout': 0.5}, 'plant': {'command_timeout': 0.5}}
    summary = run_scenario(load_scenario('barrier_open', relaxed), tmp_path / 'run', progress=False, env=env)
    plant = next(v for k, v in summary['loop_statistics'].items() if 'plant_simulator' in k)
    assert plant['loop.missed_deadlines'] >= 4            # the stalls really skipped deadlines
    lags = _trajectory_lags(summary['bag'])
    assert len(set(lags)) == 1, Counter(lags)
    metrics = summary['metrics']
    assert metrics['periods'] == 500 and metrics['t99'] < 4.5 and metrics['speed_peaks'] == 1
    assert metrics['impact_ok'] is True


def test_a_run_whose_experiment_never_begins_fails_with_what_it_waited_for(ros_env, tmp_path, monkeypatch):
    """A controller that accepts the start but never shows it began must not keep the runner forever."""
    from robust_control_ros.barrier import runspec
    from robust_control_ros.ros import bringup
    monkeypatch.setattr(bringup, 'START_TIMEOUT_S', 2.0)
    monkeypatch.setattr(runspec, 'START_SIGNAL', ('controller_state', 'no_such_label'))
    with pytest.raises(bringup.RunError, match='did not begin within 2 s.*no_such_label > 0.5 on /barrier/controller_state'):
        run_scenario(load_scenario('barrier_open'), tmp_path / 'run', progress=False, env=ros_env)


def test_interrupted_run_leaves_a_complete_bag(ros_env, tmp_path):
    """SIGINT to `robust-control run`: exit 130, the bag reads back, no period missing before the signal."""
    out = tmp_path / 'run'
    process, _ = start_run_until_recording(['run', 'barrier_open', '--out', str(out)], ros_env)
    time.sleep(1.5)
    process.send_signal(signal.SIGINT)
    out_text, err_text = process.communicate(timeout=60)
    assert process.returncode == 130, err_text
    _no_traceback(err_text)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['interrupted'] is True
    bag = read_bag(out / 'bag')
    plant = labelled_rows(bag['/barrier/plant_state'])
    assert len(plant) > 50
    t = np.array([row['t'] for row in plant])
    assert np.allclose(np.diff(t), 0.01, atol=1e-9), 'a period is missing from the bag'
    # from the open request on, every period has the controller's record too (topics discovered earlier
    # or later before the request may start at different times)
    active = [row for row in labelled_rows(bag['/barrier/controller_state']) if row['active'] > 0.5]
    assert len(active) > 50
    answered = {round(row['stamp'] * 1e6) for row in active}
    opening = [row for row in plant if row['stamp'] >= active[0]['stamp'] - 1e-6]
    unanswered = [row['t'] for row in opening[:-2] if round(row['stamp'] * 1e6) not in answered]
    # a controller starved for a period under load answers only the newer measurement (its reader keeps the
    # newest); the plant counts each such period as a late command.  A record the controller published and the
    # bag lacks is not explained by that count.
    plant_status = next(v for k, v in node_loop_statistics(bag['/diagnostics']).items() if 'plant_simulator' in k)
    assert len(unanswered) <= plant_status.get('late_commands', 0), \
        f'periods without controller record in the bag: {unanswered[:5]} (plant: {plant_status.get("late_commands")} late)'


def test_s0_runs_the_design_artifact_over_dds(ros_env, tmp_path):
    """Scenario S0 through the ROS nodes reproduces the batch figures of docs/evaluation.md (LMI (20, π/6))."""
    summary = run_scenario(load_scenario('barrier_S0'), tmp_path / 'run', progress=False, env=ros_env)
    metrics = summary['metrics']
    plant = next(v for k, v in summary['loop_statistics'].items() if 'plant_simulator' in k)
    late = plant.get('late_commands', 0)  # each late reply is one period of delay: say so if NRMSE misses
    controller = next((v for k, v in summary['loop_statistics'].items() if 'barrier_controller' in k), {})
    assert metrics['nrmse_window'] == pytest.approx(0.0092, rel=0.15), (
        f'{late} late replies; plant {plant}; controller {controller}; criteria {summary.get("criteria")}; '
        f'metrics {metrics}')
    assert metrics['nrmse_literal'] == pytest.approx(0.0062, rel=0.15)
    assert metrics['t99'] == pytest.approx(2.24, abs=0.03)
    assert metrics['impact_speed_bar'] is None or metrics['impact_speed_bar'] <= 0.003
    assert metrics['speed_peaks'] == 1


def test_controller_refuses_a_design_made_for_other_parameters(ros_env, tmp_path):
    import dataclasses

    from robust_control_ros.barrier.design import load_design, save_design
    from robust_control_ros.resources import config_path
    nominal = load_design(config_path('barrier', 'designs', 'nominal'))
    other = dataclasses.replace(nominal, params=dataclasses.replace(nominal.params, R_a=0.9))
    save_design(other, tmp_path / 'other')
    result = subprocess.run([sys.executable, '-m', CONTROLLER, '--ros-args', '-r', '__ns:=/t_design',
                             '-p', 'scenario:=barrier_S0', '-p', f'reference.design:={tmp_path / "other"}'],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert 'reference.design' in result.stderr and 'R_a = 0.8 (design: 0.9)' in result.stderr, result.stderr
    _no_traceback(result.stderr)
