"""Paper (4)-(8) (Sec. III-B/C): mechanism geometry, energy, derived values and the stable balance."""
import math

import numpy as np
import pytest

from robust_control_ros.barrier import mechanism as mech
from robust_control_ros.barrier.params import default_barrier_params


@pytest.fixture(scope='module')
def p():
    return default_barrier_params()


# mechanism table: theta [deg], l_s [m], h [m], s [m], tau_r [N m], b [N m s/rad], b_tot [N m s/rad]
TABLE_2_2 = [
    (0, 0.21918, -0.06844, 0.12712, -12.778, 14.051, 4.7304e-4),
    (15, 0.23994, -0.08841, 0.10635, -27.328, 23.448, 6.2219e-4),
    (30, 0.26458, -0.09820, 0.08172, -18.426, 28.929, 7.0918e-4),
    (45, 0.29064, -0.09970, 0.05566, 0.000, 29.823, 7.2337e-4),
    (60, 0.31623, -0.09487, 0.03007, 16.070, 27.000, 6.7857e-4),
    (75, 0.33990, -0.08525, 0.00640, 22.282, 21.805, 5.9611e-4),
    (90, 0.36056, -0.07206, -0.01426, 15.411, 15.577, 4.9725e-4),
]


def test_derived_values(p):
    assert p.J_tot == pytest.approx(6.2794e-4, abs=5e-9)
    assert p.J_a == pytest.approx(32.0)
    assert p.J_a * p.N_g ** 2 / p.eta == pytest.approx(5.0794e-4, abs=5e-9)
    assert p.G == pytest.approx(117.72, abs=5e-3)
    assert p.s0 == pytest.approx(0.046297, abs=5e-7)
    assert p.V_hat == pytest.approx(33.941, abs=5e-4)
    assert p.T == pytest.approx(0.01)
    assert p.b_bar == pytest.approx(7.2337e-4, abs=5e-9)


@pytest.mark.parametrize('row', TABLE_2_2, ids=[f'{r[0]}deg' for r in TABLE_2_2])
def test_mechanism_table(p, row):
    deg, l_s, h, s, tau_r, b, b_tot = row
    th = math.radians(deg)
    # every printed digit: half a unit of the last printed decimal
    assert mech.strut_length(p, th) == pytest.approx(l_s, abs=5e-6)
    assert mech.moment_arm(p, th) == pytest.approx(h, abs=5e-6)
    assert mech.spring_compression(p, th) == pytest.approx(s, abs=5e-6)
    assert mech.load_torque(p, th) == pytest.approx(tau_r, abs=5e-4)
    assert mech.bar_damping(p, th) == pytest.approx(b, abs=5e-4)
    assert mech.total_damping(p, th) == pytest.approx(b_tot, abs=5e-9)


def test_load_torque_is_the_derivative_of_the_potential_energy(p):
    # interior central differences on 2001 points of [0, pi/2]
    theta = np.linspace(0.0, 0.5 * math.pi, 2001)
    V = mech.potential_energy(p, theta)
    dV = (V[2:] - V[:-2]) / (2.0 * (theta[1] - theta[0]))
    err = np.max(np.abs(dV - mech.load_torque(p, theta[1:-1])))
    assert err < 1e-4


def test_strut_identities_ds_dtheta_equals_h(p):
    theta = np.linspace(0.0, 0.5 * math.pi, 2001)
    dth = theta[1] - theta[0]
    s = mech.spring_compression(p, theta)
    l_s = mech.strut_length(p, theta)
    h = mech.moment_arm(p, theta)[1:-1]
    assert np.max(np.abs((s[2:] - s[:-2]) / (2 * dth) - h)) < 1e-6
    assert np.max(np.abs((l_s[2:] - l_s[:-2]) / (2 * dth) + h)) < 1e-6


def test_spring_assists_opening_and_damping_of_eq_4a_positive(p):
    theta = np.linspace(0.0, 0.5 * math.pi, 501)
    assert np.all(mech.moment_arm(p, theta) < 0.0)
    assert np.all(mech.bar_damping(p, theta) > 0.0)


def test_stable_balance_at_45_degrees(p):
    assert abs(mech.load_torque(p, math.pi / 4)) < 1e-9
    assert mech.load_stiffness(p, math.pi / 4) == pytest.approx(72.1, abs=0.1)
    # analytic slope against a central difference
    th, dth = 0.3, 1e-6
    fd = (mech.load_torque(p, th + dth) - mech.load_torque(p, th - dth)) / (2 * dth)
    assert mech.load_stiffness(p, th) == pytest.approx(fd, rel=1e-6)
    # single zero of tau_r on [0, pi/2]
    tau = mech.load_torque(p, np.linspace(0.0, 0.5 * math.pi, 10001))
    assert np.count_nonzero(np.diff(np.sign(tau)) != 0) == 1
    # free bar: inertia and damping seen at the bar, natural frequency, damping ratio
    J_bar = p.J_tot * p.eta / p.N_g ** 2
    b_bar = p.b_bar * p.eta / p.N_g ** 2
    k_bar = mech.load_stiffness(p, math.pi / 4)
    assert J_bar == pytest.approx(39.6, abs=0.05)
    assert b_bar == pytest.approx(45.6, abs=0.05)
    assert math.sqrt(k_bar / J_bar) == pytest.approx(1.35, abs=0.005)
    assert b_bar / (2 * math.sqrt(k_bar * J_bar)) == pytest.approx(0.43, abs=0.005)


def test_static_load_below_coulomb_friction(p):
    closed = abs(mech.motor_side_load_torque(p, 0.0, 0.0))
    opened = abs(mech.motor_side_load_torque(p, 0.5 * math.pi / p.N_g, 0.0))
    assert closed == pytest.approx(0.06085, abs=5e-6)   # motor-side static load
    assert opened == pytest.approx(0.07338, abs=5e-6)
    assert max(closed, opened) < p.tau_c


def test_motor_side_load_torque_eq_6(p):
    theta_m, omega_m, tau_w = 100.0, 50.0, 7.0
    th = p.N_g * theta_m
    expected = ((mech.load_torque(p, th) + tau_w) * p.N_g / p.eta + mech.total_damping(p, th) * omega_m)
    assert mech.motor_side_load_torque(p, theta_m, omega_m, tau_w) == pytest.approx(expected, rel=1e-12)
    # vectorised
    out = mech.motor_side_load_torque(p, np.array([0.0, theta_m]), np.array([0.0, omega_m]), tau_w)
    assert out.shape == (2,) and out[1] == pytest.approx(expected, rel=1e-12)
