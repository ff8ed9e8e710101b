"""PMSM nodes in separate processes over real DDS: S1 in closed loop at 1 kHz, and bad input (docs/faults.md)."""
import json
import math
import signal

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.pmsm import topics
from robust_control_ros.pmsm.simulate import check
from robust_control_ros.bags import read_bag
from robust_control_ros.ros.bringup import run_cases
from robust_control_ros.scenario import load_scenario
from .conftest import patient_scenario
from .test_barrier_nodes import _Diagnostics, _array, _no_traceback, _rows

PLANT = 'robust_control_ros.nodes.plant_simulator'
CONTROLLER = 'robust_control_ros.nodes.pmsm_hosm_controller'
FAULT = {code: name for name, code in topics.FAULT_CODES.items()}


@pytest.mark.slow
def test_s1_over_ros_at_1_khz_matches_the_batch_run(ros_env, tmp_path):
    scenario = load_scenario(patient_scenario('pmsm_s1', tmp_path))    # long reply waits: lock-step on a busy machine
    summary = run_cases(scenario, tmp_path / 's1', progress=False, env=ros_env)
    assert 'error' not in summary, summary.get('error')
    assert summary['passed'], summary['criteria']
    assert summary['rate_hz'] == 1000.0 and summary['gains'] == 'scheme_a_1khz'
    assert summary['late_commands'] == 0, 'lock-step: every sample must be answered in time'
    assert summary['samples']['samples'] >= 3990 and summary['samples']['safe_output_samples'] == 0
    # the same discrete loop as the batch run at 1 kHz with the same preset: the figures agree closely
    log, _ = check('pmsm_s1', tau=1e-3, gains='scheme_a_1khz')
    batch = log.metrics()
    assert summary['metrics']['emax'] == pytest.approx(batch['emax'], rel=0.05)
    assert summary['metrics']['erms'] == pytest.approx(batch['erms'], rel=0.05)
    for name in ('tracking.png', 'voltages.png', 'currents.png'):
        assert (tmp_path / 's1' / name).stat().st_size > 10_000
    bag = read_bag(tmp_path / 's1' / 'bag')
    assert len(bag['/pmsm/joint_states']) >= 4000 and len(bag['/pmsm/controller_state']) >= 4000
    written = json.loads((tmp_path / 's1' / 'summary.json').read_text())
    assert written['passed'] and written['criteria'][0]['criterion'].startswith('emax')


def _measurement(probe, theta, i_d=0.0, i_q=0.0, stamp_ns=None):
    msg = JointState()
    msg.header.stamp = probe.get_clock().now().to_msg()
    msg.name = list(topics.JOINT_NAMES)
    msg.position = [theta, i_d, i_q]
    return msg


def _controller(start_node, probe, ns, *params):
    node = start_node(CONTROLLER, '-r', f'__ns:={ns}', '-p', 'scenario:=pmsm_s1', *params)
    states = []
    probe.create_subscription(Float64MultiArray, f'{ns}/controller_state', lambda m: states.append(m), 100)
    commands = []
    probe.create_subscription(Float64MultiArray, f'{ns}/commands', lambda m: commands.append(list(m.data)), 100)
    pub = probe.create_publisher(JointState, f'{ns}/joint_states', 10)
    return node, states, commands, pub


def _last_state(states):
    return _rows(states[-1:])[0]


def test_controller_refuses_non_finite_position_and_recovers(start_node, probe):
    node, states, commands, pub = _controller(start_node, probe, '/t_pmsm_nan')
    diagnostics = _Diagnostics(probe)
    start = probe.create_client(Trigger, '/t_pmsm_nan/pmsm_hosm_controller/start')
    assert probe.spin_until(start.service_is_ready, timeout=60.0)
    future = start.call_async(Trigger.Request())
    assert probe.spin_until(future.done, timeout=10.0) and future.result().success

    def send(theta, i_d=0.0, i_q=0.0):
        n, m = len(states), len(commands)
        pub.publish(_measurement(probe, theta, i_d, i_q))
        assert probe.spin_until(lambda: len(states) > n and len(commands) > m, timeout=5.0), 'no answer'
        return _last_state(states)

    first = send(0.02)  # 0.02 rad off the reference at rest: the law pushes back
    assert first['active'] == 1.0 and first['fault'] == 0.0
    assert abs(commands[-1][1]) > 0.0
    for bad in (math.nan, math.inf):
        row = send(bad)
        assert FAULT[row['fault']] == 'rejected_measurement'
        assert commands[-1] == [0.0, 0.0], 'a non-finite position must give zero voltage'
    row = send(0.02, i_d=math.nan)  # scheme A needs the currents: a NaN current is refused too
    assert FAULT[row['fault']] == 'rejected_measurement' and commands[-1] == [0.0, 0.0]
    # valid data again: the law resumes from states the NaNs never reached
    row = send(0.02)
    assert row['fault'] == 0.0 and all(math.isfinite(v) for v in commands[-1]) and commands[-1] != [0.0, 0.0]
    assert all(math.isfinite(row[k]) for k in ('z0', 'z1', 'z2', 'speed_est'))
    assert probe.spin_until(
        lambda: int(diagnostics.value('pmsm_hosm_controller', 'fault.rejected_measurement') or 0) >= 3, timeout=5.0)
    assert node.process.poll() is None
    code, _, err = node.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)


