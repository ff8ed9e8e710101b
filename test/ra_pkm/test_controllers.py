"""The RA-PKM controller object: modes, refusals, torque limit, signals, bumpless mode switching."""
import math

import numpy as np
import pytest

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ra_pkm import dynamics as dyn
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm import laws, simulate
from robust_control_ros.ra_pkm.controller_config import load_controller_config
from robust_control_ros.ra_pkm.controllers import RaPkmController
from robust_control_ros.ra_pkm.params import load_mechanism_params
from robust_control_ros.ra_pkm.scenarios import ra_pkm_scenario_from_mapping
from robust_control_ros.ra_pkm.timing import update_callable

OFFSET = np.array([4e-3, 3e-3, -2e-3])


def _sample(p, x=(0.03, -0.02), xd=(0.2, -0.1), xdd=(0.3, 0.4), offset=OFFSET):
    ref = np.concatenate((x, xd, xdd))
    q = kin.inverse_kinematics(p, x)
    F, _ = kin.ee_maps(p, q)
    qd = F @ np.asarray(xd)
    return np.concatenate((q[:3] + offset, qd[:3])), ref


def _controller(model, **overrides):
    return RaPkmController(model, load_controller_config(overrides))


@pytest.mark.parametrize('mode', laws.MODES)
def test_every_mode_gives_finite_bounded_torques_and_signals(model, p, mode):
    ctl = _controller(model, mode=mode)
    m, r = _sample(p)
    c = ctl.update(0.0, m, r)
    assert c.shape == (3,) and np.all(np.isfinite(c)) and np.all(np.abs(c) <= ctl.torque_limit)
    s = ctl.signals
    assert s['mode'] == mode
    np.testing.assert_array_equal(s['c'], c)
    np.testing.assert_allclose(s['ee_error'], s['x_hat'] - r[:2], atol=1e-18)
    assert s['prestress'] == pytest.approx(abs(s['eta'] @ c), abs=1e-18)
    np.testing.assert_allclose(s['c_null'], (s['eta'] @ c) * s['eta'], atol=1e-18)
    if mode == 'pd':
        np.testing.assert_allclose(c, -10 * (m[:3] - kin.inverse_kinematics(p, r[:2])[:3])
                                   - 0.4 * (m[3:] - (kin.ee_maps(p, kin.inverse_kinematics(p, r[:2]))[0] @ r[2:4])[:3]),
                                   atol=1e-14)
        assert s['prestress'] > 1e-2          # the offset's antagonism
    else:
        assert s['prestress'] < 1e-15         # antagonism-free at q̂
    if mode in ('apd', 'ctc'):
        assert s['pair'] in (1, 2, 3) and s['pair_det'] > 0.05
    if mode == 'ctc_minimal':
        assert s['pair'] == 1 and s['cond_J1'] > 1


def test_a_setpoint_reference_of_two_numbers_means_zero_velocity_and_acceleration(model, p):
    m, r = _sample(p, xd=(0, 0), xdd=(0, 0))
    a, b = _controller(model, mode='ctc'), _controller(model, mode='ctc')
    np.testing.assert_array_equal(a.update(0.0, m, r[:2]), b.update(0.0, m, r))


@pytest.mark.parametrize('bad, what', [
    (dict(measurement=[0.0] * 5), 'entries'),
    (dict(measurement=[math.nan] + [0.0] * 5), 'finite'),
    (dict(measurement='abc'), 'numbers'),
    (dict(reference=[0.0, 0.0, math.inf, 0, 0, 0]), 'finite'),
    (dict(reference=[0.0, 0.0, 0.0]), 'entries'),
    (dict(reference=[0.0, -0.5]), 'out of reach'),
    (dict(t=math.nan), 'time'),
])
def test_bad_input_is_refused_and_leaves_the_state(model, p, bad, what):
    m, r = _sample(p)
    ctl, twin = _controller(model, mode='ctc'), _controller(model, mode='ctc')
    ctl.update(0.0, m, r)
    twin.update(0.0, m, r)
    before = ctl.signal_vector
    args = dict(t=1e-3, measurement=m, reference=r)
    args.update(bad)
    with pytest.raises(CommandError, match=what):
        ctl.update(args['t'], args['measurement'], args['reference'])
    np.testing.assert_array_equal(ctl.signal_vector, before)
    np.testing.assert_array_equal(ctl.update(1e-3, m, r), twin.update(1e-3, m, r))


