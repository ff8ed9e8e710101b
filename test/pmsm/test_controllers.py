"""Linearisation (chapter (35)–(54)) and the scheme-A/B controller objects: algebra and contracts."""
import math

import numpy as np
import pytest

from robust_control_ros import jit
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.pmsm import simulate
from robust_control_ros.pmsm import linearization as lin
from robust_control_ros.pmsm.controller_a import SchemeAController
from robust_control_ros.pmsm.controller_b import SchemeBController
from robust_control_ros.pmsm.params import default_motor_params, k_coeffs, load_gain_preset
from robust_control_ros.pmsm.plant import rhs
from robust_control_ros.pmsm.reference import cos_squared_reference
from robust_control_ros.pmsm.scenarios import load_pmsm_scenario

TAU = 1.25e-4
P_NOM = default_motor_params()
K = lin.coefficients(P_NOM)
K_ARRAY = k_coeffs(P_NOM)
# states inside the envelope (|Ω| ≤ 13 rad/s, |i| ≤ 6 A) and voltages / voltage rates
STATES = [(0.3, 12.0, 0.4, 2.5), (-1.0, -7.5, -1.2, -4.0), (2.0, 0.5, 3.0, 0.2), (0.0, 3.0, -5.5, 5.5)]
INPUTS = [(3.0, 14.0), (-2.0, -20.0), (0.5, 1.0), (10.0, -5.0)]
RATES = [(100.0, -4000.0), (-50.0, 2500.0), (0.0, 1.0e4), (300.0, 0.0)]


def _xdot(x, u):
    return rhs(x, u, 0.0, K_ARRAY, P_NOM.J)


def _directional(fun, x, xdot, h=1e-7):
    """Central difference of fun along the flow x → x + h·ẋ."""
    x = np.asarray(x, float)
    xdot = np.asarray(xdot, float)
    return (fun(x + h * xdot) - fun(x - h * xdot)) / (2.0 * h)


def test_coefficients_match_table_32():
    assert lin.coefficients(P_NOM) == pytest.approx(
        (19.135, 276.49, -0.91892, -122.22, 0.37778, 37.037, -300.88, -23.824, -970.59, 294.12), rel=2e-4)


@pytest.mark.parametrize('x, u', list(zip(STATES, INPUTS)))
def test_s2_third_derivative_is_A2_plus_B_u_eq37(x, u):
    # d/dt of θ̈ = (k1 x3 + k2) x4 + k3 x2 along the load-free model equals A2 + B21 u1 + B22 u2 (37)
    theta_ddot = lambda y: _xdot(y, u)[1]
    fd = _directional(theta_ddot, x, _xdot(x, u))
    (_, _), (b21, b22) = lin.B_matrix(K, x[2], x[3])
    assert lin.A2(K, x[1], x[2], x[3]) + b21 * u[0] + b22 * u[1] == pytest.approx(fd, rel=1e-6)


@pytest.mark.parametrize('x, u', list(zip(STATES, INPUTS)))
def test_s1_derivative_is_A1_plus_k6_u1_eq35(x, u):
    assert lin.A1(K, x[1], x[2], x[3]) + K[5] * u[0] == pytest.approx(_xdot(x, u)[2], rel=1e-12)


@pytest.mark.parametrize('x, u, v', list(zip(STATES, INPUTS, RATES)))
def test_dynamic_extension_A1p_A2p_are_lie_derivatives_eq51(x, u, v):
    # flow of the extended state (x, u) with u̇ = v
    def third(y):
        (_, _), (b21, b22) = lin.B_matrix(K, y[2], y[3])
        return lin.A2(K, y[1], y[2], y[3]) + b21 * y[4] + b22 * y[5]

    def id_dot(y):
        return lin.A1(K, y[1], y[2], y[3]) + K[5] * y[4]

    y = np.array(list(x) + list(u))
    ydot = np.array(list(_xdot(x, u)) + list(v))
    (_, _), (b21, b22) = lin.Bp_matrix(K, x[2], x[3])
    fourth = lin.A2p(K, x[1], x[2], x[3], *u) + b21 * v[0] + b22 * v[1]
    assert fourth == pytest.approx(_directional(third, y, ydot), rel=1e-6)
    second = lin.A1p(K, x[1], x[2], x[3], *u) + K[5] * v[0]
    assert second == pytest.approx(_directional(id_dot, y, ydot), rel=1e-6)


