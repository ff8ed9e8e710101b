"""can_bridge over real DDS (docs/interfaces.md, "CAN bridge"): the CAN closed loops match the plant_simulator
runs within the tolerance of one SYNC of delay and quantisation; every drive fault stops that drive, is reported on
/diagnostics, holds the others, and clears only on ~/recover; the lifecycle runs through the standard services."""
import json
from collections import Counter

import numpy as np
import pytest
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.ra_pkm import topics
from robust_control_ros.ra_pkm.simulate import check
from robust_control_ros.records import labelled_rows
from robust_control_ros.bags import read_bag
from robust_control_ros.ros.bringup import run_cases
from robust_control_ros.scenario import load_scenario

from .test_barrier_nodes import _Diagnostics, _array, _no_traceback, _trajectory_lags

BRIDGE = 'robust_control_ros.nodes.can_bridge'
DRIVES = ('actuator_1', 'actuator_2', 'actuator_3')


# ------------------------------------------------------------------ closed loops
@pytest.fixture(scope='module')
def s1_can(tmp_path_factory):
    import os
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID='53', PYTHONUNBUFFERED='1')
    out = tmp_path_factory.mktemp('s1_can') / 'run'
    return run_cases(load_scenario('ra_pkm_s1_can'), out, progress=False, env=env), out


@pytest.mark.slow
def test_ra_pkm_s1_through_three_cia402_drives_passes(s1_can):
    summary, out = s1_can
    assert 'error' not in summary, summary.get('error')
    assert summary['node_exit_status'] == {'can_bridge': 0, 'ra_pkm_controller': 0}
    assert summary['passed'], [c for c in summary['criteria'] if not c['passed']]
    assert summary['samples']['samples'] == 2000 and summary['samples']['safe_output_samples'] == 0
    bus = summary['loop_statistics']['can_bridge: bus']
    assert bus['missed_cycles'] == 0 and bus['bus_state'] == 'ok' and bus['error_frames'] == 0
    for name in DRIVES:
        status = summary['loop_statistics'][f'can_bridge: {name}']
        assert status['fault'] == 'none' and status['state'] == 'OPERATION ENABLED' and status['level'] == 0
    assert json.loads((out / 'summary.json').read_text())['passed']


@pytest.mark.slow
def test_ra_pkm_s1_over_can_matches_the_plant_simulator_loop(s1_can):
    """The plant_simulator run of a scenario is its batch run exactly (test_ra_pkm_nodes); the CAN run differs by
    one SYNC of delay and quantisation: rtol T k_p / k_d = 10 % on the motion figures, one count per joint on the
    torques (see config/scenarios/ra_pkm_s1_can.yaml)."""
    summary, _ = s1_can
    scenario = load_scenario('ra_pkm_s1_can')
    logs, _ = check(scenario.detail)
    batch = logs['pd'].metrics()
    can = summary['metrics']
    for key in ('max_actuator_error', 'max_ee_error', 'max_torque', 'max_torque_norm'):
        assert can[key] == pytest.approx(batch[key], rel=0.10), key
    assert can['max_torque'] != batch['max_torque']            # the CAN path is really in the loop
    one_count = 3 ** 0.5 * (10.0 * 4.79e-5 + 0.4 * 4.79e-5 + 4.3e-5)
    assert can['rest_torque_norm'] <= batch['rest_torque_norm'] + one_count
    assert can['max_null_torque'] <= batch['max_null_torque'] + one_count
    # torques are whole per-mille units of the rated torque 0.086 N m
    assert abs(can['max_torque'] / 86e-6 - round(can['max_torque'] / 86e-6)) < 1e-6


@pytest.fixture(scope='module')
def barrier_runs(tmp_path_factory):
    """barrier_open on plant_simulator and through the DBC board (one run each)."""
    import os
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID='53', PYTHONUNBUFFERED='1')
    base = tmp_path_factory.mktemp('barrier_can')
    runs = {name: run_cases(load_scenario(name), base / name, progress=False, env=env)
            for name in ('barrier_open', 'barrier_open_can')}
    runs['composed'] = run_cases(load_scenario('barrier_open_can').with_execution('composed'), base / 'composed',
                                 progress=False, env=env)
    return runs


