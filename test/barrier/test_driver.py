"""Paper Sec. V (eq. 13-21) and the ideal-diode average: driver average, extreme points, normalisation, inverse.

Tolerances are float64-aware: cancellation near e -> V_hat limits the identities there.
"""
import math

import numpy as np
import pytest

from robust_control_ros.barrier import driver as drv
from robust_control_ros.barrier.params import default_barrier_params
from robust_control_ros.errors import CommandError

V_HAT = math.sqrt(2.0) * 24.0


@pytest.fixture(scope='module')
def p():
    return default_barrier_params()


def test_rectified_voltage_of_eq_13b(p):
    assert drv.rectified_voltage(p, 0.0) == 0.0
    assert drv.rectified_voltage(p, 0.5 * p.T) == pytest.approx(p.V_hat, rel=1e-12)
    tau = np.linspace(0.0, p.T, 101)
    v = drv.rectified_voltage(p, tau)
    assert np.all(v >= 0.0) and v.shape == tau.shape
    from dataclasses import replace
    p2 = replace(p, n_br=2)
    assert drv.rectified_voltage(p2, 0.5 * p.T) == pytest.approx(p.V_hat - 2 * p.V_D, rel=1e-12)
    assert drv.rectified_voltage(p2, 1e-6) == 0.0


def test_averaged_voltage_eq_14_is_period_mean():
    # (14): e while off, v+ over the on window [(1 - delta) T, T], averaged over T (phase-locked, T = 1)
    e, delta = 12.0, 0.37
    tau = (np.arange(200000) + 0.5) / 200000
    on = tau >= 1.0 - delta
    wave = np.where(on, V_HAT * np.sin(np.pi * tau), e)
    assert drv.averaged_voltage(delta, e, V_HAT) == pytest.approx(wave.mean(), rel=1e-8)


@pytest.mark.parametrize('e, u_m, u_M', [(0.0, 0.0, 21.608), (10.0, 9.528, 22.080), (17.5, 16.029, 23.078),
                                         (20.0, 18.063, 23.544), (25.0, 21.908, 24.700), (30.0, 25.398, 26.209)])
def test_extreme_points_eqs_15_16(e, u_m, u_M):
    V = 33.941
    assert drv.voltage_min(e, V) == pytest.approx(u_m, abs=5e-4)
    assert drv.voltage_max(e, V) == pytest.approx(u_M, abs=5e-4)
    dm, dM = drv.duty_min(e, V), drv.duty_max(e, V)
    assert drv.averaged_voltage(dm, e, V) == pytest.approx(drv.voltage_min(e, V), rel=1e-12)
    assert drv.averaged_voltage(dM, e, V) == pytest.approx(drv.voltage_max(e, V), rel=1e-12)
    # (15) are the extreme points of (14): no duty cycle on a fine grid goes outside [u_m, u_M] on [dm, dM]
    grid = np.linspace(dm, dM, 10001)
    u = drv.averaged_voltage(grid, e, V)
    assert u.min() >= drv.voltage_min(e, V) - 1e-9 and u.max() <= drv.voltage_max(e, V) + 1e-9


@pytest.mark.parametrize('e, c', [(5, 0.117), (10, 0.472), (15, 1.073), (17.5, 1.471), (20, 1.937),
                                  (21.66, 2.286), (25, 3.092)])
def test_driver_bias_of_the_ideal_diode_average(e, c):
    # the third decimal of c(e) (exact quadrature)
    assert drv.driver_bias(e, 33.94) == pytest.approx(c, abs=1.5e-3)
    assert drv.driver_bias(e, 33.94) == pytest.approx(e - drv.voltage_min(e, 33.94), abs=1e-12)


def test_ideal_average_matches_quadrature_of_ideal_switch():
    # L_a -> 0, V_D -> 0: current only where v+ > e inside the on window; terminal at e elsewhere
    tau = (np.arange(400000) + 0.5) / 400000
    for e in (3.0, 12.0, 21.0):
        for delta in (0.05, 0.3, 0.6, 0.95):
            vp = V_HAT * np.sin(np.pi * tau)
            ua = np.where((tau >= 1.0 - delta) & (vp > e), vp, e)
            assert drv.ideal_average_voltage(delta, e, V_HAT) == pytest.approx(ua.mean(), abs=2e-4)


def test_normalisation_identities_eqs_17_to_21():
    # e/V_hat in [0, 0.999] x delta_tilde in [0, 1], tolerance 1e-10
    e = np.linspace(0.0, 0.999, 401)[:, None] * V_HAT
    dt = np.linspace(0.0, 1.0, 401)[None, :]
    u_def = drv.normalised_voltage(dt, e, V_HAT, closed_form=False)
    u_cf = drv.normalised_voltage(dt, e, V_HAT)
    psi = drv.psi(dt, e, V_HAT)
    assert np.max(np.abs(u_def - u_cf)) < 1e-10
    assert np.max(np.abs(u_def - (np.sin(0.5 * np.pi * dt) ** 2 + psi))) < 1e-10
    # Lemma 2 antisymmetry Psi(1/2 + a/2) = -Psi(1/2 - a/2)
    a = np.linspace(0.0, 1.0, 401)[None, :]
    anti = drv.psi(0.5 + 0.5 * a, e, V_HAT) + drv.psi(0.5 - 0.5 * a, e, V_HAT)
    assert np.max(np.abs(anti)) < 1e-10
    # boundary values and sign
    assert np.max(np.abs(drv.psi(0.0, e, V_HAT))) < 1e-10
    assert np.max(np.abs(drv.psi(1.0, e, V_HAT))) < 1e-10
    assert np.max(np.abs(drv.psi(dt, 0.0, V_HAT))) < 1e-12
    assert np.min(psi[:, dt[0] <= 0.5]) >= -1e-10