@pytest.mark.parametrize('x', STATES)
def test_decoupled_control_inverts_B_eq43(x):
    w1, w2, a1, a2 = 5.0, -3300.0, 12.0, 4.0e4
    u1, u2 = lin.decoupled_control(K, w1, w2, a1, a2, x[2], x[3])
    (b11, _), (b21, b22) = lin.B_matrix(K, x[2], x[3])
    assert b11 * u1 == pytest.approx(w1 - a1, rel=1e-12)
    assert b21 * u1 + b22 * u2 == pytest.approx(w2 - a2, rel=1e-12)
    det = b11 * b22
    assert det == pytest.approx(P_NOM.P * ((P_NOM.Ld - P_NOM.Lq) * x[2] + P_NOM.psi_f)
                                / (P_NOM.J * P_NOM.Ld * P_NOM.Lq), rel=1e-12)


def test_decoupling_guard_refuses_near_singular_B_of_eq_38():
    # with k1 scaled up the singular i_d moves inside ±6 A; the guard must refuse there
    k = list(K)
    k[0] = -K[1] / 3.0          # singular at i_d = 3 A
    with pytest.raises(CommandError):
        lin.B_matrix(tuple(k), 3.0, 1.0)
    lin.B_matrix(tuple(k), 0.0, 1.0)   # far from it: fine


# ----------------------------------------------------------------------------------- controller objects
REF = cos_squared_reference()


def _drive(ctrl, n, theta0=0.0):
    """Feed a slightly perturbed synthetic measurement sequence; return the outputs."""
    out = []
    for j in range(n):
        t = j * TAU
        r = REF(t)
        out.append(ctrl.update(t, r[0] + theta0 + 1e-4 * math.sin(50 * t), (1e-3 * math.cos(30 * t), 0.1), r))
    return out


@pytest.mark.parametrize('make', [
    lambda: SchemeAController(P_NOM, 'scheme_a_chapter', TAU, tl_comp=True),
    lambda: SchemeBController(P_NOM, 'scheme_b_recommended', TAU, observer_in_loop=False),
    lambda: SchemeBController(P_NOM, 'scheme_b_recommended', TAU, observer_in_loop=True),
], ids=['A_tl_comp', 'B_measured', 'B_observer'])
@pytest.mark.parametrize('bad', [math.nan, math.inf])
def test_non_finite_measurement_raises_and_leaves_state_untouched(make, bad):
    ctrl, twin = make(), make()
    _drive(ctrl, 40)
    _drive(twin, 40)
    t = 40 * TAU
    r = REF(t)
    with pytest.raises(CommandError):
        ctrl.update(t, bad, (0.0, 0.1), r)
    with pytest.raises(CommandError):
        ctrl.update(t, r[0], (bad, 0.1), r)
    with pytest.raises(CommandError):
        ctrl.update(t, r[0], (0.0, 0.1), (r[0], bad, r[2], r[3], r[4]))
    # the refused samples left no trace: the next outputs equal those of a controller that never saw them
    for j in range(40, 60):
        tj = j * TAU
        rj = REF(tj)
        meas = (rj[0] + 1e-4 * math.sin(50 * tj), (1e-3 * math.cos(30 * tj), 0.1), rj)
        assert ctrl.update(tj, *meas) == twin.update(tj, *meas)


