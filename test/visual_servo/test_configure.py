"""Visual-servo scenario -> node parameters -> the nodes' per-frame objects (visual_servo/configure.py), their loop in
one process, and the run report (visual_servo/report.py), without ROS."""
import json
import math

import numpy as np
import pytest
import yaml

from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path
from robust_control_ros.scenario import load_scenario
from robust_control_ros.visual_servo import configure, frame_loop, frames, topics
from robust_control_ros.visual_servo.camera import PinholeCamera
from robust_control_ros.visual_servo.controller import gravity_compensation
from robust_control_ros.visual_servo.image import MarkerRenderer, render_discs
from robust_control_ros.visual_servo.lyapunov import lyapunov
from robust_control_ros.visual_servo.params import default_system_params, load_gains
from robust_control_ros.visual_servo.report import jsonable, verdict
from robust_control_ros.visual_servo.scenarios import SCENARIO_NAMES
from robust_control_ros.visual_servo.simulate import check, run

Q0 = np.radians([10.0, -100.0, -110.0])
SP = default_system_params()
CAM = PinholeCamera(SP.camera)
RENDER = MarkerRenderer(CAM, SP.geometry, SP.markers)


def _ideal(name, **ros):
    """``name`` with its ROS measurement set to the ideal φ = q (the camera bypassed)."""
    return load_scenario(name, overrides={'ros': {'measurement': {'mode': 'ideal', 'image': False}, **ros}})


@pytest.fixture(scope='module')
def s1_over_nodes():
    """S1 through the image path, as the three nodes run it (shared by several tests)."""
    scenario = load_scenario('visual_servo_s1')
    log, rows = frame_loop.run_in_process(scenario)
    return scenario, log, rows


def test_every_scenario_but_s0_gives_node_parameters():
    for name in SCENARIO_NAMES:
        scenario = load_scenario(name)
        assert scenario.system == 'visual_servo' and scenario.nodes == configure.NODES
        if scenario.detail.time == 'continuous':
            with pytest.raises(ConfigError, match=r'time.*batch only'):
                scenario.node_parameters()
            continue
        params = scenario.node_parameters()
        assert set(params) == set(configure.NODES)
        assert params['plant_simulator']['plant.model'] == 'visual_servo'
        assert params['plant_simulator']['plant.sensor'] == params['feature_tracker']['tracker.input']


def test_s1_runs_over_ros_through_the_image_path_with_the_scenario_numbers():
    scenario = load_scenario('visual_servo_s1')
    assert scenario.namespace == '/visual_servo' and scenario.duration == 15.0
    plant, tracker, ctrl = (scenario.node_parameters()[n] for n in configure.NODES)
    assert plant['plant.sensor'] == 'image' and plant['plant.frame_rate'] == 50.0 and plant['plant.n_sub'] == 20
    assert tracker['tracker.mode'] == 'exact' and tracker['tracker.phi0'] == pytest.approx(Q0.tolist())
    assert plant['arm.pi8'] == 0.0914 and plant['camera.theta'] == 0.0
    gains = load_gains('chapter')
    assert ctrl['controller.k1'] == list(gains.k1) and ctrl['controller.k2_z'] == list(gains.k2)
    assert ctrl['reference.step_times'] == [0.0, 5.0]
    assert ctrl['reference.step_phi_d'] == pytest.approx(np.radians([-30, -30, -30, 30, 40, 40]).tolist())
    # the rolled camera of S11 is the plant's; the tracker assumes θ = 0 (scenario S11)
    s11 = load_scenario('visual_servo_s11').node_parameters()
    assert s11['plant_simulator']['camera.theta'] == pytest.approx(math.radians(3.0))
    assert s11['feature_tracker']['camera.theta'] == 0.0


def test_in_process_node_loop_passes_s1_through_the_image_path(s1_over_nodes):
    scenario, log, rows = s1_over_nodes
    result = verdict(log, scenario.detail, scenario.case)
    assert result['passed'], [c for c in result['criteria'] if not c['passed']]
    json.dumps(result)                                   # JSON-ready (inf settle times become null)
    # the image path against the batch image run, which holds φ on a lost frame instead of the safe output: the
    # same end, 1°-settle times within the threshold-crossing sensitivity of the 1° settle (up to 0.8 s)
    batch, _ = check('visual_servo_s1_image')
    for ours, theirs in zip(log.metrics()['windows'], batch.metrics()['windows']):
        assert np.allclose(ours['settle_1deg'], theirs['settle_1deg'], atol=0.5)
        assert np.allclose(ours['true_err_end_deg'], theirs['true_err_end_deg'], atol=0.02)
    assert 0 < np.count_nonzero(log.lost) <= 60 and log.lost_reasons.keys() <= {'no_marker', 'border', 'merged'}
    assert np.count_nonzero(log.outside) > 20          # the tip leaves the bottom of the frame (S1 transients)