def test_irreconcilable_angles_are_refused(model, p):
    """A flipped working mode (assembly change) or an angle far from any closure: CommandError."""
    x = np.array([0.02, 0.01])
    flipped = load_mechanism_params(overrides={'working_mode': [1, -1, 1]}).vector()
    q_flip = kin.inverse_kinematics(flipped, x)
    for mode in ('pd', 'ctc'):
        ctl = _controller(model, mode=mode)
        with pytest.raises(CommandError, match='reconciled|reachable'):
            ctl.update(0.0, np.concatenate((q_flip[:3], np.zeros(3))), x)
        q = kin.inverse_kinematics(p, x)
        ctl.update(0.0, np.concatenate((q[:3], np.zeros(3))), x)
        with pytest.raises(CommandError, match='reconciled|reachable'):
            ctl.update(1e-3, np.concatenate((q[:3] + [0.4, 0.0, 0.0], np.zeros(3))), x)
        assert ctl.x_hat is not None and np.linalg.norm(ctl.x_hat - x) < 1e-12   # estimate kept


def test_fuzzed_input_never_gives_a_non_finite_torque(model, p):
    rng = np.random.default_rng(7)
    m0, r0 = _sample(p)
    for mode in laws.MODES:
        ctl = _controller(model, mode=mode)
        for k in range(300):
            m = m0 + rng.normal(size=6) * rng.choice([1e-3, 0.1, 1.0, 1e3, 1e300])
            r = r0 + rng.normal(size=6) * rng.choice([1e-3, 0.05, 1.0, 1e6])
            try:
                c = ctl.update(k * 1e-3, m, r)
            except CommandError:
                continue
            assert np.all(np.isfinite(c)) and np.all(np.abs(c) <= ctl.torque_limit)


def test_torque_limit_is_always_enforced(model, p):
    ctl = _controller(model, mode='pd', torque_limit=1e-3)
    m, r = _sample(p)
    c = ctl.update(0.0, m, r)
    assert np.max(np.abs(c)) == pytest.approx(1e-3) and ctl.signals['saturated'] == 1.0
    assert np.max(np.abs(ctl.signals['c_raw'])) > 1e-2
    ctl.set_torque_limit(10.0)
    assert ctl.signals['saturated'] == 1.0     # signals describe the last update
    assert np.max(np.abs(ctl.update(1e-3, m, r))) > 1e-2 and ctl.signals['saturated'] == 0.0
    for bad in (0.0, -1.0, math.inf, 'x', True):
        with pytest.raises(ConfigError):
            ctl.set_torque_limit(bad)


def test_set_mode_rejects_unknown_names(model):
    ctl = _controller(model, mode='pd')
    with pytest.raises(ConfigError) as exc:
        ctl.set_mode('lqr')
    assert exc.value.field == 'mode' and ctl.mode == 'pd'


def test_reset_forgets_the_warm_start(model, p):
    ctl = _controller(model, mode='ctc')
    m, r = _sample(p)
    first = ctl.update(0.0, m, r)
    ctl.update(1e-3, m, r)
    ctl.reset()
    assert ctl.x_hat is None and np.all(np.isnan(ctl.signal_vector[:8]))
    np.testing.assert_array_equal(ctl.update(0.0, m, r), first)


def test_prestress_setting(model, p):
    m, r = _sample(p, offset=np.zeros(3))
    ctl = _controller(model, mode='ctc', prestress=0.1)
    ctl.update(0.0, m, r)
    assert ctl.signals['prestress'] == pytest.approx(0.1, abs=1e-12)