def test_scheme_a_reset_restarts_from_scratch():
    ctrl = SchemeAController(P_NOM, 'scheme_a_chapter', TAU, tl_comp=True)
    first = _drive(ctrl, 30, theta0=0.01)
    ctrl.reset()
    assert _drive(ctrl, 30, theta0=0.01) == first
    assert ctrl.signals is not None and math.isfinite(ctrl.signals.tl_hat)


def test_scheme_b_reset_restarts_from_scratch():
    ctrl = SchemeBController(P_NOM, 'scheme_b_recommended', TAU)
    first = _drive(ctrl, 30, theta0=0.01)
    assert (ctrl.u_d, ctrl.u_q) != (0.0, 0.0)
    ctrl.reset()
    assert (ctrl.u_d, ctrl.u_q) == (0.0, 0.0)
    assert _drive(ctrl, 30, theta0=0.01) == first


def test_scheme_b_voltages_are_continuous_eq_54():
    # u_{k+1} = u_k + τ u̇_k: consecutive outputs differ by exactly τ times the logged rate
    ctrl = SchemeBController(P_NOM, 'scheme_b_recommended', TAU, observer_in_loop=False)
    prev = rate = None
    for j in range(50):
        t = j * TAU
        r = REF(t)
        u = ctrl.update(t, r[0] + 1e-4 * math.sin(50 * t), (1e-3 * math.cos(30 * t), 0.1), r)
        if prev is not None:
            assert u[0] - prev[0] == pytest.approx(TAU * rate[0], rel=1e-9, abs=1e-15)
            assert u[1] - prev[1] == pytest.approx(TAU * rate[1], rel=1e-9, abs=1e-15)
        prev, rate = u, (ctrl.signals.ud_dot, ctrl.signals.uq_dot)
    assert max(abs(rate[0]), abs(rate[1])) > 0.0


def test_scheme_a_uses_differentiated_speed_and_total_gain():
    ctrl = SchemeAController(P_NOM, 'scheme_a_robust', TAU)
    _drive(ctrl, 20, theta0=0.02)
    sg = ctrl.signals
    assert abs(sg.w2) == pytest.approx(1.0e6)           # α2 is the total gain (package rule)
    assert abs(sg.w1) in (0.0, 5.0)
    assert sg.x2_hat == pytest.approx(sg.z1 + REF(19 * TAU)[1])


def test_scheme_a_first_sample_initialises_differentiator_with_s2():
    ctrl = SchemeAController(P_NOM, 'scheme_a_chapter', TAU)
    ctrl.update(0.0, 0.05, (0.0, 0.0), REF(0.0))
    assert ctrl.signals.z0 == pytest.approx(0.05) and ctrl.signals.z1 == 0.0 and ctrl.signals.z2 == 0.0
    # pre-update convention: the next sample's z0 has moved by τ·v0 only
    ctrl.update(TAU, 0.05, (0.0, 0.0), REF(TAU))
    assert abs(ctrl.signals.z0 - 0.05) < 1e-3


def test_presets_of_the_other_scheme_are_refused():
    with pytest.raises(ConfigError, match='gains'):
        SchemeAController(P_NOM, 'scheme_b_recommended', TAU)
    with pytest.raises(ConfigError, match='gains'):
        SchemeBController(P_NOM, load_gain_preset('scheme_a_chapter'), TAU)
    with pytest.raises(ConfigError, match='tau'):
        SchemeAController(P_NOM, 'scheme_a_chapter', -1.0)


def test_scheme_b_position_only_needs_no_current_measurement():
    ctrl = SchemeBController(P_NOM, 'scheme_b_recommended', TAU, observer_in_loop=True)
    u = ctrl.update(0.0, 0.0, None, REF(0.0))
    assert u == (0.0, 0.0)
    with pytest.raises(CommandError):
        SchemeBController(P_NOM, 'scheme_b_recommended', TAU, observer_in_loop=False).update(0.0, 0.0, None,
                                                                                            REF(0.0))