@pytest.mark.slow
def test_barrier_opens_through_the_dbc_board_as_on_the_plant_simulator(barrier_runs):
    """The barrier_open criteria of test_barrier_nodes, and the plant_simulator figures within one period of delay:
    the board applies the duty of the measurement of t_k over [t_k+1, t_k+2) (10 ms later than plant_simulator),
    so the timing figures may move by one period, the NRMSE and peak current by a few per cent."""
    can, ref = barrier_runs['barrier_open_can'], barrier_runs['barrier_open']
    assert can['node_exit_status'] == {'can_bridge': 0, 'barrier_controller': 0}
    m, r = can['metrics'], ref['metrics']
    assert m['periods'] == 500 and m['periods_without_controller_record'] <= 2
    assert m['t99'] is not None and m['t99'] < 4.5 and m['final_angle_deg'] > 89.0
    assert m['impact_ok'] is True and (m['impact_speed_bar'] is None or m['impact_speed_bar'] <= 0.05)
    assert m['speed_peaks'] == 1 and m['max_current_mean'] < 1.2 * 20.0
    assert m['t99'] == pytest.approx(r['t99'], abs=0.02)
    assert m['t_stop'] == pytest.approx(r['t_stop'], abs=0.02)
    assert m['nrmse_window'] == pytest.approx(r['nrmse_window'], rel=0.15)
    assert m['max_current_mean'] == pytest.approx(r['max_current_mean'], rel=0.05)
    board = can['loop_statistics']['can_bridge: motor']
    assert board['fault'] == 'none' and board['missed_cycles'] == 0
    assert can['loop_statistics']['can_bridge: bus']['loop.rate_hz'] == pytest.approx(100.0, rel=0.05)


@pytest.mark.slow
def test_the_barrier_opens_through_the_dbc_board_in_a_composed_loop(barrier_runs):
    """Bridge, board and controller in one 100 Hz loop: the duty computed from the feedback of SYNC k acts from
    SYNC k+1, as in separate execution, so the opening is the separate CAN run's (which answered in time: its
    figures are checked against plant_simulator above) within the board's quantisation."""
    composed, separate = barrier_runs['composed'], barrier_runs['barrier_open_can']
    assert 'error' not in composed, composed.get('error')
    assert composed['execution'] == 'composed' and composed['node_exit_status'] == {'control_loop': 0}
    assert composed['passed'], composed.get('criteria')
    realtime = composed['realtime']
    assert realtime['source'] == 'control_loop: loop' and realtime['rate_hz'] == 100.0
    m, r = composed['metrics'], separate['metrics']
    assert m['periods'] == 500 and m['periods_without_controller_record'] == 0
    assert m['impact_ok'] is True and m['speed_peaks'] == 1 and m['final_angle_deg'] > 89.0
    assert m['t99'] == pytest.approx(r['t99'], abs=0.02)
    assert m['nrmse_window'] == pytest.approx(r['nrmse_window'], rel=0.05)
    assert m['max_current_mean'] == pytest.approx(r['max_current_mean'], rel=0.05)
    board = composed['loop_statistics']['can_bridge: motor']
    assert board['fault'] == 'none' and board['missed_cycles'] == 0
    bus = composed['loop_statistics']['can_bridge: bus']
    assert bus['missed_cycles'] == 0 and bus['incomplete_cycles'] == 0 and bus['bus_state'] == 'ok'


def _slow_barrier_run(env, slow_call, tmp_path, target, every, seconds, stamps):
    env = slow_call(env, 'can_bridge', target, every, seconds)
    scenario = load_scenario('barrier_open_can', {'can': {'stamps': stamps}})
    return run_cases(scenario, tmp_path / 'run', progress=False, env=env)


