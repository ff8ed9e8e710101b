"""Scheme B: dynamic-extension HOSM position controller with continuous voltages, 2-sliding on i_d and
4-sliding on θ, optionally driven by the position-only observer (spec §2.5, §3.4, §3.5, §5.2; chapter
section 2.2.2, (51)–(61)).

The voltage rates u̇ = B0(X)⁻¹[−A0'(X, u, t) + w] (54) are the control; the voltages u are integrated at
the sampling rate, so the applied u_d, u_q are continuous (piecewise linear between samples). A first-order
differentiator (56) on s1 and a third-order one (58) on s2 supply the derivatives for the nested laws (55),
(57) and the observer (61).

Limits (spec §10, review C1): a model inversion of a stiff sixth-order chain — no robustness to R or L
errors, and no load above ≈ 0.04 N·m with the recommended gains. The chapter's gains (α2 = 50) diverge at 8 kHz.
"""
import math
from typing import NamedTuple

from robust_control_ros import config_values as cv
from robust_control_ros.errors import CommandError
from robust_control_ros.pmsm import hosm
from robust_control_ros.pmsm import linearization as lin
from robust_control_ros.pmsm.controller_a import DISCRETIZATIONS, preset_for
from robust_control_ros.pmsm.differentiator import LevantDifferentiator
from robust_control_ros.pmsm.observer import CurrentObserver


class SchemeBSignals(NamedTuple):
    """Internal signals of the last scheme-B sample, for logging (spec §9).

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
        §5.2 interpretation of the chapter's "position sensor only"). False: s1 and X from the measured
        currents, the observer runs in parallel (S6-a).
    i_dref : float
        d-current reference, A.
    discretization : {'euler', 'taylor'}
        Discretisation of both differentiators (§4.4).

    Notes
    -----
    One sample in the order of §3.5 (pre-update differentiator states, review C10); the initial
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
            za, zb = self.diff_s1.z, self.diff_s2.z
            z01, z11 = float(za[0]), float(za[1])
            z02, z12, z22, z32 = float(zb[0]), float(zb[1]), float(zb[2]), float(zb[3])
        else:
            z01, z11 = s1, 0.0
            z02, z12, z22, z32 = s2, 0.0, 0.0, 0.0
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