# ------------------------------------------------------------------ the compiled samples are the plain ones
def _plain(controller):
    controller._kernel = None       # every sample through the plain code
    return controller


def _log_bytes(log):
    return b''.join(np.ascontiguousarray(getattr(log, name)).tobytes() for name in
                    ('theta', 'omega', 'i_d', 'i_q', 'u_d', 'u_q', 'z', 'x2_hat', 'x3_hat', 'x4_hat', 'tl_hat'))


@pytest.mark.skipif(not jit.COMPILED, reason='numba is not installed or disabled')
@pytest.mark.parametrize('name, case', [('pmsm_s4', 'nominal'), ('pmsm_s4', '----'), ('pmsm_s1b', 'offset_0.05'),
                                        ('pmsm_s6', 'a_measured_currents'), ('pmsm_s6', 'b_observer_in_loop'),
                                        ('pmsm_s6c', 'observer_in_loop')])
def test_the_compiled_sample_is_the_plain_code_to_the_bit(name, case):
    """The closed loop with the compiled sample of scheme A or B and with the plain code: the same floats, bit for
    bit, over 0.6 s at 8 kHz (the trajectory's start, the sliding mode, every sign branch of the laws)."""
    scenario = load_pmsm_scenario(name)
    runs = []
    for compiled in (True, False):
        plant, controller, reference, tau = simulate.build(scenario, case)
        assert controller._kernel is not None, 'the scenario runs the compiled sample'
        runs.append(simulate.simulate(plant, controller if compiled else _plain(controller), reference, tau, 0.6))
    assert runs[0].t.size == runs[1].t.size > 0 and runs[0].stop_reason == runs[1].stop_reason
    assert _log_bytes(runs[0]) == _log_bytes(runs[1])


@pytest.mark.skipif(not jit.COMPILED, reason='numba is not installed or disabled')
@pytest.mark.parametrize('make', [lambda p: SchemeAController(p, 'scheme_a_robust', 1.25e-4),
                                  lambda p: SchemeBController(p, 'scheme_b_recommended', 1.25e-4, True),
                                  lambda p: SchemeBController(p, 'scheme_b_recommended', 1.25e-4, False)])
def test_the_compiled_sample_matches_on_random_states_and_refuses_as_the_plain_code(make):
    """Random states and inputs (zeros included, for the sgn(0) branches): the same outputs, signals and next
    state; a singular decoupling matrix raises the same CommandError from both, and neither state moves."""
    params = default_motor_params()
    rng = np.random.default_rng(3)
    fast, plain = make(params), _plain(make(params))
    for k in range(400):
        ref = tuple(float(v) for v in rng.normal(0.0, [1.0, 10.0, 50.0, 200.0, 1000.0]))
        theta = 0.0 if k % 7 == 0 else float(ref[0] + rng.normal(0.0, 1e-3))
        currents = (0.0, 0.0) if k % 11 == 0 else tuple(float(v) for v in rng.normal(0.0, 2.0, 2))
        if k % 50 == 0:
            fast.reset()
            plain.reset()
        answers = []
        for c in (fast, plain):
            try:
                answers.append((c.update(k * 1.25e-4, theta, currents, ref), tuple(c.signals)))
            except CommandError as exc:
                answers.append(('refused', str(exc)))
        assert repr(answers[0]) == repr(answers[1]), k
    for c in (fast, plain):     # k1 scaled so that B (and the observer's divisor) is singular at i_d = 3 A
        k = list(c.k)
        k[0] = -k[1] / 3.0
        c.k = tuple(k)
        if isinstance(c, SchemeBController):
            c.observer.k = tuple(k)
            c.observer.x3 = 3.0
        if c is fast:
            c._kernel = c._kernel_constants()
        signals = c.signals
        with pytest.raises(CommandError, match='singular'):
            c.update(0.0, 0.0, (3.0, 0.5), (0.0,) * 5)
        assert c.signals is signals
