"""Scenarios S0–S11, N1, N2, T1 (docs/scenarios.md) as files, their loader, and the batch runs."""
import copy
import functools
import math

import numpy as np
import pytest
import yaml

from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path
from robust_control_ros.visual_servo import metrics, simulate
from robust_control_ros.visual_servo.controller import gravity_compensation
from robust_control_ros.visual_servo.kinematics import feature_points
from robust_control_ros.visual_servo.scenarios import (SCENARIO_NAMES, load_visual_servo_scenario, run_config,
                                                       visual_servo_scenario_from_mapping)

#: Pass criteria that the files must carry: (metric, window, threshold or time) -> (op, limit).
SPEC_CRITERIA = {
    'visual_servo_s1': {('tau_at', None, 0.0): ('near', (-0.7750, 0.8394, 1.0281)),
                        ('tau_at', None, 5.0): ('near', (1.1505, 0.8094, 0.9246)),
                        ('settle', (0, 5), 1.0): ('le', 3.0), ('settle', (5, 15), 1.0): ('le', 3.0),
                        ('settle', (0, 5), 0.1): ('le', 4.5), ('settle', (5, 15), 0.1): ('le', 4.5),
                        ('abs_err_end', (0, 5), None): ('le', 0.1), ('abs_err_end', (5, 15), None): ('le', 0.01),
                        ('tau_peak_ratio', (0, 5), None): ('le', 1.05)},
    'visual_servo_s0': {('abs_err_end', (0, 5), None): ('le', 0.5), ('abs_err_end', (5, 15), None): ('le', 0.01)},
    'visual_servo_s2': {('abs_err_end', (0, 15), None): ('le', 0.1), ('abs_err_end', (15, 30), None): ('le', 0.1)},
    'visual_servo_s3': {('abs_err_end', (0, 5), None): ('le', 0.6), ('abs_err_end', (5, 15), None): ('le', 0.02)},
    'visual_servo_s5a': {('static_offset_dev', (0, 5), None): ('le', 0.1),
                         ('offset_bound_ratio', (5, 15), None): ('le', 1.0)},
    'visual_servo_s5b': {('static_offset_dev', (0, 5), None): ('le', 0.15)},
    'visual_servo_s6': {('abs_err_end', (0, 5), None): ('le', 0.1)},
    'visual_servo_s7': {('abs_err_max', (12, 15), None): ('le', 0.3)},                     # pixel-grid phase
    'visual_servo_s8': {('abs_err_max', (12, 15), None): ('le', 3.5),                      # pixel-grid phase
                        ('abs_true_err_max', (12, 15), None): ('le', 1.6)},
    'visual_servo_n1': {('phi_end', (5, 15), None): ('near', (30.0, -17.70, -5.22))},
}
#: Runs longer than about 2 s on one core.
SLOW = {'visual_servo_s0', 'visual_servo_s1_image', 'visual_servo_n2_1khz', 'visual_servo_t1'}


@functools.lru_cache(maxsize=None)
def _scenario(name):
    return load_visual_servo_scenario(name)


@functools.lru_cache(maxsize=None)
def _checked(name, case):
    return simulate.check(_scenario(name), case)


def _cases():
    out = []
    for name in SCENARIO_NAMES:
        for case in _scenario(name).cases:
            marks = [pytest.mark.slow] if name in SLOW else []
            out.append(pytest.param(name, case.name, marks=marks, id=f'{name}/{case.name}'))
    return out


def test_every_visual_servo_file_is_listed_and_loads():
    files = sorted(p.stem for p in config_path('scenarios').glob('visual_servo_*.yaml'))
    assert files == sorted(SCENARIO_NAMES)
    for name in SCENARIO_NAMES:
        sc = _scenario(name)
        assert sc.name == name and sc.expect in ('pass', 'informational', 'failure')
        assert np.degrees(sc.q0) == pytest.approx([30, 10, 50] if name == 'visual_servo_t1' else [10, -100, -110])


