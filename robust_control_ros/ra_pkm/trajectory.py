"""End-effector references of the scenarios (the chapter's triangle, Fig. 4: 5 s, about 0.5 m/s²): the triangle with
quintic rest-to-rest segments, and a constant setpoint (S8). A reference is a callable t ↦ (x^d, ẋ^d, ẍ^d) as one array
of 6 numbers (m, m/s, m/s²), the layout :meth:`RaPkmController.update` takes.
"""
import math

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.ra_pkm.jit import kernel

__all__ = ['triangle_vertices', 'triangle_into', 'TriangleReference', 'SetpointReference']


def triangle_vertices(radius=0.14):
    """V1 = (0, −ρ), V2 = ρ e(30°), V3 = ρ e(150°): equilateral, centred at the origin (the package's vertices; the
    chapter states none)."""
    return np.array([[0.0, -radius],
                     [radius * math.cos(math.pi / 6), radius * math.sin(math.pi / 6)],
                     [-radius * math.cos(math.pi / 6), radius * math.sin(math.pi / 6)]])


@kernel
def triangle_into(t, vertices, t_start, t_segment, out):
    """Fill ``out`` (6) with (x^d, ẋ^d, ẍ^d) of the quintic triangle at ``t`` (see :class:`TriangleReference`)."""
    for a in range(6):
        out[a] = 0.0
    tau_all = (t - t_start) / t_segment
    if tau_all <= 0.0 or tau_all >= 3.0:
        out[0] = vertices[0, 0]
        out[1] = vertices[0, 1]
        return
    seg = min(int(tau_all), 2)
    tau = tau_all - seg
    nxt = (seg + 1) % 3
    s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau)
    sd = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / t_segment
    sdd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (t_segment * t_segment)
    for j in range(2):
        d = vertices[nxt, j] - vertices[seg, j]
        out[j] = vertices[seg, j] + s * d
        out[2 + j] = sd * d
        out[4 + j] = sdd * d


class TriangleReference:
    """Rest at V1, then V1→V2→V3→V1 with a quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ per segment, then rest.

    Parameters
    ----------
    radius : float
        Circumradius ρ of the triangle, m (0.14 m: side 0.2425 m, peak |ẍ^d| 0.504 m/s², |ẋ^d| 0.273 m/s).
    t_start : float
        End of the initial rest at V1, s.
    motion_time : float
        Duration of the three segments together, s (the chapter's "5 s").

    Notes
    -----
    The chapter gives only "5 s" and "about 0.5 m/s²"; the vertices and the profile are the package's
    choice (the chapter states no vertices).
    """

    def __init__(self, radius=0.14, t_start=1.0, motion_time=5.0):
        self.radius = cv.number(radius, 'reference.radius', lo=0.0, hi=0.2, lo_open=True, unit='m')
        self.t_start = cv.number(t_start, 'reference.t_start', lo=0.0, unit='s')
        self.motion_time = cv.number(motion_time, 'reference.motion_time', lo=0.0, lo_open=True, unit='s')
        self.vertices = triangle_vertices(self.radius)
        self.t_segment = self.motion_time / 3.0

    def __call__(self, t):
        """(x^d, y^d, ẋ^d, ẏ^d, ẍ^d, ÿ^d) at time ``t`` (s)."""
        out = np.empty(6)
        triangle_into(float(t), self.vertices, self.t_start, self.t_segment, out)
        return out

    def __repr__(self):
        return f'TriangleReference(radius={self.radius}, t_start={self.t_start}, motion_time={self.motion_time})'


class SetpointReference:
    """x^d ≡ ``x`` (m), ẋ^d = ẍ^d = 0 for every t ≥ 0 (the setpoint step of scenario S8)."""

    def __init__(self, x):
        if not isinstance(x, (list, tuple, np.ndarray)) or len(x) != 2:
            raise ConfigError('reference.x', f'must be [x, y] in m, got {x!r}')
        self.x = np.array([cv.number(v, f'reference.x[{i}]', lo=-1.0, hi=1.0, unit='m') for i, v in enumerate(x)])
        self._out = np.concatenate((self.x, np.zeros(4)))

    def __call__(self, t):
        """(x^d, 0, 0) as 6 numbers."""
        return self._out.copy()

    def __repr__(self):
        return f'SetpointReference(x={self.x.tolist()})'