def test_controller_latches_zero_voltage_on_stale_measurements_until_a_new_start(start_node, probe):
    """Measurements stop mid-run: zero voltage and a latched stale_measurement fault.  When they return the
    controller stays safe (it must not pick the manoeuvre up where the clock has gone on); ~/start resumes it."""
    node, states, commands, pub = _controller(start_node, probe, '/t_pmsm_stale',
                                              '-p', 'controller.measurement_timeout:=0.1')
    diagnostics = _Diagnostics(probe)
    start = probe.create_client(Trigger, '/t_pmsm_stale/pmsm_hosm_controller/start')
    assert probe.spin_until(start.service_is_ready, timeout=60.0)

    def call_start():
        future = start.call_async(Trigger.Request())
        assert probe.spin_until(future.done, timeout=10.0) and future.result().success, future.result()

    call_start()
    timer = probe.create_timer(0.005, lambda: pub.publish(_measurement(probe, 0.02)))
    assert probe.spin_until(lambda: len(commands) > 20 and commands[-1] != [0.0, 0.0], timeout=10.0)
    timer.cancel()
    n = len(commands)
    assert probe.spin_until(lambda: len(commands) > n and commands[-1] == [0.0, 0.0], timeout=2.0), \
        'no zero-voltage command after the measurements stopped'
    assert probe.spin_until(
        lambda: int(diagnostics.value('pmsm_hosm_controller', 'fault.stale_measurement') or 0) >= 1, timeout=5.0)
    timer.reset()
    n = len(commands)
    assert probe.spin_until(lambda: len(commands) > n + 20, timeout=10.0)
    assert all(command == [0.0, 0.0] for command in commands[n:]), 'the controller resumed without a new start'
    row = _last_state(states)
    assert row['active'] == 0.0 and FAULT[row['fault']] == 'stale_measurement'
    call_start()
    n = len(commands)
    assert probe.spin_until(lambda: len(commands) > n + 10 and commands[-1] != [0.0, 0.0], timeout=10.0), \
        'the controller did not resume after ~/start'
    assert _last_state(states)['fault'] == 0.0
    timer.cancel()
    code, _, err = node.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)


def test_controller_refuses_a_reference_jump_and_reengages(start_node, probe):
    node, states, commands, pub = _controller(start_node, probe, '/t_pmsm_ref', '-p', 'reference.source:=topic')
    diagnostics = _Diagnostics(probe)
    ref_pub = probe.create_publisher(Float64MultiArray, '/t_pmsm_ref/reference', 10)
    assert probe.spin_until(lambda: ref_pub.get_subscription_count() > 0 and pub.get_subscription_count() > 0,
                            timeout=60.0)

    def cycle(theta_ref, theta=0.0):
        ref_pub.publish(_array([theta_ref, 0.0, 0.0, 0.0, 0.0], topics.REFERENCE_LABELS))
        probe.spin_until(lambda: False, timeout=0.02)
        n, m = len(states), len(commands)
        pub.publish(_measurement(probe, theta))
        assert probe.spin_until(lambda: len(states) > n and len(commands) > m, timeout=5.0)
        return _last_state(states)

    pub.publish(_measurement(probe, 0.0))  # the controller answers (idle, no reference yet): it is spinning
    assert probe.spin_until(lambda: len(states) > 0 and len(commands) > 0, timeout=30.0)
    assert _last_state(states)['active'] == 0.0 and commands[-1] == [0.0, 0.0]
    row = cycle(0.005)  # within max_step (0.01 rad) of the motor: engages and controls
    assert row['active'] == 1.0 and row['fault'] == 0.0 and commands[-1] != [0.0, 0.0]
    row = cycle(1.0)    # a 1 rad jump in one sample: refused
    assert commands[-1] == [0.0, 0.0] and row['active'] == 0.0
    assert probe.spin_until(
        lambda: int(diagnostics.value('pmsm_hosm_controller', 'fault.rejected_reference') or 0) >= 1, timeout=5.0)
    row = cycle(1.0)    # still far from the motor: stays safe
    assert commands[-1] == [0.0, 0.0] and FAULT[row['fault']] == 'rejected_reference'
    ref_pub.publish(_array([0.0, 1e4, 0.0, 0.0, 0.0], topics.REFERENCE_LABELS))  # beyond max_velocity
    probe.spin_until(lambda: False, timeout=0.05)
    row = cycle(0.004)  # a valid sample near the motor again: re-engages
    assert row['active'] == 1.0 and row['fault'] == 0.0 and commands[-1] != [0.0, 0.0]
    assert np.isfinite(commands[-1]).all()
    assert probe.spin_until(  # the jump, the sample far from the motor, the one beyond max_velocity
        lambda: int(diagnostics.value('pmsm_hosm_controller', 'fault.rejected_reference') or 0) >= 3, timeout=5.0)
    code, _, err = node.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)


