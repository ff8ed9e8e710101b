"""Composed execution over real DDS: the plant and the controller (and the visual servo's tracker) in one process,
one loop, observed from outside.

A run of pmsm_s1 in composed execution is the batch loop, with every sample in the bag (batched) and the loop's
figures in the summary; the control_loop executable serves its nodes' services and parameters from another
process, and a parameter change takes effect only where the controller allows it (idle).
"""
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.barrier import topics as barrier_topics
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.barrier.report import opening_record_from_rows, opening_summary
from robust_control_ros.pmsm.simulate import check
from robust_control_ros.ros import loop_worker
from robust_control_ros.records import labelled_rows, plant_diagnostics
from robust_control_ros.bags import read_bag
from robust_control_ros.ros.bringup import run_cases
from robust_control_ros.scenario import load_scenario
from robust_control_ros.visual_servo.configure import ros_run_config
from robust_control_ros.visual_servo.frame_loop import run_in_process
from robust_control_ros.visual_servo.report import log_from_rows as vs_log_from_rows
from robust_control_ros.visual_servo.simulate import run as vs_run
from .test_barrier_nodes import _Diagnostics, _no_traceback

DOMAIN_ID = '58'
CONTROL_LOOP = 'robust_control_ros.nodes.control_loop'


@pytest.fixture
def ros_env(ros_env, monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', DOMAIN_ID)
    return dict(ros_env, ROS_DOMAIN_ID=DOMAIN_ID)


@pytest.mark.slow
def test_s1_composed_at_1_khz_is_the_batch_loop_with_every_sample_in_the_bag(ros_env, tmp_path):
    scenario = load_scenario('pmsm_s1').with_execution('composed')
    summary = run_cases(scenario, tmp_path / 's1', progress=False, env=ros_env)
    assert 'error' not in summary, summary.get('error')
    assert summary['passed'], summary['criteria']
    assert summary['execution'] == 'composed' and summary['node_exit_status'] == {'control_loop': 0}
    realtime = summary['realtime']
    assert realtime['execution'] == 'composed' and realtime['source'] == 'control_loop: loop'
    assert realtime['rate_hz'] == 1000.0 and realtime['wait_policy'] == 'sleep+spin'
    assert realtime['ticks'] >= 4000 and 0.0 < realtime['realtime_factor'] <= 1.0
    assert 0.0 < realtime['publish_share'] < 1.0 and 0.0 < realtime['output_share'] < 1.0
    assert summary['samples']['samples'] == 4000 and summary['recording']['missing'] == 0
    log, _ = check('pmsm_s1', tau=1e-3, gains='scheme_a_1khz')
    batch = log.metrics()
    assert summary['metrics']['emax'] == pytest.approx(batch['emax'], rel=1e-9)
    assert summary['metrics']['erms'] == pytest.approx(batch['erms'], rel=1e-9)
    bag = read_bag(tmp_path / 's1' / 'bag')
    states = bag['/pmsm/controller_state']
    assert len(states) * 5 < len(labelled_rows(states)), 'at 1 kHz the samples travel in batches'
    assert (tmp_path / 's1' / 'params' / 'control_loop.yaml').is_file()


def _set(probe, client, name, value):
    request = SetParameters.Request()
    request.parameters = [Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                                    string_value=value))]
    future = client.call_async(request)
    assert probe.spin_until(future.done, 10.0)
    return future.result().results[0]


def _call(probe, client):
    future = client.call_async(Trigger.Request())
    assert probe.spin_until(future.done, 10.0)
    return future.result()


@pytest.mark.slow
def test_control_loop_alone_serves_its_nodes_from_outside(start_node, probe):
    ns = '/pmsm_composed'
    node = start_node(CONTROL_LOOP, '-r', f'__ns:={ns}', '-p', 'scenario:=pmsm_s1')
    diagnostics = _Diagnostics(probe)
    states = []
    probe.create_subscription(Float64MultiArray, f'{ns}/controller_state', states.append, 100)
    start = probe.create_client(Trigger, f'{ns}/pmsm_hosm_controller/start')
    stop = probe.create_client(Trigger, f'{ns}/pmsm_hosm_controller/stop')
    parameters = probe.create_client(SetParameters, f'{ns}/pmsm_hosm_controller/set_parameters')
    assert probe.spin_until(lambda: start.service_is_ready() and parameters.service_is_ready() and states, 60.0)
    assert _call(probe, start).success
    assert probe.spin_until(lambda: any(r['active'] == 1.0 for r in labelled_rows([(0, m) for m in states])), 20.0)
    refused = _set(probe, parameters, 'controller.gains', 'scheme_a_robust')
    assert not refused.successful and '~/stop' in refused.reason
    assert _call(probe, stop).success
    accepted = _set(probe, parameters, 'controller.gains', 'scheme_a_robust')
    assert accepted.successful, accepted.reason
    assert probe.spin_until(lambda: int(diagnostics.value('control_loop: loop', 'loop.ticks') or 0) > 0, 10.0), \
        'the loop process reports its ticks'
    assert diagnostics.value('control_loop: loop', 'loop.wait_policy') == 'sleep+spin'
    code, out, err = node.stop()
    assert code == 0
    _no_traceback(out + err)


