"""dq plant, load profiles and reference (chapter (25)–(33); docs/scenarios.md)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.pmsm.params import default_motor_params, k_coeffs, perturbed
from robust_control_ros.pmsm.plant import (NoLoad, PlantDiverged, PmsmPlant, StepLoad, TrapezoidLoad, rhs)
from robust_control_ros.pmsm.reference import cos_squared_reference

TAU = 125e-6


def _physical_dq_rates(p, x, u, T_l):
    """ẋ from the flux-linkage equations (25)–(28), written independently of eq. (33)."""
    theta, Omega, i_d, i_q = x
    w_e = p.P * Omega
    psi_d = p.Ld * i_d + p.psi_f
    psi_q = p.Lq * i_q
    did = (u[0] + w_e * psi_q - p.R * i_d) / p.Ld
    diq = (u[1] - w_e * psi_d - p.R * i_q) / p.Lq
    T_em = p.P * (psi_d * i_q - psi_q * i_d)
    return np.array([Omega, (T_em - T_l - p.B * Omega) / p.J, did, diq])


def test_rhs_eq_33_equals_physical_dq_model_eqs_25_to_28():
    p = perturbed(default_motor_params(), dR=0.3, dLd=-0.2, dLq=0.1)
    k = k_coeffs(p)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.uniform(-10, 10, 4)
        u = rng.uniform(-50, 50, 2)
        T_l = rng.uniform(-2, 2)
        np.testing.assert_allclose(rhs(x, u, T_l, k, p.J), _physical_dq_rates(p, x, u, T_l), rtol=1e-12,
                                   atol=1e-9)


def test_trapezoid_load_default_profile():
    load = TrapezoidLoad()
    times = [0.99, 1.0, 1.25, 1.5, 2.0, 3.0, 3.25, 3.5, 3.6]
    expected = [0.0, 0.0, 1.0, 2.0, 2.0, 2.0, 1.0, 0.0, 0.0]
    np.testing.assert_allclose(load(np.array(times)), expected, atol=1e-12)


def test_step_and_no_load():
    step = StepLoad()
    assert [step(t) for t in (0.999, 1.0, 2.0, 2.999, 3.0)] == [0.0, 0.5, 0.5, 0.5, 0.0]
    assert NoLoad()(1.5) == 0.0
    with pytest.raises(ConfigError) as info:
        TrapezoidLoad(t_on=2.0, t_off=1.0)
    assert info.value.field == 'load.t_off'


def _reference_solution(p, u, load, x0, T):
    k = k_coeffs(p)
    sol = solve_ivp(lambda t, x: rhs(x, u, load(t), k, p.J), (0.0, T), x0, method='DOP853', rtol=1e-12,
                    atol=1e-12, max_step=1e-3)
    return sol.y[:, -1]


def test_rk4_matches_dop853_with_held_voltage_and_ramped_load():
    p = default_motor_params()
    load = TrapezoidLoad(T_L=1.0, t_on=0.02, t_off=0.1, t_r=0.04)
    u = (2.0, 20.0)
    x0 = [0.1, 1.0, 0.05, -0.2]
    plant = PmsmPlant(p, load=load, x0=x0)
    n = 1200                                      # 0.15 s: ramp up, plateau, part of the ramp down
    for _ in range(n):
        plant.step(u, TAU)
    assert plant.t == pytest.approx(n * TAU, rel=1e-12)
    expected = _reference_solution(p, u, load, x0, n * TAU)
    np.testing.assert_allclose(plant.state, expected, rtol=1e-7, atol=1e-9)


def test_backends_and_substeps_agree():
    p = perturbed(default_motor_params(), dR=0.5, dLq=-0.25)     # stiffest corner (h|λ| ≈ 0.06)
    u_seq = np.random.default_rng(0).uniform(-30, 30, (400, 2))
    runs = {}
    for backend, n_sub in (('numba', 4), ('python', 4), ('numba', 20)):
        plant = PmsmPlant(p, backend=backend, n_sub=n_sub, load=TrapezoidLoad(t_on=0.01, t_r=0.01))
        for u in u_seq:
            plant.step(u, TAU)
        runs[backend, n_sub] = plant.state
    np.testing.assert_allclose(runs['numba', 4], runs['python', 4], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(runs['numba', 4], runs['numba', 20], rtol=1e-6, atol=1e-9)


def test_zoh_electrical_steady_state():
    """With u_q = 0 the rotor produces no torque and stays at rest, so the d-axis is an R-L circuit: i_d → u_d/R."""
    p = default_motor_params()
    plant = PmsmPlant(p)
    for _ in range(int(0.1 / TAU)):               # 12 L_d/R time constants
        plant.step((3.3, 0.0), TAU)
    theta, Omega, i_d, i_q = plant.state
    assert i_d == pytest.approx(1.0, rel=1e-4) and abs(Omega) < 1e-9 and abs(i_q) < 1e-9


def test_divergence_is_detected_and_sticky():
    plant = PmsmPlant(default_motor_params())
    with pytest.raises(PlantDiverged) as info:
        for _ in range(1000):
            plant.step((1e9, 0.0), TAU)
    assert plant.diverged and info.value.t == plant.t
    assert abs(info.value.state[2]) > 1e5 or not np.all(np.isfinite(info.value.state))
    with pytest.raises(PlantDiverged):
        plant.step((0.0, 0.0), TAU)


@pytest.mark.parametrize('u', [(math.nan, 0.0), (0.0, math.inf), (1.0,), 'ab', None])
def test_unusable_voltage_raises_command_error_and_keeps_state(u):
    plant = PmsmPlant(default_motor_params(), x0=[0.1, 0.2, 0.3, 0.4])
    with pytest.raises(CommandError):
        plant.step(u, TAU)
    np.testing.assert_array_equal(plant.state, [0.1, 0.2, 0.3, 0.4])
    assert plant.t == 0.0


def test_measure_returns_theta_currents_and_bounded_noise():
    plant = PmsmPlant(default_motor_params(), x0=[1.0, 2.0, 0.3, -0.4], theta_noise=1e-4, seed=5)
    samples = [plant.measure() for _ in range(200)]
    assert all(abs(m.theta - 1.0) <= 1e-4 for m in samples)
    assert np.std([m.theta for m in samples]) > 1e-5
    assert (samples[0].i_d, samples[0].i_q, samples[0].t) == (0.3, -0.4, 0.0)


def test_plant_config_errors():
    p = default_motor_params()
    for kwargs, field in (({'n_sub': 0}, 'n_sub'), ({'backend': 'c'}, 'backend'), ({'x0': [0, 0]}, 'x0'),
                          ({'load': lambda t: 0.0}, 'load')):
        with pytest.raises(ConfigError) as info:
            PmsmPlant(p, **kwargs)
        assert info.value.field == field


# ---------------------------------------------------------------------------------------------- reference
def test_reference_peaks_and_start_at_rest():
    ref = cos_squared_reference(math.pi / 2, math.pi)
    t = np.linspace(0.0, 2.0, 200001)
    values = ref(t)
    assert np.max(values[0]) == pytest.approx(2 * math.pi, rel=1e-9)
    assert values[0][np.argmax(values[0])] == pytest.approx(2 * math.pi) and t[np.argmax(values[0])] == 1.0
    for derivative, peak in zip(values[1:], (12.82, 62.01, 266.5, 1530.1)):
        assert np.max(np.abs(derivative)) == pytest.approx(peak, rel=1e-3)
    assert ref(0.0)[:4] == (0.0, 0.0, 0.0, 0.0)


def test_reference_derivatives_are_consistent():
    ref = cos_squared_reference(math.pi / 2, math.pi)
    h = 1e-5
    for t in (0.13, 0.77, 1.0, 1.61):
        values = ref(t)
        for i in range(4):
            fd = (ref(t + h)[i] - ref(t - h)[i]) / (2 * h)
            assert fd == pytest.approx(values[i + 1], rel=1e-6, abs=1e-5)
    np.testing.assert_allclose(np.array(ref(np.array([0.3, 1.2]))).T,
                               [ref(0.3), ref(1.2)], rtol=1e-14)