def test_pmsm_plant_refuses_bad_voltages_and_resets(start_node, probe):
    plant = start_node(PLANT, '-r', '__ns:=/t_pmsm_plant', '-p', 'scenario:=pmsm_s3a',
                       '-p', 'plant.command_wait:=0.0005')
    states = []
    probe.create_subscription(Float64MultiArray, '/t_pmsm_plant/plant_state', lambda m: states.append(m), 1000)
    joints = []
    joint_sub = probe.create_subscription(JointState, '/t_pmsm_plant/joint_states', lambda m: joints.append(m), 100)
    diagnostics = _Diagnostics(probe)
    pub = probe.create_publisher(Float64MultiArray, '/t_pmsm_plant/commands', 10)
    command = {'msg': None}
    probe.create_timer(0.002, lambda: command['msg'] is not None and pub.publish(command['msg']))
    assert probe.spin_until(lambda: len(states) > 5 and len(joints) > 5, timeout=60.0)
    assert list(joints[-1].name) == list(topics.JOINT_NAMES) and len(joints[-1].position) == 3
    probe.destroy_subscription(joint_sub)   # half the probe's load: it must keep up with plant_state at 1 kHz

    def applied():
        row = _rows(states[-1:])[0]
        return row['u_d'], row['u_q']

    for name, bad in {'NaN': [math.nan, 1.0], 'Inf': [1.0, math.inf], 'one value': [1.0],
                      'beyond the voltage limit': [0.0, 5000.0]}.items():
        command['msg'] = _array([1.0, 2.0], topics.COMMAND_LABELS)
        assert probe.spin_until(lambda: applied() == (1.0, 2.0), timeout=5.0), f'valid command not applied before {name}'
        command['msg'] = _array(bad, topics.COMMAND_LABELS)
        assert probe.spin_until(lambda: applied() == (0.0, 0.0), timeout=1.0), f'{name}: voltage not forced to 0'
    assert probe.spin_until(
        lambda: int(diagnostics.value('plant_simulator', 'fault.rejected_command') or 0) >= 4, timeout=5.0)
    # ~/reset: back to x0 with the load clock at 0 (the S3 trapezoid is off before t = 1 s)
    command['msg'] = None
    reset = probe.create_client(Trigger, '/t_pmsm_plant/plant_simulator/reset')
    assert probe.spin_until(reset.service_is_ready, timeout=10.0)
    n = len(states)         # before the call: the reset's first period may come before its answer
    future = reset.call_async(Trigger.Request())
    assert probe.spin_until(future.done, timeout=10.0) and future.result().success
    zero, read = [], [n]

    def reset_row():        # each row read once: at 1 kHz a busy probe must not fall behind its own check
        zero.extend(r for r in _rows(states[read[0]:]) if r['t'] == 0.0)
        read[0] = len(states)
        return bool(zero)
    assert probe.spin_until(reset_row, timeout=10.0)
    row = zero[0]
    assert row['theta'] == 0.0 and row['omega'] == 0.0 and row['T_l'] == 0.0
    code, _, err = plant.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)


def test_pmsm_plant_counts_late_replies_from_its_reset(start_node, probe):
    """``late_commands`` is the experiment's: replies that came late before ``~/reset`` (warm-up, while DDS still
    matches; a CI run of S1 had one, 0.3 s before the start) are dropped from the count when the reset starts
    the experiment.  Here the test, as the controller, leaves two measurements unanswered, then resets."""
    ns = '/t_pmsm_late'
    plant = start_node(PLANT, '-r', f'__ns:={ns}', '-p', 'scenario:=pmsm_s1')
    diagnostics = _Diagnostics(probe)
    pub = probe.create_publisher(Float64MultiArray, f'{ns}/commands', 10)
    seen, skip = [], {'n': 0}

    def answer(msg):
        seen.append(msg)
        if skip['n'] > 0:
            skip['n'] -= 1
            return
        pub.publish(_array([0.0, 0.0], topics.COMMAND_LABELS))

    probe.create_subscription(JointState, f'{ns}/joint_states', answer, 10)
    assert probe.spin_until(lambda: len(seen) > 20, timeout=60.0)
    skip['n'] = 2

    def late():
        return int(diagnostics.value('plant_simulator', 'late_commands') or 0)

    assert probe.spin_until(lambda: late() >= 2, timeout=10.0), 'the unanswered measurements were not counted'
    reset = probe.create_client(Trigger, f'{ns}/plant_simulator/reset')
    assert probe.spin_until(reset.service_is_ready, timeout=10.0)
    future = reset.call_async(Trigger.Request())
    assert probe.spin_until(future.done, timeout=10.0) and future.result().success
    assert probe.spin_until(lambda: late() == 0, timeout=10.0), f'late replies before the reset still counted: {late()}'
    code, _, err = plant.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)