@pytest.mark.slow
def test_ra_pkm_s1_composed_passes_and_a_mode_switch_reaches_the_loop(ros_env, tmp_path, start_node, probe):
    summary = run_cases(load_scenario('ra_pkm_s1').with_execution('composed'), tmp_path / 's1', progress=False,
                        env=ros_env)
    assert 'error' not in summary, summary.get('error')
    assert summary['passed'], summary.get('criteria')
    realtime = summary['realtime']
    assert realtime['source'] == 'control_loop: loop' and realtime['rate_hz'] == 1000.0
    assert summary['recording']['missing'] == 0
    ns = '/ra_pkm_composed'
    node = start_node(CONTROL_LOOP, '-r', f'__ns:={ns}', '-p', 'scenario:=ra_pkm_s1')
    diagnostics = _Diagnostics(probe)
    start = probe.create_client(Trigger, f'{ns}/ra_pkm_controller/start')
    parameters = probe.create_client(SetParameters, f'{ns}/ra_pkm_controller/set_parameters')
    assert probe.spin_until(lambda: start.service_is_ready() and parameters.service_is_ready(), 60.0)
    assert _call(probe, start).success
    switched = _set(probe, parameters, 'controller.mode', 'ctc')
    assert switched.successful, switched.reason
    assert probe.spin_until(lambda: diagnostics.value('ra_pkm_controller', 'mode') == 'ctc', 10.0), \
        'the loop process runs the new mode and says so'
    bad = _set(probe, parameters, 'controller.mode', 'no_such_mode')
    assert not bad.successful and 'mode' in bad.reason
    code, out, err = node.stop()
    assert code == 0
    _no_traceback(out + err)


def _discrete_opening(scenario):
    """The opening metrics of the composed loop's two cores stepped in this process, no DDS and no wall clock."""
    values = scenario.node_parameters()
    period = 0.5 / values['plant_simulator']['params.f_mains']
    clock = loop_worker.SteppedClock(period)
    frames = []
    worker = loop_worker.LoopWorker({'system': 'barrier', 'plant': values['plant_simulator'],
                                     'controller': values['barrier_controller'], 'clock_offset_ns': 0,
                                     'period_s': period, 'batch_size': 1}, frames.append, clock)
    loop_worker.run_stepped(worker, clock, int(round(scenario.duration / period)) + 20,
                            {5: [(1, 'controller', 'open', ())]})
    worker.flush()
    labels = {'plant_state': barrier_topics.PLANT_STATE_LABELS,
              'controller_state': barrier_topics.CONTROLLER_STATE_LABELS}
    rows = {name: [] for name in labels}
    for name, _, sample in loop_worker.topic_samples(frames, [name for name, _ in worker.topics]):
        if name in labels:
            rows[name].append(dict(zip(labels[name], sample)))
    params = BarrierParams.from_mapping(scenario.sections['params'])
    return opening_summary(opening_record_from_rows(rows['plant_state'], rows['controller_state'], scenario.duration,
                                                    params.T), params)


FIGURES = ('nrmse_window', 't99', 'max_current_mean', 'max_current_inst', 'final_angle_deg', 'max_e_a')