def test_frames_without_phi_get_the_gravity_torque_and_leave_the_filter_alone(s1_over_nodes):
    scenario, log, rows = s1_over_nodes
    states = rows['controller_state']
    lost = [s for s in states if s['feature_status'] == topics.FEATURE_STATUS['lost']]
    assert lost, 'S1 through the image has frames without phi'
    gains = load_gains('chapter')
    for s in lost:
        phi_d = [s['phi_d1'], s['phi_d2'], s['phi_d3']]
        assert s['fault'] == topics.FAULT_CODES['lost_feature'] and math.isnan(s['z1'])
        assert [s['tau1'], s['tau2'], s['tau3']] == pytest.approx(gravity_compensation(phi_d, gains).tolist(),
                                                                  abs=1e-15)
    # elbow-only frames are controlled normally
    elbow = [s for s in states if s['feature_status'] == topics.FEATURE_STATUS['elbow_only']]
    assert elbow and all(s['fault'] == 0.0 and math.isfinite(s['z1']) for s in elbow)
    # the plant applied every torque the controller sent (lock-step in process)
    for p, s in zip(rows['plant_state'], states):
        assert (p['tau1'], p['tau2'], p['tau3']) == (s['tau1'], s['tau2'], s['tau3'])


@pytest.mark.parametrize('name', ['visual_servo_s1', 'visual_servo_s3', 'visual_servo_s4a'])
def test_in_process_ideal_loop_is_the_batch_loop(name):
    """Node parameters rebuild the batch loop: with φ = q (S1's ROS measurement replaced; S3 with its 1-frame
    latency, S4a at 30 Hz as they are) the three objects give the batch run exactly."""
    scenario = _ideal(name) if name == 'visual_servo_s1' else load_scenario(name)
    assert scenario.node_parameters()['feature_tracker']['tracker.input'] == 'joints'
    log, _ = frame_loop.run_in_process(scenario, duration=6.0)
    batch = run(name, duration=6.0)
    assert len(log.t) == len(batch.t)
    np.testing.assert_array_equal(log.q, batch.q)
    np.testing.assert_array_equal(log.tau, batch.tau)


def test_in_process_feature_path_meets_s8():
    """S8 (1 px quantisation) through the features sensor passes its criteria as in batch."""
    scenario = load_scenario('visual_servo_s8')
    assert scenario.node_parameters()['plant_simulator']['plant.sensor'] == 'features'
    log, _ = frame_loop.run_in_process(scenario)
    result = verdict(log, scenario.detail, scenario.case)
    assert result['passed'], result['criteria']


@pytest.mark.parametrize('ros, field', [
    ({'namespace': 'vs'}, 'ros.namespace'), ({'speed': 1}, 'ros.speed'), ({'case': 'x'}, 'case'),
    ({'command_wait': 0.0}, 'ros.command_wait'), ({'measurement_timeout': 0.001}, 'ros.measurement_timeout'),
    ({'torque_limit': -1.0}, 'ros.torque_limit'), ({'measurement': {'mode': 'fancy'}}, 'ros.measurement.mode'),
    ({'measurement': {'mode': 'exact', 'image': True, 'quant': 1.0}}, 'ros.measurement.quant'),
    ({'measurement': {'mode': 'ideal', 'image': True}}, 'ros.measurement.image')])
def test_ros_section_errors_name_the_field(tmp_path, ros, field):
    raw = yaml.safe_load(config_path('scenarios', 'visual_servo_s1.yaml').read_text())
    raw['ros'] = ros
    path = tmp_path / 'visual_servo_s1.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match=field.replace('.', r'\.')):
        load_scenario(path)


def test_rolled_camera_needs_a_reconstruction():
    with pytest.raises(ConfigError, match=r'ros\.measurement\.mode'):
        load_scenario('visual_servo_s11', overrides={'ros': {'measurement': {'mode': 'ideal'}}})


def test_name_must_match_the_file(tmp_path):
    raw = yaml.safe_load(config_path('scenarios', 'visual_servo_s1.yaml').read_text())
    path = tmp_path / 'other.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match=r'other\.name'):
        load_scenario(path)