@pytest.mark.parametrize('name', sorted(SPEC_CRITERIA))
def test_files_carry_their_pass_criteria(name):
    got = {}
    for c in _scenario(name).criteria:
        key = (c.metric, c.window, c.arg('at') if c.metric == 'tau_at' else c.arg('threshold_deg'))
        got.setdefault(key, []).append((c.op, np.asarray(c.limit, dtype=float)))
    for key, (op, limit) in SPEC_CRITERIA[name].items():
        assert key in got, key
        assert any(o == op and v.shape == np.shape(limit) and np.allclose(v, limit) for o, v in got[key]), key


def test_scenario_settings():
    s1 = run_config(_scenario('visual_servo_s1'))
    assert (s1.frame_rate, s1.n_sub, s1.duration, s1.mode, s1.delay, s1.image) == (50.0, 20, 15.0, 'ideal', 0, False)
    assert s1.arm.b == (0.05, 0.05, 0.05) and s1.gains.name == 'chapter'
    np.testing.assert_allclose(np.degrees(s1.reference(4.98)), [-30, -30, -30])
    np.testing.assert_allclose(np.degrees(s1.reference(5.0)), [30, 40, 40])
    assert s1.windows() == ((0.0, 5.0), (5.0, 15.0))
    assert run_config(_scenario('visual_servo_s0')).arm.b == (0.0, 0.0, 0.0)
    assert _scenario('visual_servo_s0').time == 'continuous'
    assert run_config(_scenario('visual_servo_s4a')).frame_rate == 30.0
    n1 = run_config(_scenario('visual_servo_n1'))
    assert n1.gains.g_bar == 9.81 and n1.arm.pi[7] == pytest.approx(0.0914 * 9.81)
    s11 = run_config(_scenario('visual_servo_s11'))
    assert s11.plant_camera.theta == pytest.approx(math.radians(3)) and s11.camera.theta == 0.0
    s6 = _scenario('visual_servo_s6')
    assert [c.plant['inertia_scale'] for c in s6.cases] == [0.5, 2.0]
    t1 = _scenario('visual_servo_t1')
    assert [(c.name, c.duration, c.reference.period) for c in t1.cases] == [('P8', 32.0, 8.0), ('P16', 64.0, 16.0)]


def _raw(name='visual_servo_s1'):
    return yaml.safe_load(_scenario(name).path.read_text())


@pytest.mark.parametrize('mutate, field', [
    (lambda r: r.update(system='pmsm'), 'scenario.system'),
    (lambda r: r.update(typo=1), 'scenario.typo'),
    (lambda r: r.pop('q0_deg'), 'scenario.q0_deg'),
    (lambda r: r.update(q0_deg=[1, 2]), 'scenario.q0_deg'),
    (lambda r: r.update(frame_rate=0), 'scenario.frame_rate'),
    (lambda r: r['measurement'].update(mode='magic'), 'scenario.measurement.mode'),
    (lambda r: r['measurement'].update(quant=1.0), 'scenario.measurement.quant'),
    (lambda r: r['measurement'].update(image=True), 'scenario.measurement.image'),
    (lambda r: r['measurement'].update(on_lost='safe'), 'scenario.measurement.on_lost'),
    (lambda r: r.update(plant={'camera_roll_deg': 3}), 'scenario.plant.camera_roll_deg'),
    (lambda r: r.update(plant={'payload': -1}), 'scenario.plant.payload'),
    (lambda r: r.update(controller={'preset': 'chapter', 'psi_unit': 'grad'}), 'scenario.controller.psi_unit'),
    (lambda r: r['reference']['steps'][1].update(t=-1), 'scenario.reference.steps[1].t'),
    (lambda r: r['reference']['steps'][0].update(t=1), 'scenario.reference.steps[0].t'),
    (lambda r: r['reference'].update(period=8), 'scenario.reference.period'),
    (lambda r: r['criteria'].append({'metric': 'wobble', 'le': 1}), 'scenario.criteria[12].metric'),
    (lambda r: r['criteria'].append({'metric': 'settle', 'le': 1, 'window': [0, 5]}),
     'scenario.criteria[12].threshold_deg'),
    (lambda r: r['criteria'].append({'metric': 'settle', 'threshold_deg': 1, 'le': 1}), 'scenario.criteria[12].window'),
    (lambda r: r['criteria'].append({'metric': 'tau_peak', 'le': 1, 'gt': 0}), 'scenario.criteria[12]'),
    (lambda r: r['criteria'].append({'metric': 'tau_peak', 'near': 1}), 'scenario.criteria[12].tol'),
    (lambda r: r['criteria'].append({'metric': 'tau_peak', 'le': [1, 2]}), 'scenario.criteria[12].le'),
    (lambda r: r['criteria'].append({'metric': 'frames_lost', 'le': [1, 2, 3]}), 'scenario.criteria[12].le'),
    (lambda r: r['criteria'].append({'metric': 'tau_peak', 'le': 1, 'cases': ['x']}), 'scenario.criteria[12].cases'),
    (lambda r: r['criteria'].append({'metric': 'tau_peak', 'le': 1, 'window': [5, 1]}),
     'scenario.criteria[12].window'),
    (lambda r: r.update(cases=[{'name': 'a'}, {'name': 'a'}]), 'scenario.cases[1].name'),
    (lambda r: r.update(cases=[{'name': 'a', 'plant': {'inertia_scale': 0}}]), 'scenario.cases[0].plant.inertia_scale'),
])
def test_loader_is_strict_and_names_the_field(mutate, field):
    raw = copy.deepcopy(_raw())
    mutate(raw)
    with pytest.raises(ConfigError) as info:
        visual_servo_scenario_from_mapping(raw)
    assert info.value.field == field


