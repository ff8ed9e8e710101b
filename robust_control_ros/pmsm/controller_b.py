"""Scheme B: dynamic-extension HOSM position controller with continuous voltages, 2-sliding on i_d and
4-sliding on θ, optionally driven by the position-only observer (chapter Sec. 2.2.2,
(51)–(61)).

The voltage rates u̇ = B0(X)⁻¹[−A0'(X, u, t) + w] (54) are the control; the voltages u are integrated at
the sampling rate, so the applied u_d, u_q are continuous (piecewise linear between samples). A first-order
differentiator (56) on s1 and a third-order one (58) on s2 supply the derivatives for the nested laws (55),
(57) and the observer (61).

Limits: a model inversion of a stiff sixth-order chain — no robustness to R or L
errors, and no load above ≈ 0.04 N·m with the recommended gains. The chapter's gains (α2 = 50) diverge at 8 kHz.
"""
import math
from typing import NamedTuple

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros import jit
from robust_control_ros.errors import CommandError
from robust_control_ros.pmsm import hosm
from robust_control_ros.pmsm import linearization as lin
from robust_control_ros.pmsm.controller_a import DISCRETIZATIONS, preset_for
from robust_control_ros.pmsm.differentiator import LevantDifferentiator
from robust_control_ros.pmsm.observer import CurrentObserver

__all__ = ['SchemeBSignals', 'SchemeBController']


class SchemeBSignals(NamedTuple):
    """Internal signals of the last scheme-B sample, for logging.

    Attributes
    ----------
    s1, s2 : float
        Sliding variables fed to the differentiators, A and rad.
    z01, z11 : float
        Pre-update state of differentiator (56), ≈ s1, ṡ1.
    z02, z12, z22, z32 : float
        Pre-update state of differentiator (58), ≈ s2 … s2⁽³⁾.
    x2_hat, x3_hat, x4_hat : float
        Observer estimates of Ω (rad/s), i_d, i_q (A) at this sample.
    w1, w2 : float
        Sliding-mode inputs, A/s² and rad/s⁴.
    u_d, u_q : float
        Voltages applied over the coming period, V.
    ud_dot, uq_dot : float
        Voltage rates u̇ of (54), V/s.
    """

    s1: float
    s2: float
    z01: float
    z11: float
    z02: float
    z12: float
    z22: float
    z32: float
    x2_hat: float
    x3_hat: float
    x4_hat: float
    w1: float
    w2: float
    u_d: float
    u_q: float
    ud_dot: float
    uq_dot: float


def _floats(values, what, count):
    try:
        out = tuple(map(float, values))
    except (TypeError, ValueError) as exc:
        raise CommandError(f'unusable {what}: {exc}') from None
    if len(out) < count:
        raise CommandError(f'{what} must hold {count} values, got {len(out)}')
    for v in out:
        if not math.isfinite(v):
            raise CommandError(f'{what} must be finite, got {out}')
    return out


_DBL_MIN = 2.2250738585072014e-308     # below it (and above 0) Python's ** raises: an underflow


