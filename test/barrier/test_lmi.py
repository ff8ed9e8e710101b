"""Paper Sec. VI-B/C (eq. 31-38): error model, LMI design of the PD gains, Prop-3 checks, Fig. 10.

Check values: the package's LMI tables (k_p is not unique at alpha = 0), the optimal_inaccurate rule and the
delayed-loop gain margins by bisection.
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from robust_control_ros.barrier import lmi
from robust_control_ros.barrier.params import default_barrier_params
from robust_control_ros.errors import ConfigError

PI_6, PI_18 = math.pi / 6, math.pi / 18

# alpha -> (gamma*, true Hinf, k_p, k_d, poles)
TABLE_PI_6 = {
    4: (42.348, 36.78, 1.3486, 0.2325, (-4.89, -38.41)),
    8: (45.044, 34.19, 2.7047, 0.2560, (-10.42, -36.15)),
    10: (46.458, 33.04, 3.3853, 0.2677, (-13.65, -34.56)),
    12: (47.917, 31.96, 4.0671, 0.2793, (-17.56, -32.27)),
    16: (50.986, 30.01, 5.4343, 0.3026, (-26.53 + 7.29j, -26.53 - 7.29j)),
    20: (54.270, 28.29, 6.8059, 0.3257, (-28.15 + 12.50j, -28.15 - 12.50j)),
    24: (57.793, 26.74, 8.1652, 0.3491, (-29.78 + 15.84j, -29.78 - 15.84j)),
    28: (61.632, 25.21, 9.4234, 0.3751, (-31.59 + 17.76j, -31.59 - 17.76j)),
    32: (65.883, 23.83, 10.6674, 0.4014, (-33.42 + 19.22j, -33.42 - 19.22j)),
    36: (72.861, 22.12, 11.4823, 0.4384, (-36.00 + 17.44j, -36.00 - 17.44j)),
    38: (88.061, 20.95, 11.4823, 0.4671, (-38.00 + 12.49j, -38.00 - 12.49j)),
}
TABLE_PI_18 = {
    4: (42.959, 36.29, 1.1806, 0.2367, (-4.14, -39.75)),
    8: (46.618, 33.32, 2.3556, 0.2647, (-8.31, -39.48)),
    12: (50.935, 30.79, 3.5265, 0.2929, (-12.55, -39.17)),
    16: (56.109, 28.62, 4.6940, 0.3211, (-16.87, -38.78)),
    20: (62.432, 26.73, 5.8589, 0.3494, (-21.35, -38.24)),
    24: (70.338, 25.06, 7.0217, 0.3777, (-26.21, -37.32)),
    28: (80.512, 23.60, 8.1827, 0.4061, (-33.75 + 1.16j, -33.75 - 1.16j)),
    30: (86.779, 22.92, 8.7627, 0.4203, (-34.74 + 3.79j, -34.74 - 3.79j)),
    32: (94.098, 22.29, 9.3423, 0.4345, (-35.73 + 5.04j, -35.73 - 5.04j)),
    36: (113.167, 21.12, 10.5007, 0.4630, (-37.71 + 6.42j, -37.71 - 6.42j)),
    38: (125.913, 20.57, 11.0795, 0.4772, (-38.70 + 6.79j, -38.70 - 6.79j)),
}


@pytest.fixture(scope='module')
def p():
    return default_barrier_params()


@pytest.fixture(scope='module')
def settings():
    return lmi.default_lmi_settings()


@pytest.fixture(scope='module')
def raw_curves(p, settings):
    return lmi.tradeoff_curves(p, settings=settings)


@pytest.fixture(scope='module')
def curves(raw_curves, settings):
    """Both trade-off curves on the alpha grids of the settings file: {theta: {alpha: design}}."""
    return {round(g.theta_sector, 12): dict(zip(g.alpha_decay, raw_curves[g.theta_sector])) for g in settings.tradeoff}


def _sorted_poles(poles):
    return sorted(np.asarray(poles, dtype=complex), key=lambda z: (round(z.real, 6), z.imag))


# ------------------------------------------------------------------------------------------------ error model (34)
def test_error_model_eq_34_signs_and_numbers(p):
    m = lmi.error_model(p)
    assert m.a22 == pytest.approx(-10.906, rel=1e-4)
    assert m.b2 == pytest.approx(-139.345, rel=1e-5)
    assert m.E2 == pytest.approx(1592.52, rel=1e-5)
    np.testing.assert_allclose(m.A, [[0.0, 1.0], [0.0, m.a22]])
    np.testing.assert_allclose(m.B, [[0.0], [m.b2]])
    np.testing.assert_allclose(m.C, [[0.0, 1.0]])
    # Lemma 3: [B | AB] has full rank
    assert np.linalg.matrix_rank(np.hstack([m.B, m.A @ m.B])) == 2
    # the printed sign of (32) flips b2 only
    printed = lmi.error_model(p, printed_input_sign=True)
    assert printed.b2 == pytest.approx(-m.b2) and printed.a22 == m.a22


def test_error_model_vertices_are_plus_minus_20_percent(p, settings):
    m = lmi.error_model(p)
    verts = m.vertices(settings.a22_spread, settings.b2_spread)
    a22s = sorted({A[1, 1] for A, _ in verts})
    b2s = sorted({B[1, 0] for _, B in verts})
    assert len(verts) == 4
    np.testing.assert_allclose(a22s, sorted([1.2 * m.a22, 0.8 * m.a22]))
    np.testing.assert_allclose(b2s, sorted([1.2 * m.b2, 0.8 * m.b2]))


# ------------------------------------------------------------------------------------------------ trade-off (Fig. 10)
@pytest.mark.parametrize('theta, table', [(PI_6, TABLE_PI_6), (PI_18, TABLE_PI_18)], ids=['pi_6', 'pi_18'])
def test_tradeoff_curves_of_fig_10_within_1_percent(curves, theta, table):
    curve = curves[round(theta, 12)]
    for alpha, (gamma, hinf, k_p, k_d, poles) in table.items():
        d = curve[alpha]
        assert d is not None, f'alpha={alpha}: no certified design'
        assert d.gamma == pytest.approx(gamma, rel=0.01), alpha
        assert d.k_p == pytest.approx(k_p, rel=0.01), alpha
        assert d.k_d == pytest.approx(k_d, rel=0.01), alpha
        assert d.hinf_norm == pytest.approx(hinf, rel=0.01), alpha
        np.testing.assert_allclose(_sorted_poles(d.closed_loop_poles), _sorted_poles(poles), rtol=0.01, atol=0.02)
        assert d.robust == 'paper' and d.status in ('optimal', 'optimal_inaccurate')


@pytest.mark.parametrize('theta', [PI_6, PI_18], ids=['pi_6', 'pi_18'])
def test_tradeoff_alpha_zero_only_k_d_and_gamma(curves, theta):
    # k_p is not unique at alpha = 0
    d = curves[round(theta, 12)][0]
    assert d.k_d == pytest.approx(0.2089, rel=0.01)
    assert 39.81 <= d.gamma <= 39.83
    assert d.k_p >= 0.0


@pytest.mark.parametrize('theta', [PI_6, PI_18], ids=['pi_6', 'pi_18'])
def test_tradeoff_reading_of_fig_10(curves, theta):
    """gamma* grows with alpha, the true Hinf norm falls, and gamma* certifies it."""
    designs = [d for _, d in sorted(curves[round(theta, 12)].items())]
    gammas = np.array([d.gamma for d in designs])
    hinf = np.array([d.hinf_norm for d in designs])
    assert np.all(np.diff(gammas) > 0.0)
    assert np.all(np.diff(hinf) < 0.0)
    assert np.all(hinf <= gammas)


def test_narrow_sector_curve_lies_above_wide_one(curves):
    wide, narrow = curves[round(PI_6, 12)], curves[round(PI_18, 12)]
    for alpha in (4, 8, 12, 16, 20, 24, 28, 32, 36, 38):
        assert narrow[alpha].gamma > wide[alpha].gamma


def test_k_p_saturates_at_rho_squared_over_b2(p, curves):
    # for alpha >= 36 (pi/6) omega_n = rho, k_p = rho^2/|b2| = 11.48
    m = lmi.error_model(p)
    for alpha in (36, 38):
        assert curves[round(PI_6, 12)][alpha].k_p == pytest.approx(p.rho ** 2 / abs(m.b2), rel=1e-3)


# ------------------------------------------------------------------------------------------------ operating points
def test_operating_points_of_fig_10(p, settings):
    designs = lmi.operating_point_designs(p, settings=settings)
    expected = [((10.0, PI_6), (3.385, 0.2677)), ((20.0, PI_6), (6.806, 0.3257)), ((30.0, PI_18), (8.763, 0.4203))]
    assert len(designs) == len(expected)
    for d, ((alpha, theta), (k_p, k_d)) in zip(designs, expected):
        assert (d.alpha_decay, d.theta_sector) == (alpha, pytest.approx(theta))
        assert d.k_p == pytest.approx(k_p, rel=1e-3)
        assert d.k_d == pytest.approx(k_d, rel=1e-3)


def test_optional_operating_point_20_pi_18(p, settings):
    d = lmi.design_pd_gains(p, 20.0, PI_18, settings=settings)
    np.testing.assert_allclose(d.K, [[5.859, 0.3494]], rtol=1e-3)


# ------------------------------------------------------------------------------------------------ Proposition 3
def test_prop3_checks_at_20_pi_6(p, settings):
    d = lmi.design_pd_gains(p, 20.0, PI_6, settings=settings)
    assert all(c.passed for c in d.checks)
    names = {c.name for c in d.checks}
    assert {'decay', 'disk', 'damping', 'vertices hurwitz', 'hinf closed form', 'hinf numerical'} <= names
    assert {f'lmi (38) vertex {j}' for j in (1, 2, 3, 4)} <= names
    assert {'lmi (36a) W > 0', 'lmi (36b) decay', 'lmi (36c) sector', 'lmi (36d) disk', 'lmi (36e) L2 gain'} <= names
    # poles -28.145 +- 12.498j, |lambda| = 30.80, zeta = 0.914, Hinf = 28.29
    poles = d.closed_loop_poles
    np.testing.assert_allclose(sorted(poles.real), [-28.145, -28.145], atol=2e-3)
    np.testing.assert_allclose(sorted(np.abs(poles.imag)), [12.498, 12.498], atol=2e-3)
    assert np.max(np.abs(poles)) == pytest.approx(30.80, abs=0.01)
    assert np.min(-poles.real / np.abs(poles)) == pytest.approx(0.914, abs=1e-3)
    assert d.hinf_norm == pytest.approx(28.29, abs=0.01)
    assert d.check('hinf numerical').value == pytest.approx(d.hinf_norm, rel=1e-8)
    # the decay, disk and L2-gain LMIs are active (at the margin -eps_s), the sector is not
    for label in ('(36b) decay', '(36d) disk', '(36e) L2 gain'):
        assert -1e-5 < d.check(f'lmi {label}').value < 0.0
    assert d.check('lmi (36c) sector').value < -1e-4


def test_prop3_refuses_design_failing_a_region_check(p, settings):
    # with a negative slack the decay check demands Re(lambda) <= -alpha - 10 = -30, but the
    # optimum of (20, pi/6) sits at -28.15: the design must be refused with the failed check named
    strict = replace(settings, region_tol=-10.0)
    with pytest.raises(lmi.LmiDesignError, match="'decay' failed") as info:
        lmi.design_pd_gains(p, 20.0, PI_6, settings=strict)
    assert info.value.check == 'decay'
    assert info.value.excess == pytest.approx(-28.145 + 30.0, abs=0.01)


def test_prop_3_check_accepts_optimal_inaccurate_only_when_allowed(p, settings):
    # unscaled, CLARABEL returns optimal_inaccurate at (36, pi/18): accepted after the checks,
    # refused when inaccurate statuses are not accepted
    unscaled = replace(settings, scaling_enabled=False)
    d = lmi.design_pd_gains(p, 36.0, PI_18, settings=unscaled)
    assert d.status == 'optimal_inaccurate'
    assert d.gamma == pytest.approx(113.167, rel=0.01)
    with pytest.raises(lmi.LmiDesignError) as info:
        lmi.design_pd_gains(p, 36.0, PI_18, settings=replace(unscaled, accept_inaccurate=False))
    assert info.value.check == 'status' and info.value.status == 'optimal_inaccurate'


def test_state_scaling_gives_identical_gains(p, settings):
    unscaled = replace(settings, scaling_enabled=False)
    for alpha, theta in ((10.0, PI_6), (20.0, PI_6), (30.0, PI_18)):
        a = lmi.design_pd_gains(p, alpha, theta, settings=settings)
        b = lmi.design_pd_gains(p, alpha, theta, settings=unscaled)
        np.testing.assert_allclose(a.K, b.K, rtol=1e-4)
        assert a.gamma == pytest.approx(b.gamma, rel=1e-4)


def test_hinf_numerical_agrees_with_closed_form(p):
    m = lmi.error_model(p)
    rng = np.random.default_rng(7)
    for _ in range(20):
        K = np.array([[rng.uniform(0.0, 12.0), rng.uniform(0.05, 0.6)]])
        closed = lmi.hinf_norm_closed_form(m, K)
        numerical = lmi.hinf_norm_numerical(m.closed_loop(K), m.E, m.C)
        assert numerical == pytest.approx(closed, rel=1e-8)
        # and a plain frequency sweep never exceeds it
        w = np.logspace(-2, 4, 4000)
        resp = [abs((m.C @ np.linalg.solve(1j * wi * np.eye(2) - m.closed_loop(K), m.E))[0, 0]) for wi in w]
        assert max(resp) <= closed * (1 + 1e-9)
    assert lmi.hinf_norm_closed_form(m, [[-1.0, 0.2]]) == math.inf
    assert lmi.hinf_norm_numerical(m.closed_loop(np.array([[-1.0, 0.2]])), m.E, m.C) == math.inf


# ------------------------------------------------------------------------------------------------ robust variants (38)
def test_paper_robust_variant_38_is_inactive(p, settings):
    for alpha, theta in ((4.0, PI_6), (20.0, PI_6), (36.0, PI_6), (24.0, PI_18)):
        nominal = lmi.design_pd_gains(p, alpha, theta, settings=settings, robust='none')
        paper = lmi.design_pd_gains(p, alpha, theta, settings=settings, robust='paper')
        np.testing.assert_allclose(paper.K, nominal.K, rtol=1e-3)
        assert paper.gamma == pytest.approx(nominal.gamma, rel=1e-4)


def test_full_robust_variant_of_eq_38(p, settings):
    d = lmi.design_pd_gains(p, 10.0, PI_6, settings=settings, robust='full')
    assert d.gamma == pytest.approx(83.58, rel=1e-3)
    np.testing.assert_allclose(d.K, [[2.941, 0.2227]], rtol=1e-3)
    # every vertex is certified: region and Hinf <= gamma
    for j in (1, 2, 3, 4):
        for check in ('decay', 'disk', 'damping', 'hinf numerical'):
            assert d.check(f'{check} @ vertex {j}').passed
        assert d.check(f'lmi (36e) L2 gain @ vertex {j}').passed


def test_full_robust_variant_infeasible_at_18_pi_6(p, settings):
    assert lmi.design_pd_gains(p, 17.95, PI_6, settings=settings, robust='full').gamma > 83.58
    with pytest.raises(lmi.LmiDesignError) as info:
        lmi.design_pd_gains(p, 18.0, PI_6, settings=settings, robust='full')
    assert info.value.check == 'status'
    limit = lmi.max_feasible_alpha_decay(p, PI_6, lo=17.9, hi=18.0, tol=0.005, settings=settings, robust='full')
    assert 17.95 <= limit <= 17.985
    assert lmi.tradeoff_curve(p, PI_6, [17.0, 18.0], settings=settings, robust='full')[1] is None


# ------------------------------------------------------------------------------------------------ D1
def test_wrong_sign_b_gives_negative_gains_D1(p, settings):
    printed = lmi.error_model(p, printed_input_sign=True)
    d = lmi.design_pd_gains(p, 10.0, PI_6, settings=settings, model=printed)
    np.testing.assert_allclose(d.K, [[-3.385, -0.2677]], rtol=1e-3)
    # applied to the true model these gains make the loop unstable
    true = lmi.error_model(p)
    assert np.max(np.linalg.eigvals(true.closed_loop(d.K)).real) > 0.0


# ------------------------------------------------------------------------------------------------ sampled-data margins
@pytest.mark.parametrize('K, radius, radius_delayed, margin', [
    ((3.385, 0.2677), 0.873, 0.875, 2.65),
    ((6.806, 0.3257), 0.715, 0.757, 2.06),
    ((8.763, 0.4203), 0.755, 0.800, 1.60),
    ((11.48, 0.467), None, None, 1.39),
], ids=['L10', 'L20', 'L30', 'rho_limited'])
def test_discrete_margins_with_one_sample_delay(p, K, radius, radius_delayed, margin):
    m = lmi.discrete_margins(p, K)
    if radius is not None:
        assert m.spectral_radius == pytest.approx(radius, abs=1e-3)
        assert m.spectral_radius_delayed == pytest.approx(radius_delayed, abs=1e-3)
    assert m.gain_margin_delayed == pytest.approx(margin, abs=0.006)
    # definition: the delayed loop is stable just below the margin and unstable just above it
    m_below = lmi.discrete_margins(p, np.asarray(K) * m.gain_margin_delayed * 0.999)
    m_above = lmi.discrete_margins(p, np.asarray(K) * m.gain_margin_delayed * 1.001)
    assert m_below.spectral_radius_delayed < 1.0 < m_above.spectral_radius_delayed


def test_discrete_margins_of_destabilising_gain(p):
    m = lmi.discrete_margins(p, [-3.385, -0.2677])
    assert m.spectral_radius > 1.0 and m.gain_margin_delayed < 1.0


# ------------------------------------------------------------------------------------------------ inputs
@pytest.mark.parametrize('alpha, theta, field', [
    (40.0, PI_6, 'alpha_decay'), (55.0, PI_6, 'alpha_decay'), (-1.0, PI_6, 'alpha_decay'),
    (float('nan'), PI_6, 'alpha_decay'), (10.0, 0.0, 'theta_sector'), (10.0, -0.1, 'theta_sector'),
    (10.0, 1.6, 'theta_sector'),
])
def test_infeasible_inputs_raise_config_error(p, settings, alpha, theta, field):
    with pytest.raises(ConfigError) as info:
        lmi.design_pd_gains(p, alpha, theta, settings=settings)
    assert info.value.field == field


def test_unknown_robust_variant_is_refused(p, settings):
    with pytest.raises(ConfigError) as info:
        lmi.design_pd_gains(p, 10.0, PI_6, settings=settings, robust='vertex')
    assert info.value.field == 'robust'


def _raw_section():
    import yaml

    from robust_control_ros.resources import config_path
    return yaml.safe_load(config_path('barrier', 'design.yaml').read_text())['lmi']


def test_settings_file_holds_the_design_values(settings):
    assert settings.strictness_margin == 1e-7
    assert settings.robust == 'paper'
    assert (settings.a22_spread, settings.b2_spread) == (0.2, 0.2)
    assert settings.state_scaling == (1.0, 10.0) and settings.disturbance_scaling == 1e-3
    assert settings.lmi_residual_tol == 1e-6 and settings.accept_inaccurate
    assert [tuple(pt) for pt in settings.operating_points] == [(10.0, PI_6), (20.0, PI_6), (30.0, PI_18)]
    grids = {round(g.theta_sector, 12): g.alpha_decay for g in settings.tradeoff}
    assert set(grids[round(PI_6, 12)]) == {0.0, *map(float, TABLE_PI_6)}
    assert set(grids[round(PI_18, 12)]) == {0.0, *map(float, TABLE_PI_18)}


@pytest.mark.parametrize('edit, field', [
    (lambda m: m.pop('strictness_margin'), 'lmi.strictness_margin'),
    (lambda m: m.update(robust='all'), 'lmi.robust'),
    (lambda m: m['prop3'].update(extra=1), 'lmi.prop3.extra'),
    (lambda m: m['vertex_spread'].update(a22=1.5), 'lmi.vertex_spread.a22'),
    (lambda m: m['scaling'].update(state=[1.0]), 'lmi.scaling.state'),
    (lambda m: m['operating_points'][0].update(theta_sector='pi'), 'lmi.operating_points[0].theta_sector'),
    (lambda m: m['tradeoff'][0].update(alpha_decay=[0, 'fast']), 'lmi.tradeoff[0].alpha_decay[1]'),
])
def test_settings_loader_names_the_bad_field(edit, field):
    mapping = _raw_section()
    edit(mapping)
    with pytest.raises(ConfigError) as info:
        lmi.lmi_settings_from_mapping(mapping)
    assert info.value.field == field


def test_settings_loader_prefix_for_a_merged_design_file():
    mapping = _raw_section()
    mapping['robust'] = 'maybe'
    with pytest.raises(ConfigError) as info:
        lmi.lmi_settings_from_mapping(mapping, where='design.lmi')
    assert info.value.field == 'design.lmi.robust'


# ------------------------------------------------------------------------------------------------ Fig. 10
def test_plot_tradeoff_writes_fig_10_png(raw_curves, p, settings, tmp_path):
    dots = lmi.operating_point_designs(p, settings=settings)
    out = lmi.plot_tradeoff(raw_curves, tmp_path / 'fig10.png', highlight=dots)
    data = out.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    assert len(data) > 20_000
