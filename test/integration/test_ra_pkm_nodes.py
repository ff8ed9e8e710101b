"""RA-PKM nodes in separate processes over real DDS: the filter of eq. (17) removes the prestress over ROS, the
mode switch has no torque jump, bad input gives zero torque, the torque limit always holds."""
import math
import signal

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm import topics
from robust_control_ros.ra_pkm.params import load_mechanism_params
from robust_control_ros.ra_pkm.simulate import check
from robust_control_ros.ros.bringup import run_cases
from robust_control_ros.scenario import load_scenario

from .conftest import patient_scenario
from .test_barrier_nodes import _Diagnostics, _no_traceback, _rows

PLANT = 'robust_control_ros.nodes.plant_simulator'
CONTROLLER = 'robust_control_ros.nodes.ra_pkm_controller'


@pytest.mark.slow
def test_antagonism_filter_over_ros_removes_the_prestress_and_saves_energy(ros_env, tmp_path):
    # S3 with its two main cases (PD + filter, plain PD, encoder offsets on both) and the criteria on them; the
    # plant waits long for each reply (a test of the mathematics over DDS, not of this machine's timing)
    path = patient_scenario('ra_pkm_s3', tmp_path, cases=lambda c: c['name'] in ('af', 'pd'),
                            criteria=lambda c: c.get('case') == 'af' and c.get('against') in (None, 'pd'))
    summary = run_cases(load_scenario(path), tmp_path / 'run', progress=False, env=ros_env)
    assert 'error' not in summary, summary.get('error')
    assert summary['passed'], [c for c in summary['criteria'] if not c['passed']]
    names = {c['criterion'].split()[0] for c in summary['criteria']}
    assert {'copper_energy_ratio', 'rest_torque_norm', 'max_null_torque'} <= names
    for case in ('af', 'pd'):
        assert summary['cases'][case]['samples']['samples'] == 8000
    # the same numbers as the batch run: the loop over DDS is the discrete loop exactly, as long as every reply
    # came within the plant's wait (1 s here).  A reply later than that (a process stalled on a loaded machine)
    # is counted in late_commands: that period ran the previous torques, and the figures are close, not equal.
    batch_logs, _ = check('ra_pkm_s2')
    pd_energy = summary['copper_energy']['pd']
    late = summary['cases']['pd']['late_commands']
    assert late <= 5, f'{late} late replies in the pd case'
    assert pd_energy == pytest.approx(batch_logs['pd'].metrics()['copper_energy'], rel=1e-6 if late == 0 else 1e-2)
    assert all(a < p for a, p in zip(summary['copper_energy']['af'], pd_energy))
    assert summary['cases']['af']['metrics']['max_null_torque'] < 2e-4 < summary['cases']['pd']['metrics'][
        'max_null_torque']
    assert (tmp_path / 'run' / 'prestress_cases.png').stat().st_size > 10_000
    assert (tmp_path / 'run' / 'af' / 'ee_path.png').stat().st_size > 10_000


def _set(probe, client, name, value, kind):
    field = {ParameterType.PARAMETER_STRING: 'string_value', ParameterType.PARAMETER_DOUBLE: 'double_value'}[kind]
    request = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(type=kind, **{field: value}))])
    future = client.call_async(request)
    assert probe.spin_until(future.done, timeout=10.0)
    return future.result().results[0]


FAULT = {code: name for name, code in topics.FAULT_CODES.items()}


def _start(probe, ns, service):
    client = probe.create_client(Trigger, f'{ns}/{service}')
    assert probe.spin_until(client.service_is_ready, timeout=60.0), service
    future = client.call_async(Trigger.Request())
    assert probe.spin_until(future.done, timeout=10.0) and future.result().success