def _law_step(c, s1, s2, z01, z11, z02, z12, z22, z32, r1, r2, r4, i_d, i_q, u_d, u_q, oil, ox3, ox4):
    """One scheme-B sample with Euler differentiators: what :meth:`SchemeBController.update` computes, the same
    operations in the same order, as a compiled kernel.

    ``c`` holds the constants (:meth:`SchemeBController._kernel_constants`); every exponent is read from it at
    run time, so each power is the C library's ``pow`` (of |x|, as Python's ``**`` takes an even power of a
    negative number), never a product the compiler put in its place.  ``oil`` is 1.0 with the observer in the
    loop; ``ox3``, ``ox4`` the observer's estimates before this sample.  Returns ``(status, w1, w2, x̃2, x̃3,
    x̃4, u̇_d, u̇_q, u_d', u_q', z01', z11', z02', z12', z22', z32')``; a status other than 0 means "not computed
    here" (a non-finite value, a singular matrix, a power out of range): the caller runs the plain code.
    """
    fail = (1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if not (math.isfinite(s1) and math.isfinite(s2) and math.isfinite(z01) and math.isfinite(z11)
            and math.isfinite(z02) and math.isfinite(z12) and math.isfinite(z22) and math.isfinite(z32)
            and math.isfinite(r2) and math.isfinite(u_d) and math.isfinite(u_q)):
        return fail
    x2 = z12 + r1
    if not math.isfinite(x2):
        return fail
    # the observer (61), CurrentObserver.peek
    g = c[16] * ox3 + c[17]
    if not abs(g) >= c[39] * abs(c[17]):
        return fail
    x3_hat = (z11 - c[20] * ox4 * x2 - c[21] * u_d + c[40]) / c[19]
    x4_hat = (z22 - c[18] * x2 + r2) / g
    if not (math.isfinite(x3_hat) and math.isfinite(x4_hat)):
        return fail
    if oil > 0.0:
        x3 = x3_hat
        x4 = x4_hat
    else:
        x3 = i_d
        x4 = i_q
    # drift terms A1', A2' (51) at (x̃2, x3, x4, u)
    k1 = c[6]
    k2 = c[7]
    k3 = c[8]
    k4 = c[9]
    k5 = c[10]
    k6 = c[11]
    k7 = c[12]
    k8 = c[13]
    k9 = c[14]
    k10 = c[15]
    xi2 = (k1 * x3 + k2) * x4 + k3 * x2
    xi3 = k4 * x3 + k5 * x2 * x4 + k6 * u_d
    xi4 = k7 * x2 + k8 * x2 * x3 + k9 * x4 + k10 * u_q
    a1 = k4 * xi3 + k5 * (xi2 * x4 + x2 * xi4)
    gx = k1 * x3 + k2
    a2 = (2.0 * k1 * xi3 * xi4 + k1 * x4 * (k4 * xi3 + k5 * xi2 * x4 + k5 * x2 * xi4)
          + gx * (k7 * xi2 + k8 * xi2 * x3 + k8 * x2 * xi3 + k9 * xi4)
          + k3 * (k1 * xi3 * x4 + gx * xi4 + k3 * xi2)) - r4
    # w1: the r = 2 nested law on (z01, z11/λc1) (55)
    p0 = z01
    p1 = z11 * c[2]
    if not math.isfinite(p1):
        return fail
    psi = p1 + math.sqrt(abs(p0)) * (1.0 if p0 > 0.0 else (-1.0 if p0 < 0.0 else 0.0))
    w1 = -c[0] * (1.0 if psi > 0.0 else (-1.0 if psi < 0.0 else 0.0))
    # w2: the r = 4 nested law on (z02, z12/λc2, z22/λc2², z32/λc2³) (57)
    q0 = z02
    q1 = z12 * c[3]
    q2 = z22 * c[4]
    q3 = z32 * c[5]
    if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(q3)):
        return fail
    a0 = abs(q0)
    psi1 = q1 + 0.5 * a0 ** c[33] * (1.0 if q0 > 0.0 else (-1.0 if q0 < 0.0 else 0.0))
    p4 = abs(q1) ** c[34]
    p3 = a0 ** c[35]
    n2 = p4 + p3
    psi2 = q2 + n2 ** c[36] * (1.0 if psi1 > 0.0 else (-1.0 if psi1 < 0.0 else 0.0))
    p6 = abs(q2) ** c[37]
    n3 = p6 + n2
    root = n3 ** c[38]
    for v in (p4, p3, p6):
        if not math.isfinite(v) or 0.0 < v <= _DBL_MIN:
            return fail
    if not (math.isfinite(n2) and math.isfinite(n3) and math.isfinite(root)):
        return fail
    psi = q3 + 3.0 * root * (1.0 if psi2 > 0.0 else (-1.0 if psi2 < 0.0 else 0.0))
    w2 = -c[1] * (1.0 if psi > 0.0 else (-1.0 if psi < 0.0 else 0.0))
    # u̇ = B⁻¹(w − A') (54), with the guard of B
    gb = k1 * min(max(x3, -c[41]), c[41]) + k2
    if not abs(gb) >= c[39] * abs(k2):
        return fail
    ud_dot = (w1 - a1) / c[11]
    uq_dot = (w2 - a2 - k1 * c[11] * x4 * ud_dot) / (c[15] * gb)
    if not (math.isfinite(ud_dot) and math.isfinite(uq_dot)):
        return fail
    tau = c[22]
    # the differentiator (56) on s1, Euler
    e = z01 - s1
    if e > 0.0:
        corr = -c[23] * e ** c[25]
    elif e < 0.0:
        corr = c[23] * (-e) ** c[25]
    else:
        corr = 0.0
    prev = corr + z11
    m0 = z01 + tau * prev
    e = z11 - prev
    m1 = z11 - tau * c[24] * (1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0))
    # the differentiator (58) on s2, Euler
    e = z02 - s2
    if e > 0.0:
        corr = -c[26] * e ** c[30]
    elif e < 0.0:
        corr = c[26] * (-e) ** c[30]
    else:
        corr = 0.0
    prev = corr + z12
    n0 = z02 + tau * prev
    e = z12 - prev
    if e > 0.0:
        corr = -c[27] * e ** c[31]
    elif e < 0.0:
        corr = c[27] * (-e) ** c[31]
    else:
        corr = 0.0
    prev = corr + z22
    n1 = z12 + tau * prev
    e = z22 - prev
    if e > 0.0:
        corr = -c[28] * e ** c[32]
    elif e < 0.0:
        corr = c[28] * (-e) ** c[32]
    else:
        corr = 0.0
    prev = corr + z32
    n2 = z22 + tau * prev
    e = z32 - prev
    n3 = z32 - tau * c[29] * (1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0))
    return (0, w1, w2, x2, x3_hat, x4_hat, ud_dot, uq_dot, u_d + tau * ud_dot, u_q + tau * uq_dot,
            m0, m1, n0, n1, n2, n3)


