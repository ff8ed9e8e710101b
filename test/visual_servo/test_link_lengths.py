"""Link length errors of the true arm (``plant.link_scale_l2``/``l3``): the markers and the dynamics follow the true
arm, the reconstruction and the controller keep the nominal geometry, and no error is today's run exactly."""
import numpy as np
import pytest

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path
from robust_control_ros.visual_servo import configure
from robust_control_ros.visual_servo.camera import PinholeCamera
from robust_control_ros.visual_servo.params import default_system_params
from robust_control_ros.visual_servo.scenarios import run_config, visual_servo_scenario_from_mapping
from robust_control_ros.visual_servo.simulate import check, simulate

SP = default_system_params()
LOG_FIELDS = ('t', 'q', 'qd', 'phi', 'phi_rec', 'phi_d', 'tau', 'z', 'features', 'outside', 'lost')


def _s1(plant=None, measurement=None, duration=None):
    raw = cv.read_yaml_mapping(config_path('scenarios', 'visual_servo_s1.yaml'), 'visual_servo_s1')
    raw = dict(raw)
    if plant is not None:
        raw['plant'] = dict(raw.get('plant') or {}, **plant)
    if measurement is not None:
        raw['measurement'] = measurement
    if duration is not None:
        raw['duration'] = duration
    raw.pop('ros', None)
    return visual_servo_scenario_from_mapping(raw, where='visual_servo_s1')


def test_no_link_error_is_the_nominal_run_exactly():
    nominal = run_config(_s1(measurement={'mode': 'exact'}))
    stated = run_config(_s1(plant={'link_scale_l2': 1.0, 'link_scale_l3': 1.0}, measurement={'mode': 'exact'}))
    assert stated.plant_geometry is None and stated.true_geometry == SP.geometry
    assert stated.arm == nominal.arm
    a, b = simulate(nominal), simulate(stated)
    for name in LOG_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_the_markers_sit_on_the_true_arm_and_the_reconstruction_keeps_the_nominal_one():
    cfg = run_config(_s1(plant={'link_scale_l2': 1.05}, measurement={'mode': 'exact'}, duration=0.1))
    assert cfg.geometry == SP.geometry
    assert cfg.true_geometry.l2 == pytest.approx(1.05 * SP.geometry.l2) and cfg.true_geometry.l3 == SP.geometry.l3
    log = simulate(cfg)
    cam = PinholeCamera(cfg.plant_camera)
    np.testing.assert_allclose(log.features[0], cam.features(cfg.q0, cfg.true_geometry), rtol=0, atol=1e-12)
    nominal = cam.features(cfg.q0, SP.geometry)
    assert np.all(np.abs(log.features[0] - nominal) > 1e-4)             # both markers moved (the tip rides on E)
    # the nominal reconstruction misreads the initial pose of the longer arm
    assert np.max(np.abs(log.phi_rec[0] - cfg.q0)) > np.radians(1.0)
    # a longer link 3 moves the tip only
    tip_only = simulate(run_config(_s1(plant={'link_scale_l3': 1.05}, measurement={'mode': 'exact'},
                                       duration=0.1)))
    np.testing.assert_allclose(tip_only.features[0, :2], nominal[:2], rtol=0, atol=1e-12)
    assert np.all(np.abs(tip_only.features[0, 2:] - nominal[2:]) > 1e-4)


def test_the_regulation_error_grows_with_the_link_error():
    """φ is regulated to φ_d, but φ read with the nominal lengths is not q: the true error at the end of S1's second
    set-point grows with the error of link 2."""
    finals = []
    for scale in (1.0, 1.02, 1.05):
        log, _ = check(_s1(plant={'link_scale_l2': scale}, measurement={'mode': 'exact'}))
        assert not log.diverged
        finals.append(float(np.max(np.abs(np.degrees(log.true_error[-1])))))
    assert finals[0] < finals[1] < finals[2]
    assert finals[0] < 0.01 < finals[1]                                  # deg: nominal S1 ends on φ_d