@pytest.mark.slow
def test_mode_switch_at_run_time_has_no_torque_jump(start_node, probe):
    ns = '/t_rapkm_loop'
    plant = start_node(PLANT, '-r', f'__ns:={ns}', '-p', 'scenario:=ra_pkm_s2')
    controller = start_node(CONTROLLER, '-r', f'__ns:={ns}', '-p', 'scenario:=ra_pkm_s2')
    commands, states = [], []
    probe.create_subscription(Float64MultiArray, f'{ns}/commands', lambda m: commands.append(list(m.data)), 1000)
    probe.create_subscription(Float64MultiArray, f'{ns}/controller_state', lambda m: states.append(m), 1000)
    params = probe.create_client(SetParameters, f'{ns}/ra_pkm_controller/set_parameters')
    assert probe.spin_until(params.service_is_ready, timeout=60.0)
    _start(probe, ns, 'plant_simulator/reset')
    _start(probe, ns, 'ra_pkm_controller/start')
    assert probe.spin_until(lambda: len(states) > 300, timeout=60.0), 'the loop does not run'
    n_before, n_states_before = len(commands), len(states)
    for mode in ('ctc', 'pd_af', 'apd'):
        result = _set(probe, params, 'controller.mode', mode, ParameterType.PARAMETER_STRING)
        assert result.successful, result.reason
        n = len(states)
        code = ('pd', 'pd_af', 'apd', 'ctc', 'ctc_minimal').index(mode)
        # the rows already on their way when the switch was accepted still carry the old mode: a loaded test
        # process can be hundreds of rows behind the loop, so wait for the new mode's first row
        assert probe.spin_until(lambda: len(states) > n + 200 and _rows(states[-1:])[0]['mode'] == code,
                                timeout=60.0), f'no row in mode {mode} after the switch was accepted'
    assert np.isfinite(np.array(commands[n_before:])).all()
    # the law's output sample by sample, from controller_state rows (each carries its sample's t_ref and c), and
    # only between consecutive samples: the controller's writer keeps 10 samples, so this test's reader loses
    # some when the suite's process lags, and the torque across such a gap is the whole 50 ms fade at once
    # (0.04 N m in a full-suite run: the size of a hard switch)
    rows = [r for r in _rows(states[n_states_before:]) if r['active'] == 1.0]
    faults = sorted({(r['fault'], round(r['t_ref'], 3)) for r in rows if r['fault'] != 0.0})
    assert not faults, f'controller faults (code, t_ref) during the switches: {faults[:10]}'
    t = np.array([r['t_ref'] for r in rows])
    c = np.array([[r['c_0'], r['c_1'], r['c_2']] for r in rows])
    consecutive = np.isclose(np.diff(t), 1e-3, rtol=1e-6)
    assert consecutive.sum() > 500
    jumps = np.abs(np.diff(c, axis=0))[consecutive].max()
    assert jumps < 5e-3, f'torque jumped by {jumps:.3g} N m between samples across the switches'
    refused = _set(probe, params, 'controller.mode', 'fast', ParameterType.PARAMETER_STRING)
    assert not refused.successful and 'mode' in refused.reason
    refused = _set(probe, params, 'controller.Ts', 0.002, ParameterType.PARAMETER_DOUBLE)
    assert not refused.successful and 'fixed at start-up' in refused.reason
    # a torque limit set at run time holds from the next sample on
    assert _set(probe, params, 'controller.torque_limit', 1e-3, ParameterType.PARAMETER_DOUBLE).successful
    n = len(commands)
    assert probe.spin_until(lambda: len(commands) > n + 100, timeout=60.0)
    assert np.abs(np.array(commands[n + 5:])).max() <= 1e-3 + 1e-12
    for node in (controller, plant):
        code, _, err = node.stop(signal.SIGTERM)
        assert code == 0
        _no_traceback(err)


def _measurement(probe, q_a, qd_a=(0.0, 0.0, 0.0)):
    msg = JointState()
    msg.header.stamp = probe.get_clock().now().to_msg()
    msg.name = list(topics.JOINT_NAMES)
    msg.position = [float(v) for v in q_a]
    msg.velocity = [float(v) for v in qd_a]
    return msg


def _controller(start_node, probe, ns, *params):
    """ra_pkm_controller of ra_pkm_s1 in ``ns``, started: (node, commands, states, diagnostics, joint_states pub)."""
    node = start_node(CONTROLLER, '-r', f'__ns:={ns}', '-p', 'scenario:=ra_pkm_s1', *params)
    commands, states = [], []
    probe.create_subscription(Float64MultiArray, f'{ns}/commands', lambda m: commands.append(list(m.data)), 1000)
    probe.create_subscription(Float64MultiArray, f'{ns}/controller_state', lambda m: states.append(m), 1000)
    diagnostics = _Diagnostics(probe)
    pub = probe.create_publisher(JointState, f'{ns}/joint_states', 10)
    _start(probe, ns, 'ra_pkm_controller/start')
    return node, commands, states, diagnostics, pub


def test_controller_refuses_bad_measurements_with_zero_torque_and_latches_stale_input(start_node, probe):
    """Refused measurements give zero torque and the next valid one resumes the law; measurements that stop
    abort the run (latched stale_measurement, zero torque even when they return) until ~/start."""
    ns = '/t_rapkm_bad'
    node, commands, states, diagnostics, pub = _controller(start_node, probe, ns, '-p',
                                                           'watchdog.measurement_timeout:=0.1')
    p = load_mechanism_params().vector()
    q_good = kin.inverse_kinematics(p, np.array([0.0, -0.139]))[:3]  # 1 mm off the reference start

    def send(q_a):
        n, m = len(states), len(commands)
        probe.spin_until(lambda: False, timeout=0.002)   # a new stamp: copies of the last one are not answered
        pub.publish(_measurement(probe, q_a))
        assert probe.spin_until(lambda: len(states) > n and len(commands) > m, timeout=5.0), 'no answer'
        return _rows(states[-1:])[0]

    row = send(q_good)
    assert row['fault'] == 0.0 and np.abs(commands[-1]).max() > 0.0
    flipped = q_good + np.array([0.0, 0.6, 0.0])  # far from any closed configuration (mode flip / encoder fault)
    for bad in ([math.nan, 0.0, 0.0], [0.0, math.inf, 0.0], flipped):
        row = send(bad)
        assert row['fault'] != 0.0 and commands[-1] == [0.0, 0.0, 0.0], f'{bad}: torque must be zero'
    row = send(q_good)
    assert row['fault'] == 0.0 and np.isfinite(commands[-1]).all() and np.abs(commands[-1]).max() > 0.0
    # then no more measurements: the watchdog sends zero torque
    n = len(commands)
    assert probe.spin_until(lambda: len(commands) > n and commands[-1] == [0.0, 0.0, 0.0], timeout=2.0)
    assert probe.spin_until(lambda: int(diagnostics.value('ra_pkm_controller', 'fault.rejected_measurement') or 0)
                            >= 2 and int(diagnostics.value('ra_pkm_controller', 'fault.controller_refused') or 0)
                            >= 1 and int(diagnostics.value('ra_pkm_controller', 'fault.stale_measurement') or 0)
                            >= 1, timeout=5.0)
    row = send(q_good)       # measurements are back, but the run was aborted: zero torque, the fault latched
    assert row['active'] == 0.0 and FAULT[row['fault']] == 'stale_measurement' and commands[-1] == [0.0, 0.0, 0.0]
    _start(probe, ns, 'ra_pkm_controller/start')
    row = send(q_good)
    assert row['active'] == 1.0 and row['fault'] == 0.0 and np.abs(commands[-1]).max() > 0.0
    code, _, err = node.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)