_law_step_nb = jit.kernel(_law_step) if jit.COMPILED else None


class SchemeBController:
    """Scheme B of the chapter (dynamic extension, (51)–(58)) with the observer (61).

    Parameters
    ----------
    params_nom : MotorParams
        Nominal motor (controller, differentiators and observer never see the true parameters).
    gains : GainPreset or str
        A scheme-B preset of ``config/pmsm/gains.yaml`` or its name: ``'scheme_b_recommended'`` (α1 = 5;
        α2 = 10⁶ total, λc2 = 11.892; λ(56) = 4.7434, 11; λ(58) = 112.82, 251.98, 2121.3, 2.2·10⁶) or
        ``'scheme_b_chapter'`` (α2 = 50, expected to diverge at 8 kHz, S6c).
    tau : float
        Sampling period, s.
    observer_in_loop : bool
        True: position sensor only — s1 = x̃3(k−1) − i_dref and X = (x̃2, x̃3, x̃4) in A0', B0 (S6-b,
        the package's reading of the chapter's "position sensor only"). False: s1 and X from the measured
        currents, the observer runs in parallel (S6-a).
    i_dref : float
        d-current reference, A.
    discretization : {'euler', 'taylor'}
        Discretisation of both differentiators.

    Notes
    -----
    One sample in the package's order (pre-update differentiator states, the package's rule); the initial
    voltages are u(0) = 0 (motor at rest). The first sample initialises z02 = s2, z01 = s1 and every
    higher z to 0.
    """

    def __init__(self, params_nom, gains, tau, observer_in_loop=True, *, i_dref=0.0, discretization='euler'):
        self.params = params_nom
        self.gains = preset_for(gains, 'B')
        self.tau = cv.number(tau, 'tau', lo=0.0, lo_open=True, hi=0.1, unit='s')
        self.observer_in_loop = cv.flag(observer_in_loop, 'observer_in_loop')
        self.i_dref = cv.number(i_dref, 'i_dref', lo=-6.0, hi=6.0, unit='A')
        self.discretization = cv.choice(discretization, 'discretization', DISCRETIZATIONS)
        self.k = lin.coefficients(params_nom)
        self.diff_s1 = LevantDifferentiator(1, self.gains.diff_s1_lambdas, discretization=self.discretization)
        self.diff_s2 = LevantDifferentiator(3, self.gains.diff_s2_lambdas, discretization=self.discretization)
        self.observer = CurrentObserver(params_nom)
        self._w1 = hosm.ScaledNestedLaw(2, self.gains.alpha1_total, self.gains.lam_c1)
        self._w2 = hosm.ScaledNestedLaw(4, self.gains.alpha2_total, self.gains.lam_c2)
        self.u_d = 0.0
        self.u_q = 0.0
        self._started = False
        self.signals = None
        self._kernel = self._kernel_constants()

    def _kernel_constants(self):
        """The constants of the compiled sample (:func:`_law_step`), or None where it does not apply (no numba,
        Taylor differentiators): then every sample runs the plain code."""
        if _law_step_nb is None or self.discretization != 'euler':
            return None
        d1, d2 = self.diff_s1, self.diff_s2
        constants = (self._w1.alpha, self._w2.alpha, self._w1.factors[1], *self._w2.factors[1:4],   # 0-5
                     *self.k, *self.observer.k[:6], self.tau,                                         # 6-22
                     *d1.lambdas, d1._exp[0], *d2.lambdas, *d2._exp[:3],                              # 23-35
                     0.75, 4.0, 3.0, 1.0 / 6.0, 6.0, 1.0 / 12.0,                                      # 33-38
                     lin.DET_MARGIN, 0.0, lin.I_D_GUARD)                                              # 39-41
        return np.array(constants, dtype=np.float64)

    def reset(self):
        """Back to the state after construction: u = 0, observer at 0, differentiators re-initialised."""
        self.diff_s1.reset(None)
        self.diff_s2.reset(None)
        self.observer.reset()
        self.u_d = self.u_q = 0.0
        self._started = False
        self.signals = None

    def update(self, t, theta_meas, i_meas, ref):
        """Voltages for the period starting at t; advances the voltage state by τ·u̇.

        Parameters
        ----------
        t : float
            Sample time t_k, s.
        theta_meas : float
            Measured mechanical angle θ, rad.
        i_meas : (float, float) or None
            Measured (i_d, i_q), A; not used (may be None) with ``observer_in_loop``.
        ref : sequence of 5 float
            (θ_ref, θ̇_ref, θ̈_ref, θ⃛_ref, θ_ref⁽⁴⁾) at t.

        Returns
        -------
        (float, float)
            (u_d, u_q), V, applied over [t, t + τ); :attr:`signals` holds the internal signals.

        Raises
        ------
        CommandError
            For a NaN/Inf or malformed input, a singular decoupling matrix or observer, or a non-finite
            result; no internal state changes then (the caller holds zero voltage).
        """
        (theta,) = _floats((theta_meas,), 'position measurement', 1)
        r = _floats(ref, 'reference', 5)
        if self.observer_in_loop and i_meas is None:
            i_d = i_q = float('nan')
        else:
            i_d, i_q = _floats(i_meas, 'current measurement', 2)
        k = self.k
        s2 = theta - r[0]
        s1 = (self.observer.x3 if self.observer_in_loop else i_d) - self.i_dref
        if self._started:
            z01, z11 = self.diff_s1.z      # floats already
            z02, z12, z22, z32 = self.diff_s2.z
        else:
            z01, z11 = s1, 0.0
            z02, z12, z22, z32 = s2, 0.0, 0.0, 0.0
        if self._kernel is not None:
            out = _law_step_nb(self._kernel, s1, s2, z01, z11, z02, z12, z22, z32, r[1], r[2], r[4], i_d, i_q,
                               self.u_d, self.u_q, 1.0 if self.observer_in_loop else 0.0, self.observer.x3,
                               self.observer.x4)
            if out[0] == 0:
                _, w1, w2, x2, x3_hat, x4_hat, ud_dot, uq_dot, u_d_next, u_q_next, m0, m1, n0, n1, n2, n3 = out
                u_d, u_q = self.u_d, self.u_q
                self.diff_s1.load((m0, m1))
                self.diff_s2.load((n0, n1, n2, n3))
                self._started = True
                self.observer.set(x3_hat, x4_hat)
                self.u_d = u_d_next
                self.u_q = u_q_next
                self.signals = SchemeBSignals(s1, s2, z01, z11, z02, z12, z22, z32, x2, x3_hat, x4_hat, w1, w2,
                                              u_d, u_q, ud_dot, uq_dot)
                return u_d, u_q
            # not computed there: the plain code below raises what it always raised
        x2 = z12 + r[1]
        u_d, u_q = self.u_d, self.u_q
        x3_hat, x4_hat = self.observer.peek(z11, z22, x2, u_d, r[2])
        x3, x4 = (x3_hat, x4_hat) if self.observer_in_loop else (i_d, i_q)
        a1 = lin.A1p(k, x2, x3, x4, u_d, u_q)                  # − ẍ3ref, = 0 for a constant i_dref
        a2 = lin.A2p(k, x2, x3, x4, u_d, u_q) - r[4]
        w1 = self._w1((z01, z11))
        w2 = self._w2((z02, z12, z22, z32))
        ud_dot, uq_dot = lin.decoupled_control(k, w1, w2, a1, a2, x3, x4)
        if not (math.isfinite(ud_dot) and math.isfinite(uq_dot)):
            raise CommandError(f'voltage rate is not finite (ud_dot={ud_dot}, uq_dot={uq_dot})')
        # commit
        if not self._started:
            self.diff_s1.reset((s1, 0.0))
            self.diff_s2.reset((s2, 0.0, 0.0, 0.0))
            self._started = True
        self.diff_s1.update(s1, self.tau)
        self.diff_s2.update(s2, self.tau)
        self.observer.set(x3_hat, x4_hat)
        self.u_d = u_d + self.tau * ud_dot
        self.u_q = u_q + self.tau * uq_dot
        self.signals = SchemeBSignals(s1, s2, z01, z11, z02, z12, z22, z32, x2, x3_hat, x4_hat, w1, w2,
                                      u_d, u_q, ud_dot, uq_dot)
        return u_d, u_q
