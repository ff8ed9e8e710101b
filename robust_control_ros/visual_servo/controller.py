"""The image-space regulator, chapter eqs. (15)–(18), in discrete time at the camera rate (50 frames/s,
chapter Sec. 2.4).

    τ = −ψ1(φ̃) − ψ2(z) + ĝ_φ(φ_d),     φ̃ = φ − φ_d,     z = w + φ,     ẇ = −α (w + φ)

ψ_ij(x) = (2k1_j/π) atan(x/k2_j) (Remark 5), ĝ_φ(φ_d) = ḡ [0; a4 cos φ_d2 + a5 cos(φ_d2+φ_d3); a5 cos(φ_d2+φ_d3)]
(the 3-vector meant by the garbled matrix of (15), checked against the gravity of the RRR arm). The controller measures
φ only: no velocity, no camera intrinsics, no inertia parameters; its torque
is bounded, |τ_j| < 2k1_j + |ĝ_j|. The filter z = s/(s+α) φ is the dirty derivative that replaces velocity
feedback; w_0 = −φ_0 so that z_0 = 0 (the package's initial condition: the
chapter gives none; no derivative kick).
"""
import math

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import CommandError
from robust_control_ros.visual_servo.params import ControllerGains

__all__ = ['sigmoid', 'gravity_compensation', 'torque_bound', 'continuous_law', 'ImageSpaceController']

_DEG = 180.0 / math.pi


def sigmoid(x, k1, k2):
    """ψ(x) = (2k1/π) atan(x/k2), componentwise (Remark 5): odd, bounded by k1, slope 2k1/(πk2) at 0."""
    return (2.0 / math.pi) * np.asarray(k1) * np.arctan(np.asarray(x) / np.asarray(k2))


def gravity_compensation(phi_d, gains):
    """ĝ_φ(φ_d), V (the corrected reading of the garbled matrix in (15)).

    Parameters
    ----------
    phi_d : array_like, shape (3,) or (N, 3)
        Desired joint image angles, rad (one set-point or one per row).
    gains : ControllerGains
        Supplies a4, a5 and ḡ.
    """
    a4, a5 = gains.g_bar * gains.a4, gains.g_bar * gains.a5
    if np.ndim(phi_d) == 1:
        c2, c23 = math.cos(phi_d[1]), math.cos(phi_d[1] + phi_d[2])
        return np.array([0.0, a4 * c2 + a5 * c23, a5 * c23])
    phi_d = np.asarray(phi_d, dtype=float)            # rows of set-points (a logged trajectory)
    c2, c23 = np.cos(phi_d[..., 1]), np.cos(phi_d[..., 1] + phi_d[..., 2])
    return np.stack([np.zeros_like(c2), a4 * c2 + a5 * c23, a5 * c23], axis=-1)


def torque_bound(gains):
    """Structural bound 2k1_j + sup|ĝ_j| of |τ_j| ((15.30, 4.59, 3.59) V for the chapter's gains), V."""
    a4, a5 = abs(gains.g_bar * gains.a4), abs(gains.g_bar * gains.a5)
    return np.asarray(gains.k1) + np.asarray(gains.psi2_k1) + np.array([0.0, a4 + a5, a5])


def continuous_law(phi, w, phi_d, gains):
    """Continuous-time (15) and (18): (τ, ẇ) for the ODE of scenario S0 (V, rad/s)."""
    scale = _DEG if gains.psi_unit == 'deg' else 1.0
    phi = np.asarray(phi, dtype=float)
    z = w + phi
    tau = (-sigmoid(scale * (phi - phi_d), gains.k1, gains.k2) - sigmoid(scale * z, gains.psi2_k1, gains.psi2_k2)
           + gravity_compensation(phi_d, gains))
    return tau, -gains.alpha * z


def _checked_vector(value, name):
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise CommandError(f'{name} must be 3 numbers (rad), got {value!r}') from None
    if v.shape != (3,):
        raise CommandError(f'{name} must be 3 numbers (rad), got shape {v.shape}')
    if not np.all(np.isfinite(v)):
        raise CommandError(f'{name} must be finite, got {v}')
    return v