@pytest.mark.parametrize('node, key, value, field', [
    ('plant_simulator', 'plant.sensor', 'sonar', 'plant.sensor'),
    ('plant_simulator', 'plant.quant', 1.0, 'plant.quant'),
    ('plant_simulator', 'arm.pi1', -1.0, 'arm.pi1'),
    ('feature_tracker', 'tracker.mode', 'ideal', 'tracker.mode'),
    ('feature_tracker', 'tracker.phi0', [0.0, 0.0], 'tracker.phi0'),
    ('feature_tracker', 'camera.width', 4, 'camera.width'),
    ('visual_servo_controller', 'controller.k1', [-1.0, 2.25, 1.75], 'controller.k1'),
    ('visual_servo_controller', 'controller.psi_unit', 'grad', 'controller.psi_unit'),
    ('visual_servo_controller', 'reference.step_phi_d', [0.0] * 5, 'reference.step_phi_d'),
    ('visual_servo_controller', 'reference.source', 'radio', 'reference.source')])
def test_bad_node_parameters_name_the_field(node, key, value, field):
    values = dict(load_scenario('visual_servo_s1').node_parameters()[node], **{key: value})
    build = {'plant_simulator': configure.build_plant, 'feature_tracker': configure.build_tracker,
             'visual_servo_controller': configure.build_controller}[node]
    with pytest.raises(ConfigError, match=field.replace('.', r'\.')):
        build(values)


def _tracker(**kw):
    values = load_scenario('visual_servo_s1').node_parameters()['feature_tracker']
    values.update({f'tracker.{k}': v for k, v in kw.items()})
    return configure.build_tracker(values)


def _discs(*discs):
    return render_discs([d[:2] for d in discs], [d[2] for d in discs], 320, 240, SP.markers)


def test_tracker_reports_lost_frames_and_never_guesses():
    tracker = _tracker()
    good = RENDER.render(Q0)
    first = tracker.frame(good)
    assert first.status == 'ok' and first.reason == 'none'
    np.testing.assert_allclose(first.phi, Q0, atol=2e-3)      # sub-pixel centroids, exact reconstruction
    uv = first.uv
    cases = {
        'no_marker': _discs(),
        'merged': _discs((uv[0], uv[1], 4.1), (uv[0] + 6.0, uv[1], 2.1)),     # touching discs
        'bad_input': np.zeros((240, 320), dtype=np.uint16),
    }
    for reason, image in cases.items():
        result = tracker.frame(image)
        assert (result.status, result.reason) == ('lost', reason)
        assert np.all(np.isnan(result.phi)) and np.all(np.isnan(result.phi_rec))
        again = tracker.frame(good)                         # re-acquires from the image alone
        assert again.status == 'ok'
        np.testing.assert_allclose(again.phi, first.phi, atol=1e-9)
    # only the tip seen (the elbow outside the frame): lost, the tip's position reported
    tip_only = tracker.frame(_discs((uv[2], uv[3], 2.1)))
    assert tip_only.status == 'lost' and np.all(np.isnan(tip_only.uv[:2])) and np.isfinite(tip_only.uv[2:]).all()
    # only the elbow seen: φ1, φ2 from it, φ3 extrapolated; with use_elbow off the frame is lost
    elbow_only = tracker.frame(_discs((uv[0], uv[1], 4.1)))
    assert elbow_only.status == 'elbow_only' and np.isfinite(elbow_only.phi).all()
    assert elbow_only.phi[:2] == pytest.approx(first.phi[:2], abs=2e-3)
    strict = _tracker(use_elbow=False)
    strict.frame(good)
    assert strict.frame(_discs((uv[0], uv[1], 4.1))).status == 'lost'


def test_tracker_latency_delays_phi_and_its_status():
    tracker = _tracker(delay=1)
    good = RENDER.render(Q0)
    r0 = tracker.frame(good)
    r1 = tracker.frame(_discs())                          # lost now, delivered one frame later
    r2 = tracker.frame(good)
    assert r0.status == 'ok' and r1.status == 'ok' and r1.frame_status == 'lost'
    assert r2.status == 'lost' and r2.frame_status == 'ok'
    np.testing.assert_array_equal(r1.phi, r0.phi)         # φ_{k-1} := φ_0 at start-up, then the line


def _controller():
    return configure.build_controller(load_scenario('visual_servo_s1').node_parameters()['visual_servo_controller'])


def test_idle_controller_answers_with_the_brakes_on():
    ctrl = _controller()
    answer = ctrl.answer(0.0, Q0, 'ok')
    assert answer.command() == (0.0, 0.0, 0.0, 1.0) and answer.fault == 'ok' and ctrl.law.frames == 0
    ctrl.start()
    assert ctrl.answer(0.0, Q0, 'ok').command()[3] == 0.0
    ctrl.stop()
    assert ctrl.answer(0.02, Q0, 'ok').brake