@pytest.mark.slow
def test_a_slow_board_reply_does_not_shift_the_controllers_trajectory_time(ros_env, slow_call, tmp_path):
    """``can.stamps: sync`` (the hardware default), every 20th board reply 6 ms late (a busy bridge process, as
    on CI): the joint_states of that cycle carry the instant the board sampled, not when its reply was in, so a
    late reply does not make its sample look younger.  Stamped on arrival, the late sample rounded to the next
    period (its lag dropped by one and came back): the law compared θ_m of t_k with θ_ref of t_k+1, and one
    period's duty jumped from 0.49 to 0.83 (NRMSE 0.012, mean current 8.1 A against 0.009 and 3.7 A).  SYNC
    instants are wall-clock time, so a SYNC the bridge's loop missed lowers the lag for good (the simulated
    board stepped one period while two passed), and a cycle whose SYNC left more than half a period late would
    dip and return like a late reply: two such returns are allowed, against the 25 of arrival stamps."""
    can = _slow_barrier_run(ros_env, slow_call, tmp_path,
                            'robust_control_ros.can.sim_board:SimulatedBoard._on_message', 20, 0.006, 'sync')
    assert can['node_exit_status'] == {'can_bridge': 0, 'barrier_controller': 0}
    lags = _trajectory_lags(can['bag'])
    changes = [b - a for a, b in zip(lags, lags[1:]) if b != a]
    missed = _skipped_sync_periods(can['bag'])
    returns = sum(1 for c in changes if c > 0)
    assert returns <= 2 and -sum(changes) <= missed, (Counter(lags), changes, missed)


def _skipped_sync_periods(bag, period=0.01):
    """SYNCs the bridge's loop skipped during the opening, from the bag: with ``sync`` stamps each plant_state row
    carries its SYNC instant, so a skipped deadline is a stamp step of two periods or more.  (The bridge's
    ``loop.missed_deadlines`` on /diagnostics is the figure of its last 1 Hz report and can miss the last second.)"""
    topics = read_bag(bag, ['/barrier/controller_state', '/barrier/plant_state'])
    active = [row['stamp'] for row in labelled_rows(topics['/barrier/controller_state']) if row['active'] == 1.0]
    stamps = np.array([row['stamp'] for row in labelled_rows(topics['/barrier/plant_state'])
                       if active[0] <= row['stamp'] <= active[-1]])
    return int(np.sum(np.maximum(np.round(np.diff(stamps) / period) - 1, 0)))


@pytest.mark.slow
def test_a_stalled_bridge_cycle_does_not_shift_the_simulated_boards_time(barrier_runs, ros_env, slow_call,
                                                                          tmp_path):
    """``can.stamps: plant`` (the default with simulated devices), every 100th bridge cycle stalled 25 ms: the
    simulated board still steps its plant one period per command frame, and plant-time stamps keep the
    controller's trajectory time one lag behind it (SYNC-instant stamps jump by the skipped deadlines), so the
    opening is the one without stalls."""
    can = _slow_barrier_run(ros_env, slow_call, tmp_path, 'robust_control_ros.can.bridge:CanBridge.cycle',
                            100, 0.025, 'plant')
    assert can['node_exit_status'] == {'can_bridge': 0, 'barrier_controller': 0}
    assert can['loop_statistics']['can_bridge: bus']['loop.missed_deadlines'] >= 4
    lags = _trajectory_lags(can['bag'])
    assert len(set(lags)) == 1, Counter(lags)
    m, ref = can['metrics'], barrier_runs['barrier_open']['metrics']
    assert m['t99'] < 4.5 and m['speed_peaks'] == 1 and m['impact_ok'] is True
    assert m['nrmse_window'] == pytest.approx(ref['nrmse_window'], rel=0.15)
    assert m['max_current_mean'] == pytest.approx(ref['max_current_mean'], rel=0.05)


# ------------------------------------------------------------------ the composed loop at 1 kHz
CONTROL_LOOP = 'robust_control_ros.nodes.control_loop'