def test_psi_bound_of_lemma_1_and_antisymmetry_of_lemma_2():
    # the 4001 x 4001 grid with e/V_hat up to 1 - 1e-6, in row blocks
    ratios = np.linspace(0.0, 1.0 - 1e-6, 4001)
    dt = np.linspace(0.0, 1.0, 4001)[None, :]
    peak, anti_max, low_min = 0.0, 0.0, 0.0
    for block in np.array_split(ratios, 8):
        e = block[:, None] * V_HAT
        psi = drv.psi(dt, e, V_HAT)
        peak = max(peak, float(np.max(np.abs(psi))))
        anti_max = max(anti_max, float(np.max(np.abs(psi + psi[:, ::-1]))))
        low_min = min(low_min, float(np.min(psi[:, dt[0] <= 0.5])))
    assert 0.01000 <= peak <= 0.01001
    # float64 cancellation near e -> V_hat limits the identities to ~5e-7 there
    assert anti_max < 1e-6
    assert low_min >= -1e-6


def test_prop_1_random_round_trip():
    rng = np.random.default_rng(1)
    n = 200000
    e = rng.uniform(0.0, 1.0 - 1e-3, n) * V_HAT
    u_m, u_M = drv.voltage_min(e, V_HAT), drv.voltage_max(e, V_HAT)
    u = u_m + rng.uniform(0.0, 1.0, n) * (u_M - u_m)
    delta, u_s = drv.fl_inverse(u, e, V_HAT)
    err = np.abs(drv.averaged_voltage(delta, e, V_HAT) - u) / (u_M - u_m)
    assert np.max(err) <= 0.01001
    assert np.max(err) > 0.009      # the bound is nearly attained (0.0099-0.01001 on random samples)
    np.testing.assert_array_equal(u_s, u)


def test_fl_inverse_eq_19_range_and_saturation():
    rng = np.random.default_rng(2)
    n = 50000
    e = rng.uniform(0.0, 1.0 - 1e-3, n) * V_HAT
    u_m, u_M = drv.voltage_min(e, V_HAT), drv.voltage_max(e, V_HAT)
    u = rng.uniform(-10.0, 40.0, n)
    delta, u_s = drv.fl_inverse(u, e, V_HAT)
    dm, dM = drv.duty_min(e, V_HAT), drv.duty_max(e, V_HAT)
    assert np.all(delta >= dm - 1e-12) and np.all(delta <= dM + 1e-12)
    assert np.all((delta >= 0.0) & (delta <= 1.0))
    np.testing.assert_allclose(u_s, np.clip(u, u_m, u_M), rtol=0, atol=0)
    assert np.any(u < u_m) and np.any(u > u_M)     # both saturations exercised
    # saturated below -> delta_m, above -> delta_M
    np.testing.assert_allclose(delta[u <= u_m], dm[u <= u_m], atol=1e-12)
    np.testing.assert_allclose(delta[u >= u_M], dM[u >= u_M], atol=1e-7)
    # round trip within 1.001 % of the range on the clamped domain e <= (1 - 1e-3) V_hat
    err = np.abs(drv.averaged_voltage(delta, e, V_HAT) - u_s) / (u_M - u_m)
    assert np.max(err) <= 0.01001
    # monotone in u at fixed e
    d_line, _ = drv.fl_inverse(np.linspace(0.0, 30.0, 3001), 15.0, V_HAT)
    assert np.all(np.diff(d_line) >= 0.0)


def test_fl_inverse_clamps_back_emf():
    # negative back-EMF (pushed backwards) is treated as 0; e >= V_hat as (1 - 1e-3) V_hat
    assert drv.fl_inverse(10.0, -5.0, V_HAT) == drv.fl_inverse(10.0, 0.0, V_HAT)
    e_c = (1.0 - 1e-3) * V_HAT
    assert drv.fl_inverse(30.0, 2 * V_HAT, V_HAT) == drv.fl_inverse(30.0, e_c, V_HAT)
    delta, _ = drv.fl_inverse(30.0, 2 * V_HAT, V_HAT)
    assert 0.0 < delta < 1.0


def test_fl_inverse_rejects_non_finite():
    with pytest.raises(CommandError):
        drv.fl_inverse(float('nan'), 10.0, V_HAT)
    with pytest.raises(CommandError):
        drv.fl_inverse(10.0, float('inf'), V_HAT)