def _switch_run(switch_time):
    raw = dict(system='ra_pkm', name='switching', expect='pass', duration=8.0, reference={'kind': 'triangle'},
               plant={'offset': OFFSET.tolist()},
               cases=[{'name': 'sw', 'controller': {'mode': 'pd', 'switch_time': switch_time},
                       'switches': [{'t': 2.0, 'mode': 'pd_af'}, {'t': 2.5, 'mode': 'apd'}, {'t': 3.0, 'mode': 'ctc'},
                                    {'t': 3.5, 'mode': 'pd'}, {'t': 4.0, 'mode': 'ctc_minimal'},
                                    {'t': 4.2, 'mode': 'ctc'}, {'t': 7.0, 'mode': 'pd'}]}],
               criteria=[{'metric': 'max_torque', 'le': 1.0}])
    sc = ra_pkm_scenario_from_mapping(raw)
    return simulate.run(sc, sc.cases[0]), [t for t, _ in sc.cases[0].switches]


@pytest.mark.slow
def test_mode_switches_in_closed_loop_are_bumpless():
    """Hard switches step the torque by up to 0.04 N·m (PD's prestress vs the antagonism-free laws); the fade
    keeps every sample-to-sample change at the level of the laws' own (< 1e-3 N·m)."""
    soft, times = _switch_run(0.05)
    hard, _ = _switch_run(0.0)
    assert not soft.failed and not hard.failed
    j_soft = np.max(np.abs(np.diff(soft.c, axis=0)), axis=1)
    j_hard = np.max(np.abs(np.diff(hard.c, axis=0)), axis=1)
    ks = [int(round(t / 1e-3)) - 1 for t in times]
    assert max(j_hard[k] for k in ks) > 0.03
    for k in ks:
        assert np.max(j_soft[k:k + 100]) <= j_hard[k] / 20 + 2e-4
    assert np.max(j_soft[10:]) < 1e-3
    np.testing.assert_array_equal(np.unique(soft.mode), np.arange(5))
    assert soft.metrics()['rest_torque_norm'] > 0.03        # PD again at the end: the offset prestress is back


def test_update_callable_runs_one_ctc_update():
    f = update_callable('ctc')
    c = f()
    assert c.shape == (3,) and np.all(np.isfinite(c))
    np.testing.assert_array_equal(f(), c)


@pytest.mark.parametrize('overrides, field', [
    ({'mode': 'lqr'}, 'controller.mode'),
    ({'torque_limit': 0}, 'controller.torque_limit'),
    ({'gains': {'pd': {'k_p': [10, 10]}}}, 'controller.gains.pd.k_p'),
    ({'gains': {'ctc': {'k_d': -1}}}, 'controller.gains.ctc.k_d'),
    ({'minimal_pair': [2, 1]}, 'controller.minimal_pair'),
    ({'estimator': {'iterations': 0}}, 'controller.estimator.iterations'),
    ({'Ts': 1.0}, 'controller.Ts'),
    ({'typo': 1}, 'controller.typo'),
])
def test_controller_config_is_strict(overrides, field):
    with pytest.raises(ConfigError) as exc:
        load_controller_config(overrides)
    assert exc.value.field == field


def test_default_controller_config_values():
    cfg = load_controller_config()
    assert cfg.Ts == 1e-3 and cfg.mode == 'pd' and cfg.iterations == 3 and cfg.tolerance == 1e-12
    for mode, (kp, kd) in (('pd', (10, 0.4)), ('pd_af', (10, 0.4)), ('apd', (10, 0.4)), ('ctc', (900, 60)),
                           ('ctc_minimal', (900, 60))):
        np.testing.assert_array_equal(cfg.gains_of(mode)[0], kp)
        np.testing.assert_array_equal(cfg.gains_of(mode)[1], kd)
    assert dyn.PAIRS[cfg.minimal_pair] == (0, 1) and cfg.pinv == 'explicit' and cfg.af_form == 'force'
