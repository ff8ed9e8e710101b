"""Reference path (the chapter's triangle of Fig. 4) and its facts (peak speed/acceleration, pair-singularity crossings,
regularity)."""
import math

import numpy as np
import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm.trajectory import SetpointReference, TriangleReference, triangle_vertices


@pytest.fixture(scope='module')
def path(p):
    ref = TriangleReference()
    t = np.arange(0.0, 8.0, 1e-3)
    r = np.array([ref(tk) for tk in t])
    q = np.array([kin.inverse_kinematics(p, rk[:2]) for rk in r])
    return t, r, q


def test_vertices_and_timing(path):
    V = triangle_vertices()
    np.testing.assert_allclose(V, [[0, -0.14], [0.121244, 0.07], [-0.121244, 0.07]], atol=1e-6)
    assert np.linalg.norm(V[1] - V[0]) == pytest.approx(0.242487, abs=1e-6)
    t, r, _ = path
    for tk, v in ((0.5, V[0]), (1.0 + 5 / 3, V[1]), (1.0 + 10 / 3, V[2]), (6.0, V[0]), (7.9, V[0])):
        np.testing.assert_allclose(r[int(round(tk / 1e-3))][:2], v, atol=1e-9)
    rest = (t < 1.0) | (t > 6.0)
    np.testing.assert_array_equal(r[rest][:, 2:], 0.0)


def test_peak_speed_and_acceleration(path):
    _, r, _ = path
    assert np.max(np.hypot(*r[:, 2:4].T)) == pytest.approx(0.2728, abs=5e-4)
    assert np.max(np.hypot(*r[:, 4:6].T)) == pytest.approx(0.5040, abs=1e-3)


def test_derivatives_are_consistent():
    ref = TriangleReference()
    h = 1e-6
    for t in np.linspace(1.01, 5.99, 40):
        np.testing.assert_allclose((ref(t + h)[:2] - ref(t - h)[:2]) / (2 * h), ref(t)[2:4], atol=1e-7)
        np.testing.assert_allclose((ref(t + h)[2:4] - ref(t - h)[2:4]) / (2 * h), ref(t)[4:6], atol=1e-5)


def test_pair_singularity_crossings_and_regularity(p, path):
    t, r, q = path
    cross = np.array([kin.pair_cross(p, qk) for qk in q])
    expected = {0: (1.513, 5.609), 1: (3.942, 4.847), 2: (2.276, 3.180)}
    for pair, times in expected.items():
        flips = t[1:][np.sign(cross[1:, pair]) != np.sign(cross[:-1, pair])]
        np.testing.assert_allclose(flips, times, atol=2e-3)
    assert np.min(np.abs(np.sin(q[:, 3:]))) == pytest.approx(0.694, abs=1e-3)
    elbows = np.degrees(q[:, 3:])
    assert 43.8 < elbows.min() < 44.0 and 132.4 < elbows.max() < 132.6
    conds = [np.linalg.cond(kin.ee_maps(p, qk)[1]) for qk in q[::10]]
    assert max(conds) == pytest.approx(2.03, abs=0.01)
    wraps = t[1:][np.abs(np.diff(q[:, 2])) > math.pi]
    np.testing.assert_allclose(wraps, (3.831, 4.721), atol=2e-3)     # q^3 passes ±π: differences must be wrapped


def test_setpoint_reference():
    ref = SetpointReference([0.05, 0.0])
    np.testing.assert_array_equal(ref(0.3), [0.05, 0, 0, 0, 0, 0])
    with pytest.raises(ConfigError):
        SetpointReference([0.05])