class ImageSpaceController:
    """Law (15) with the filter (18) discretised at the frame period.

    Parameters
    ----------
    gains : ControllerGains
    Ts : float
        Frame period, s (0.02 at the chapter's 50 frames/s). The torque is held over [t_k, t_k + Ts).

    Notes
    -----
    Per frame k: at k = 0, w_0 = −φ_0; z_k = w_k + φ_k; τ_k from (15) with ĝ_φ(φ_d(t_k)); then the
    filter update w_{k+1} = a w_k − (1 − a) φ_k with a = e^{−αTs} (``filter='zoh'``, exact for φ held over the
    frame; 0.904837 at 50 Hz) or a = 1 − αTs (``'euler'``).

    φ_d may change at any call (set-point switch, tracking); ĝ_φ is evaluated at each frame's φ_d.

    Bad input: a φ or φ_d that is not 3 finite numbers, or a non-finite t, raises :class:`CommandError` and
    leaves the state (filter, frame count, last output) untouched. The caller then applies
    :attr:`safe_output`: the gravity-compensation torque ĝ_φ(φ_d) of the last valid reference (zero before
    the first valid frame). It is the torque that holds the arm at φ_d, small (|τ| ≤ ḡ(a4 + a5) = 0.094 V
    for the chapter's numbers) and bounded, and it does not let the arm fall as zero torque would.
    """

    def __init__(self, gains, Ts):
        if not isinstance(gains, ControllerGains):
            raise TypeError(f'gains must be a ControllerGains, got {type(gains).__name__}')
        self.gains = gains
        self.Ts = cv.number(Ts, 'Ts', lo=1e-6, hi=10.0, unit='s')
        self._k1 = np.asarray(gains.k1, dtype=float)
        self._k2 = np.asarray(gains.k2, dtype=float)
        self._kz1 = np.asarray(gains.psi2_k1, dtype=float)
        self._kz2 = np.asarray(gains.psi2_k2, dtype=float)
        self._scale = _DEG if gains.psi_unit == 'deg' else 1.0
        if gains.filter == 'zoh':
            self._a = math.exp(-gains.alpha * self.Ts)
        else:
            self._a = 1.0 - gains.alpha * self.Ts
        self._c1 = 2.0 / math.pi * self._k1
        self._cz = 2.0 / math.pi * self._kz1
        self.reset()

    @property
    def filter_pole(self):
        """a of w_{k+1} = a w_k − (1 − a) φ_k (e^{−αTs} or 1 − αTs)."""
        return self._a

    def reset(self):
        """Back to before frame 0: the next update initialises the filter with w_0 = −φ_0."""
        self._w = np.zeros(3)
        self._started = False
        self.frames = 0
        self._safe = np.zeros(3)
        self.tau = np.zeros(3)
        self.phi_tilde = np.full(3, math.nan)
        self.z = np.full(3, math.nan)
        self.g_hat = np.zeros(3)

    @property
    def safe_output(self):
        """Torque to apply when :meth:`update` refuses: ĝ_φ(φ_d) of the last valid frame (zero before), V."""
        return self._safe.copy()

    @property
    def filter_state(self):
        """Copy of w, rad (the state of (18))."""
        return self._w.copy()

    def update(self, t, phi_measured, phi_desired):
        """Torque τ_k (V) for frame time ``t`` (s) from the measured and desired joint image angles (rad).

        Raises
        ------
        CommandError
            For a non-finite ``t`` or a φ/φ_d that is not 3 finite numbers; nothing changes.
        """
        try:
            t_ok = math.isfinite(float(t))
        except (TypeError, ValueError):
            t_ok = False
        if not t_ok:
            raise CommandError(f't must be a finite time in s, got {t!r}')
        phi = _checked_vector(phi_measured, 'phi_measured')
        phi_d = _checked_vector(phi_desired, 'phi_desired')
        w = self._w if self._started else -phi
        z = w + phi
        e = phi - phi_d
        g_hat = gravity_compensation(phi_d, self.gains)
        tau = (g_hat - self._c1 * np.arctan(self._scale * e / self._k2)
               - self._cz * np.arctan(self._scale * z / self._kz2))
        self._w = self._a * w - (1.0 - self._a) * phi
        self._started = True
        self.frames += 1
        self.phi_tilde = e
        self.z = z
        self.g_hat = g_hat
        self._safe = g_hat
        self.tau = tau
        return tau.copy()