def test_continuous_run_refuses_an_imaging_measurement():
    raw = copy.deepcopy(_raw('visual_servo_s0'))
    raw['measurement'] = {'mode': 'exact'}
    with pytest.raises(ConfigError) as info:
        visual_servo_scenario_from_mapping(raw)
    assert info.value.field == 'scenario.measurement.mode'


def test_file_name_must_match(tmp_path):
    raw = _raw()
    path = tmp_path / 'other.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError) as info:
        load_visual_servo_scenario(path)
    assert info.value.field == 'other.name'


@pytest.mark.parametrize('name, case', _cases())
def test_scenario_meets_its_criteria(name, case):
    log, results = _checked(name, case)
    failed = [str(r) for r in results if not r.passed]
    assert not failed, failed
    expected_diverged = False
    assert log.diverged == expected_diverged


def test_s1_leaves_the_frame_for_30_frames():
    log, _ = _checked('visual_servo_s1', 'nominal')
    assert metrics.metric_value(log, 'frames_outside') == 30
    outside_t = log.t[log.outside]
    # two transients (t ≈ 0.22–0.40 s and 0.88–1.22 s)
    assert np.all(((outside_t > 0.19) & (outside_t < 0.41)) | ((outside_t > 0.85) & (outside_t < 1.25)))
    v_tip = 120 - log.features[:, 3]
    assert 250 < v_tip.max() < 265                               # about 20 px below the bottom edge
    z_tip = feature_points(log.q, log.config.geometry)[:, 1, 2]
    assert z_tip.min() == pytest.approx(-0.081, abs=5e-4)        # 8 cm below the base point
    assert log.metrics()['frames_lost'] == 0                     # ideal mode does not image


def test_s8_counts_29_outside_frames_and_big_errors_near_q1_zero():
    log, _ = _checked('visual_servo_s8', 'nominal')
    assert metrics.metric_value(log, 'frames_outside') == 29
    rec_err = np.degrees(np.abs(log.phi_rec - log.q))
    k = int(np.argmax(rec_err.max(axis=1)))
    assert rec_err[k].max() == pytest.approx(5.56, abs=0.05)      # 5.56 deg at t = 0.14 s
    assert log.t[k] == pytest.approx(0.14) and abs(np.degrees(log.q[k, 0])) < 3