@pytest.mark.slow
def test_ra_pkm_s1_through_the_drives_at_1_khz_in_a_composed_loop(ros_env, tmp_path):
    """Bridge, drives and controller in one loop at the drives' 1 kHz SYNC: every cycle's feedback complete, every
    sample in the bag, the figures of the 250 Hz separate run's criteria (one SYNC of delay is now 1 ms)."""
    summary = run_cases(load_scenario('ra_pkm_s1_can_1khz'), tmp_path / 'run', progress=False, env=ros_env)
    assert 'error' not in summary, summary.get('error')
    assert summary['execution'] == 'composed' and summary['node_exit_status'] == {'control_loop': 0}
    assert summary['passed'], [c for c in summary['criteria'] if not c['passed']]
    assert summary['samples']['samples'] == 8000 and summary['samples']['safe_output_samples'] == 0
    assert summary['recording']['missing'] == 0
    realtime = summary['realtime']
    assert realtime['source'] == 'control_loop: loop' and realtime['rate_hz'] == 1000.0
    bus = summary['loop_statistics']['can_bridge: bus']
    assert bus['missed_cycles'] == 0 and bus['incomplete_cycles'] == 0 and bus['bus_state'] == 'ok'
    assert bus['sync_feedback_latency_run_p99_us'] > 0.0
    assert not any(key.startswith('commands.') for key in bus), 'no commands watchdog: the loop hands them over'
    for name in DRIVES:
        status = summary['loop_statistics'][f'can_bridge: {name}']
        assert status['fault'] == 'none' and status['state'] == 'OPERATION ENABLED' and status['level'] == 0
    # the command computed from the feedback of SYNC k acts from SYNC k+1: the bag shows the drives' torques one
    # period after the controller's
    bag = read_bag(summary['bag'], ['/ra_pkm/commands', '/ra_pkm/plant_state', '/ra_pkm/controller_state'])
    plant = {round(r['stamp'], 6): r for r in labelled_rows(bag['/ra_pkm/plant_state'])}
    states = labelled_rows(bag['/ra_pkm/controller_state'])
    commands = labelled_rows(bag['/ra_pkm/commands'])
    assert len(commands) == len(states)
    matched = 0
    for k in range(len(states) - 1):
        applied = plant.get(round(states[k + 1]['stamp'], 6))
        if states[k]['active'] == 1.0 and applied is not None:
            assert [applied[c] for c in topics.COMMAND_LABELS] == pytest.approx(
                [commands[k][c] for c in topics.COMMAND_LABELS], abs=0.086e-3 / 2 + 1e-12)
            matched += 1
    assert matched > 7000


@pytest.mark.slow
def test_a_drive_fault_in_a_composed_loop_stops_it_until_recover_and_the_lifecycle_reaches_the_loop(start_node,
                                                                                                   probe):
    bridge = Bridge(start_node, probe, '/t_can_composed', module=CONTROL_LOOP, scenario='ra_pkm_s1_can_1khz')
    bridge.inject('emcy actuator_2 0x4310')
    assert bridge.faulted('actuator_2', 'emcy')
    assert bridge.value('actuator_2', 'last_emcy') == '0x4310'
    assert bridge.others_held('actuator_2')
    bridge.assert_stays_stopped_then_recovers('actuator_2')
    refused = bridge.set('sim.fault', 'emcy no_such_drive')
    assert not refused.successful and 'no_such_drive' in refused.reason
    assert bridge.state() == 'active'
    assert bridge.transition(Transition.TRANSITION_DEACTIVATE)
    assert bridge.wait(lambda: all(bridge.value(d, 'enabled') == 'false' for d in DRIVES), 5.0)
    assert not bridge.transition(Transition.TRANSITION_CLEANUP), 'the loop owns the bus while it runs'
    assert bridge.transition(Transition.TRANSITION_ACTIVATE)
    assert bridge.wait(lambda: all(bridge.value(d, 'enabled') == 'true' for d in DRIVES), 5.0)
    bridge.stop()