@pytest.mark.slow
def test_barrier_s0_composed_gives_the_figures_of_separate_execution(ros_env, tmp_path):
    scenario = load_scenario('barrier_S0')
    separate = run_cases(scenario, tmp_path / 'separate', progress=False, env=ros_env)
    composed = run_cases(scenario.with_execution('composed'), tmp_path / 'composed', progress=False, env=ros_env)
    for summary in (separate, composed):
        assert 'error' not in summary, summary.get('error')
        assert summary['passed'], summary['criteria']
    assert composed['execution'] == 'composed' and composed['realtime']['source'] == 'control_loop: loop'
    assert separate['realtime']['source'] == 'plant_simulator: plant', separate['realtime']
    # composed execution has no reply to miss: its figures are those of the discrete loop, on any machine
    discrete = _discrete_opening(scenario)
    for key in FIGURES:
        assert composed['metrics'][key] == pytest.approx(discrete[key], rel=1e-9), key
    # separate execution holds a reply that misses its period for the next one (barrier: command_wait < T), so on
    # a loaded machine its figures move (6 % on max_current_mean with 3 late replies).  When it answered every
    # period in time it is the same discrete loop, within 1 %
    if plant_diagnostics(separate).get('late_commands', 0) == 0:
        for key in FIGURES:
            assert composed['metrics'][key] == pytest.approx(separate['metrics'][key], rel=0.01), key
    bag = read_bag(tmp_path / 'composed' / 'bag')
    assert len(bag['/barrier/controller_state']) == len(labelled_rows(bag['/barrier/controller_state'])), \
        'at 100 Hz every sample is a message of its own, as in separate execution'


@pytest.mark.slow
def test_visual_servo_s3_composed_is_the_batch_loop_with_the_tracker_in_the_loop(ros_env, tmp_path):
    """Plant, feature tracker and controller in one 50 Hz loop (φ = q with one frame of latency): the run passes, is
    the batch run to the bit, and the tracker's ``phi`` and ``features`` reach the bag for every frame."""
    scenario = load_scenario('visual_servo_s3').with_execution('composed')
    summary = run_cases(scenario, tmp_path / 's3', progress=False, env=ros_env)
    assert 'error' not in summary, summary.get('error')
    assert summary['passed'], summary['criteria']
    assert summary['execution'] == 'composed' and summary['node_exit_status'] == {'control_loop': 0}
    assert summary['realtime']['source'] == 'control_loop: loop' and summary['realtime']['rate_hz'] == 50.0
    assert summary['frames']['late_or_refused_torques'] == 0 and summary['late_commands'] == 0
    ns = '/visual_servo'
    bag = read_bag(tmp_path / 's3' / 'bag')
    log, _ = vs_log_from_rows(labelled_rows(bag[f'{ns}/plant_state']), labelled_rows(bag[f'{ns}/controller_state']),
                              labelled_rows(bag[f'{ns}/features']), ros_run_config(scenario.detail, scenario.ros))
    batch = vs_run('visual_servo_s3')
    np.testing.assert_array_equal(log.q, batch.q)
    np.testing.assert_array_equal(log.tau, batch.tau)
    assert len(bag[f'{ns}/phi']) == len(bag[f'{ns}/features']) == len(bag[f'{ns}/controller_state'])


@pytest.mark.slow
def test_visual_servo_image_path_composed_is_the_in_process_loop(ros_env, tmp_path):
    """S1 through rendered images for 3 s: the camera's frames are in the bag as ``sensor_msgs/Image`` with their
    ``camera_info``, and the run is the three nodes' loop in one process (to the ~1e-13 rad of re-solving the
    braked frames before the start)."""
    scenario = load_scenario('visual_servo_s1', overrides={'duration': 3.0}).with_execution('composed')
    summary = run_cases(scenario, tmp_path / 's1', progress=False, env=ros_env)
    assert 'error' not in summary, summary.get('error')
    assert summary['measurement']['sensor'] == 'image' and summary['frames']['frames'] == 150
    ns = '/visual_servo'
    bag = read_bag(tmp_path / 's1' / 'bag')
    log, _ = vs_log_from_rows(labelled_rows(bag[f'{ns}/plant_state']), labelled_rows(bag[f'{ns}/controller_state']),
                              labelled_rows(bag[f'{ns}/features']), ros_run_config(scenario.detail, scenario.ros))
    reference, _ = run_in_process(scenario)
    np.testing.assert_allclose(log.q, reference.q, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(log.lost, reference.lost)
    images, infos = bag[f'{ns}/image'], bag[f'{ns}/camera_info']
    assert len(images) == len(infos) >= 150
    first = images[0][1]
    assert (first.encoding, first.width, first.height, first.step) == ('mono8', 320, 240, 320)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in images]
    assert all(b - a == 20_000_000 for a, b in zip(stamps, stamps[1:])), 'one image per frame, plant-time stamps'