def test_a_gap_in_the_measurements_aborts_the_run_instead_of_jumping_ahead(start_node, probe):
    """A controller stalled for longer than its watchdog (here: measurement stamps that jump 1 s) used to take up
    its reference 1 s further on with full torque.  Now the first sample after the gap aborts the run: zero
    torque, an ERROR measurement_gap, and zero torque until ~/start; copies of a stamp are not answered."""
    ns = '/t_rapkm_gap'
    node, commands, states, diagnostics, pub = _controller(start_node, probe, ns, '-p',
                                                           'watchdog.measurement_timeout:=0.2')
    q_good = kin.inverse_kinematics(load_mechanism_params().vector(), np.array([0.0, -0.139]))[:3]
    t0 = probe.get_clock().now().nanoseconds - 2_000_000_000    # in the past: the jump must not be a future stamp

    def send(stamp_ns, answer=True):
        n = len(states)
        msg = _measurement(probe, q_good)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        pub.publish(msg)
        if answer:
            assert probe.spin_until(lambda: len(states) > n, timeout=5.0), 'no answer'
            return _rows(states[-1:])[0]
        probe.spin_until(lambda: False, timeout=0.05)
        assert len(states) == n, 'a copy of a stamp was answered'

    for k in range(5):
        row = send(t0 + k * 1_000_000)
    assert row['active'] == 1.0 and row['fault'] == 0.0 and row['t_ref'] == pytest.approx(0.004)
    send(t0 + 4 * 1_000_000, answer=False)                  # a copy
    row = send(t0 + 1_004_000_000)                         # 1 s later in its stamps
    assert FAULT[row['fault']] == 'measurement_gap' and row['active'] == 0.0 and commands[-1] == [0.0, 0.0, 0.0]
    row = send(t0 + 1_005_000_000)
    assert FAULT[row['fault']] == 'measurement_gap' and commands[-1] == [0.0, 0.0, 0.0], 'resumed by itself'
    assert probe.spin_until(lambda: diagnostics.worst_level('ra_pkm_controller') >= 2 and int(
        diagnostics.value('ra_pkm_controller', 'fault.duplicate_stamp') or 0) >= 1, timeout=5.0)
    _start(probe, ns, 'ra_pkm_controller/start')
    row = send(t0 + 1_006_000_000)
    assert row['active'] == 1.0 and row['fault'] == 0.0 and row['t_ref'] == 0.0
    code, _, err = node.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)


def test_an_arm_far_from_its_reference_trips_the_following_error_window(start_node, probe):
    """The EE held 0.14 m from the reference (at the centre while the triangle starts at y = -0.14 m), beyond
    the default 0.1 m window for longer than its 0.05 s: zero torque, ERROR following_error, latched."""
    node, commands, states, _, pub = _controller(start_node, probe, '/t_rapkm_fe')
    q_centre = kin.inverse_kinematics(load_mechanism_params().vector(), np.array([0.0, 0.0]))[:3]
    t0 = probe.get_clock().now().nanoseconds - 1_000_000_000
    for k in range(80):
        n = len(states)
        msg = _measurement(probe, q_centre)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t0 + k * 1_000_000, 1_000_000_000)
        pub.publish(msg)
        assert probe.spin_until(lambda: len(states) > n, timeout=5.0), f'no answer to period {k}'
    rows = _rows(states)
    faulted = [i for i, row in enumerate(rows) if FAULT[row['fault']] == 'following_error']
    assert faulted, f'no following-error fault (EE error {rows[-1]["ee_error_0"]:.3g}, {rows[-1]["ee_error_1"]:.3g} m)'
    first = rows[faulted[0]]
    assert first['t_ref'] == pytest.approx(0.05, abs=1.5e-3)
    assert all(row['active'] == 0.0 for row in rows[faulted[0] + 1:])
    assert all(c == [0.0, 0.0, 0.0] for c in commands[-(len(rows) - faulted[0]):][-20:])
    code, _, err = node.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)