# ------------------------------------------------------------------ faults over ROS
class Bridge:
    """A can_bridge process on ra_pkm_s1_can, its /diagnostics and its services, seen from the probe; or, with
    ``module`` the control_loop's, the can_bridge node of a composed loop."""

    def __init__(self, start_node, probe, ns, *args, module=BRIDGE, scenario='ra_pkm_s1_can'):
        self.probe = probe
        self.ns = ns
        self.process = start_node(module, '-r', f'__ns:={ns}', '-p', f'scenario:={scenario}', *args)
        self.diagnostics = _Diagnostics(probe)
        self.params = probe.create_client(SetParameters, f'{ns}/can_bridge/set_parameters')
        self.recover_client = probe.create_client(Trigger, f'{ns}/can_bridge/recover')
        self.change = probe.create_client(ChangeState, f'{ns}/can_bridge/change_state')
        self.get = probe.create_client(GetState, f'{ns}/can_bridge/get_state')
        assert probe.spin_until(self.params.service_is_ready, timeout=60.0), 'can_bridge did not come up'
        assert self.wait(lambda: all(self.value(d, 'enabled') == 'true' for d in DRIVES), 30.0), \
            'drives not enabled after autostart'

    def value(self, device, key):
        return self.diagnostics.value(f'can_bridge: {device}', key)

    def level(self, device):
        status = self.diagnostics.find(f'can_bridge: {device}')
        return None if status is None else (status.level[0] if isinstance(status.level, bytes) else status.level)

    def wait(self, predicate, timeout=5.0):
        return self.probe.spin_until(predicate, timeout=timeout)

    def _call(self, client, request):
        assert self.wait(client.service_is_ready, 10.0)
        future = client.call_async(request)
        assert self.wait(future.done, 10.0)
        return future.result()

    def set(self, name, value):
        request = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
            type=ParameterType.PARAMETER_STRING, string_value=value))])
        return self._call(self.params, request).results[0]

    def inject(self, fault):
        result = self.set('sim.fault', fault)
        assert result.successful, result.reason

    def recover(self, device=''):
        assert self.set('recover.device', device).successful
        return self._call(self.recover_client, Trigger.Request())

    def transition(self, transition_id):
        return self._call(self.change, ChangeState.Request(transition=Transition(id=transition_id))).success

    def state(self):
        return self._call(self.get, GetState.Request()).current_state.label

    def faulted(self, device, kind):
        return self.wait(lambda: self.value(device, 'fault') == kind and self.level(device) == 2, 5.0)

    def others_held(self, faulted):
        return self.wait(lambda: all(self.value(d, 'held') == 'true' and self.value(d, 'enabled') == 'false'
                                     and self.level(d) == 1 for d in DRIVES if d != faulted), 5.0)

    def assert_stays_stopped_then_recovers(self, device):
        """No recovery without the request (2 diagnostics periods), then ~/recover brings every drive back."""
        self.probe.spin_until(lambda: False, timeout=2.0)
        assert self.value(device, 'fault') != 'none' and self.value(device, 'enabled') == 'false'
        response = self.recover(device)
        assert response.success and device in response.message, response.message
        assert self.wait(lambda: all(self.value(d, 'enabled') == 'true' and self.value(d, 'fault') == 'none'
                                     and self.level(d) == 0 for d in DRIVES), 5.0), 'not recovered'

    def stop(self):
        code, _, err = self.process.stop()
        assert code == 0, err
        _no_traceback(err)


@pytest.mark.slow
def test_bus_off_stops_every_drive_until_recover(start_node, probe):
    bridge = Bridge(start_node, probe, '/t_can_busoff')
    bridge.inject('bus_off')
    for d in DRIVES:
        assert bridge.faulted(d, 'bus_off'), d
    assert bridge.wait(lambda: bridge.diagnostics.value('can_bridge: bus', 'bus_state') == 'bus_off')
    assert int(bridge.diagnostics.value('can_bridge: bus', 'error_frames')) == 1
    probe.spin_until(lambda: False, timeout=2.0)
    assert all(bridge.value(d, 'enabled') == 'false' for d in DRIVES)
    response = bridge.recover()
    assert response.success
    assert bridge.wait(lambda: all(bridge.value(d, 'enabled') == 'true' for d in DRIVES))
    assert bridge.wait(lambda: bridge.diagnostics.value('can_bridge: bus', 'bus_state') == 'ok')
    bridge.stop()


@pytest.mark.slow
def test_heartbeat_loss_stops_that_drive_and_holds_the_others(start_node, probe):
    bridge = Bridge(start_node, probe, '/t_can_hb')
    bridge.inject('heartbeat_loss actuator_2')
    assert bridge.faulted('actuator_2', 'heartbeat_lost')
    assert bridge.others_held('actuator_2')
    bridge.inject('heartbeat_restore actuator_2')           # the drive is back: still stopped until ~/recover
    bridge.assert_stays_stopped_then_recovers('actuator_2')
    bridge.stop()