def test_controller_safe_output_and_recovery():
    ctrl, reference = _controller(), _controller()
    ctrl.start()
    reference.start()
    phis = [Q0 + 0.01 * k for k in range(6)]
    gains = load_gains('chapter')
    phi_d = np.radians([-30.0, -30.0, -30.0])
    bad = [(np.full(3, np.nan), 'lost', 'lost_feature'), (np.array([0.1, np.nan, 0.2]), 'ok', 'rejected_phi'),
           (np.array([0.1, np.inf, 0.2]), 'elbow_only', 'rejected_phi'), (Q0, 7.0, 'rejected_phi')]
    for k, phi in enumerate(phis):
        if k in (2, 4):
            for value, status, fault in bad:
                w = ctrl.law.filter_state
                answer = ctrl.answer(0.02 * k, value, status)
                assert answer.fault == fault
                np.testing.assert_array_equal(answer.tau, gravity_compensation(phi_d, gains))
                assert not answer.brake                      # the safe output is a torque, not the brakes
                np.testing.assert_array_equal(ctrl.law.filter_state, w)
        ours = ctrl.answer(0.02 * k, phi, 'ok')
        theirs = reference.answer(0.02 * k, phi, 'ok')
        assert ours.fault == 'ok'
        np.testing.assert_array_equal(ours.tau, theirs.tau)   # the refusals left no trace in the law


def test_controller_set_point_sources():
    ctrl = _controller()
    ctrl.start()
    assert ctrl.phi_desired(5.0) == pytest.approx(np.radians([30, 40, 40]))
    ctrl.source = 'parameter'
    ctrl.phi_d_parameter = frames.checked_phi_d([0.1, 0.2, 0.3])
    assert ctrl.answer(1.0, Q0, 'ok').phi_d.tolist() == [0.1, 0.2, 0.3]
    ctrl.source = 'topic'
    assert ctrl.phi_desired(1.0).tolist() == pytest.approx(np.radians([-30, -30, -30]).tolist())
    for bad in ([0.1, 0.2], [0.1, math.nan, 0.3], 'abc'):
        with pytest.raises(ConfigError, match='reference.phi_d'):
            frames.checked_phi_d(bad)


def test_controller_potential_is_v_without_the_kinetic_energy():
    gains = load_gains('chapter')
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, z, phi_d = rng.uniform(-2, 2, 3), rng.uniform(-0.5, 0.5, 3), rng.uniform(-1, 1, 3)
        v = lyapunov(q, np.zeros(3), z, phi_d, SP.arm, gains)
        assert frames.controller_potential(q, phi_d, z, gains) == pytest.approx(v, rel=1e-12, abs=1e-15)
    assert math.isnan(frames.controller_potential(np.full(3, np.nan), phi_d, z, gains))


def _plant_row(plant, tau, brake):
    return dict(zip(topics.PLANT_STATE_LABELS[1:], plant.step(tau, brake)))


def test_plant_waits_braked_at_q0_and_brakes_hold_the_arm():
    plant = configure.build_plant(load_scenario('visual_servo_s1').node_parameters()['plant_simulator'])
    tau = (0.3, 0.2, 0.1)
    for _ in range(3):                                  # waiting for the first torque: time stands at 0
        row = _plant_row(plant, tau, brake=True)
        assert row['braked'] == 1.0 and row['t'] == 0.0 and row['tau1'] == 0.0
        assert [row['q1'], row['q2'], row['q3']] == pytest.approx(Q0.tolist(), abs=0)
    image = plant.measurement()
    assert image.shape == (240, 320) and image.dtype == np.uint8
    row = _plant_row(plant, tau, brake=False)           # frame 0 of the run
    assert row['braked'] == 0.0 and row['t'] == 0.0 and row['tau1'] == 0.3
    _plant_row(plant, tau, brake=False)
    assert plant.t == pytest.approx(0.04) and not np.allclose(plant.plant.q, Q0)
    assert not np.array_equal(plant.measurement(), image)
    moving_q = plant.plant.q
    row = _plant_row(plant, tau, brake=True)            # brakes on during the run: held at rest, time runs on
    assert row['braked'] == 1.0 and row['t'] == pytest.approx(0.04)
    assert np.array_equal(plant.plant.q, moving_q) and np.all(plant.plant.qd == 0.0)
    assert plant.t == pytest.approx(0.06)
    plant.reset()
    assert plant.t == 0.0 and plant.braked and np.array_equal(plant.measurement(), image)


def test_jsonable_turns_non_finite_numbers_into_null():
    assert jsonable({'a': np.float64(math.inf), 'b': (np.int64(3), math.nan), 'c': np.array([1.0, 2.0])}) == \
        {'a': None, 'b': [3, None], 'c': [1.0, 2.0]}


def test_frame_cost_is_measured_on_the_scenario_frames():
    cost = frame_loop.frame_cost(duration=1.0)
    assert cost['frames'] == 50 and 0.0 < cost['p50_us'] <= cost['p99_us'] <= cost['max_us']