def test_summary_and_check_report_the_headline_figures():
    log, results = _checked('visual_servo_s1', 'nominal')
    s = log.metrics()
    assert [w['window'] for w in s['windows']] == [(0.0, 5.0), (5.0, 15.0)]
    assert s['windows'][0]['settle_1deg'] == pytest.approx([1.82, 2.16, 1.68])
    assert s['windows'][1]['settle_0.1deg'] == pytest.approx([3.48, 3.36, 2.76])
    assert s['windows'][0]['tau_peak'] == pytest.approx([0.775, 0.8394, 1.0281], abs=1e-4)
    assert s['frames_outside'] == 30 and s['frames_lost'] == 0 and not s['diverged']
    assert all(r.passed for r in results) and len(results) == 12
    assert str(results[0]).startswith('PASS tau_at at 0 s')


def test_n1_literal_gravity_misses_the_set_point():
    log, _ = _checked('visual_servo_n1', 'nominal')
    assert np.all(metrics.metric_value(log, 'abs_err_end', (5, 15))[1:] > 40)


def test_n2_degrees_at_50_hz_oscillate_with_torques_near_2k1():
    log, _ = _checked('visual_servo_n2', 'nominal')
    assert metrics.metric_value(log, 'abs_err_max', (10, 15)).max() > 30
    assert np.all(metrics.metric_value(log, 'tau_peak') > 0.95 * np.array([2 * 7.65, 2 * 2.25, 2 * 1.75]) - 0.1)


def test_euler_filter_and_substeps_agree_with_zoh():
    sc = _scenario('visual_servo_s1')
    zoh, _ = _checked('visual_servo_s1', 'nominal')
    cfg = run_config(sc)
    euler = simulate.simulate(cfg.__class__(**{**cfg.__dict__, 'gains': cfg.gains.overridden({'filter': 'euler'})}))
    for w in ((0, 5), (5, 15)):
        assert np.max(np.abs(metrics.metric_value(euler, 'err_end', w) - metrics.metric_value(zoh, 'err_end', w))) \
            < 0.003
    # RK4 with 0.5 ms and 2 ms sub-steps: identical to 4 decimals (deg)
    for n_sub in (10, 40):
        other = simulate.run(sc, n_sub=n_sub)
        assert np.max(np.abs(np.degrees(other.q - zoh.q))) < 1e-4


@pytest.mark.slow
def test_image_path_changes_little_against_the_ideal_measurement():
    ideal, _ = _checked('visual_servo_s1', 'nominal')
    image, _ = _checked('visual_servo_s1_image', 'nominal')
    assert image.metrics()['frames_lost'] >= image.metrics()['frames_outside'] > 0
    assert set(image.lost_reasons) <= {'no_marker', 'border', 'merged'}
    for w in ((0, 5), (5, 15)):
        d_settle = metrics.metric_value(image, 'settle', w, threshold_deg=1.0) - \
            metrics.metric_value(ideal, 'settle', w, threshold_deg=1.0)
        assert np.all(np.abs(d_settle) < 1.2)
    assert np.all(metrics.metric_value(image, 'abs_err_end', (5, 15)) < 0.005)


def test_safe_policy_applies_gravity_compensation_on_lost_frames():
    log = simulate.run('visual_servo_s1', mode='exact', image=True, on_lost='safe', use_elbow=False, duration=0.5)
    assert log.lost.any()
    for k in np.flatnonzero(log.lost):
        np.testing.assert_allclose(log.tau[k], gravity_compensation(log.phi_d[k], run_config(
            _scenario('visual_servo_s1')).gains))
        assert np.all(np.isnan(log.z[k]))


def test_image_path_starting_with_the_tip_outside_the_frame_holds_the_known_pose():
    q0 = np.radians([0.0, -90.0, 0.0])             # arm hanging down: the tip is below the image at frame 0
    log = simulate.run('visual_servo_s1_image', q0=q0, duration=0.1)
    assert log.outside[0] and log.lost[0]
    np.testing.assert_allclose(log.phi[0], q0)      # φ_0 is the known initial pose until both markers are seen
    assert not log.diverged and log.t.size == 5


def test_check_all_runs_every_case():
    out = simulate.check_all('visual_servo_s6')
    assert list(out) == ['inertia_x0.5', 'inertia_x2']
    assert all(all(r.passed for r in res) for _, res in out.values())
    # a criterion restricted to one case is checked on that case only
    assert len(out['inertia_x0.5'][1]) == len(out['inertia_x2'][1]) == 5