@pytest.mark.slow
def test_emcy_stops_that_drive_with_its_code(start_node, probe):
    bridge = Bridge(start_node, probe, '/t_can_emcy')
    bridge.inject('emcy actuator_3 0x4310')
    assert bridge.faulted('actuator_3', 'emcy')
    assert bridge.value('actuator_3', 'last_emcy') == '0x4310' and bridge.value('actuator_3', 'state') == 'FAULT'
    assert bridge.others_held('actuator_3')
    bridge.assert_stays_stopped_then_recovers('actuator_3')
    bridge.stop()


@pytest.mark.slow
def test_a_frame_of_the_wrong_length_stops_its_drive(start_node, probe):
    bridge = Bridge(start_node, probe, '/t_can_frame')
    bridge.inject('bad_frame actuator_1 TPDO1')
    assert bridge.faulted('actuator_1', 'bad_frame')
    assert bridge.value('actuator_1', 'bad_frames') == '1' and 'TPDO1' in bridge.value('actuator_1', 'fault_detail')
    assert bridge.others_held('actuator_1')
    bridge.assert_stays_stopped_then_recovers('actuator_1')
    bridge.stop()


@pytest.mark.slow
def test_a_drive_that_refuses_to_enable_over_the_lifecycle_services(start_node, probe):
    bridge = Bridge(start_node, probe, '/t_can_enable')
    assert bridge.state() == 'active'
    bridge.inject('refuse_enable actuator_2')
    assert bridge.transition(Transition.TRANSITION_DEACTIVATE) and bridge.state() == 'inactive'
    assert bridge.wait(lambda: all(bridge.value(d, 'enabled') == 'false' for d in DRIVES))
    assert bridge.transition(Transition.TRANSITION_ACTIVATE) and bridge.state() == 'active'
    assert bridge.faulted('actuator_2', 'enable_refused')
    assert bridge.value('actuator_2', 'state') == 'SWITCH ON DISABLED'
    assert bridge.others_held('actuator_2')
    bridge.inject('accept_enable actuator_2')
    bridge.assert_stays_stopped_then_recovers('actuator_2')
    bridge.stop()


@pytest.mark.slow
def test_a_command_beyond_the_drive_limit_stops_that_drive(start_node, probe):
    bridge = Bridge(start_node, probe, '/t_can_limit')
    pub = probe.create_publisher(Float64MultiArray, '/t_can_limit/commands', 10)
    command = {'values': [1.5, 0.0, 0.0]}                 # the drives' limit is 1 N m
    probe.create_timer(0.01, lambda: pub.publish(_array(command['values'], topics.COMMAND_LABELS)))
    assert bridge.faulted('actuator_1', 'command_limit')
    assert 'torque' in bridge.value('actuator_1', 'fault_detail')
    assert bridge.others_held('actuator_1')
    command['values'] = [0.0, 0.0, 0.0]
    bridge.assert_stays_stopped_then_recovers('actuator_1')
    bridge.stop()


@pytest.mark.slow
def test_lifecycle_cleanup_and_configure_again_and_bad_injections(start_node, probe):
    bridge = Bridge(start_node, probe, '/t_can_life')
    for bad in ('melt actuator_1', 'emcy elbow', 'bad_frame actuator_1 SDO', 'emcy'):
        result = bridge.set('sim.fault', bad)
        assert not result.successful and 'sim.fault' in result.reason, bad
    assert not bridge.set('recover.device', 'elbow').successful
    assert bridge.transition(Transition.TRANSITION_DEACTIVATE) and bridge.state() == 'inactive'
    assert bridge.transition(Transition.TRANSITION_CLEANUP) and bridge.state() == 'unconfigured'
    assert not bridge.recover().success                    # nothing configured
    assert bridge.transition(Transition.TRANSITION_CONFIGURE) and bridge.state() == 'inactive'
    assert bridge.transition(Transition.TRANSITION_ACTIVATE) and bridge.state() == 'active'
    probe.spin_until(lambda: False, timeout=1.5)
    assert bridge.wait(lambda: all(bridge.value(d, 'enabled') == 'true' and bridge.value(d, 'fault') == 'none'
                                   for d in DRIVES))
    bridge.stop()