def test_link_errors_scale_the_gravity_and_the_payload_terms():
    """The stretch model: π7 with link 2, π8 with link 3, and a tip payload on the stretched arm is the stretched
    arm with the payload at the true tip (both orders of building the true arm agree)."""
    s2, s3, m_p = 1.04, 0.96, 0.05
    arm, geo = SP.arm, SP.geometry
    scaled = arm.with_link_scale(s2, s3)
    assert scaled.pi[6] == pytest.approx(s2 * arm.pi[6]) and scaled.pi[7] == pytest.approx(s3 * arm.pi[7])
    assert scaled.Jr == arm.Jr and scaled.b == arm.b and scaled.pi[0] == arm.pi[0]
    first = arm.with_payload(m_p, geo).with_link_scale(s2, s3)
    second = scaled.with_payload(m_p, geo.scaled(s2, s3))
    np.testing.assert_allclose(first.vector(), second.vector(), rtol=1e-13, atol=0)
    cfg = run_config(_s1(plant={'link_scale_l2': s2, 'link_scale_l3': s3, 'payload': m_p}))
    np.testing.assert_allclose(cfg.arm.vector(), second.vector(), rtol=1e-13, atol=0)
    assert arm.with_link_scale(1.0, 1.0) is arm


def test_the_plant_node_gets_the_true_arm_and_the_tracker_the_nominal_one():
    scenario = _s1(plant={'link_scale_l2': 1.03, 'link_scale_l3': 0.98}, measurement={'mode': 'exact'})
    sections = configure.node_sections(scenario, configure.ros_settings(None, scenario))
    plant, tracker = sections['plant_simulator'], sections['feature_tracker']
    assert plant['geometry']['l2'] == pytest.approx(1.03 * SP.geometry.l2)
    assert plant['geometry']['l3'] == pytest.approx(0.98 * SP.geometry.l3)
    assert (tracker['geometry']['l2'], tracker['geometry']['l3']) == (SP.geometry.l2, SP.geometry.l3)
    assert plant['arm']['pi7'] == pytest.approx(1.03 * SP.arm.pi[6])


@pytest.mark.parametrize('key, value', [('link_scale_l2', 0.3), ('link_scale_l3', 2.5), ('link_scale_l2', 'x'),
                                        ('link_scale_l3', True), ('link_scale_l2', -1.0)])
def test_bad_link_scales_are_one_line_naming_the_field(key, value):
    with pytest.raises(ConfigError) as info:
        _s1(plant={key: value})
    assert info.value.field == f'visual_servo_s1.plant.{key}'
    assert '\n' not in str(info.value)


def test_the_node_loop_runs_the_true_arm_as_the_batch_run_does():
    """Over the nodes (in process, feature path) the plant simulator's arm is the true one and the tracker's the
    nominal one: the loop follows the batch run with the same link errors, not the nominal run."""
    from robust_control_ros.scenario import load_scenario
    from robust_control_ros.visual_servo import frame_loop
    from robust_control_ros.visual_servo.simulate import run
    plant = {'link_scale_l2': 1.03, 'link_scale_l3': 0.98}
    feature_path = {'measurement': {'mode': 'exact', 'image': False}}
    scenario = load_scenario('visual_servo_s1', overrides={'plant': plant, 'ros': feature_path})
    log, _ = frame_loop.run_in_process(scenario, duration=3.0)
    batch = run(scenario.detail, mode='exact', image=False, duration=3.0)
    nominal = run('visual_servo_s1', mode='exact', image=False, duration=3.0)
    assert len(log.t) == len(batch.t) == len(nominal.t)
    np.testing.assert_allclose(log.q, batch.q, rtol=0, atol=1e-7)
    assert np.max(np.abs(log.q - nominal.q)) > np.radians(0.1)
