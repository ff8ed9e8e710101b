"""Scheme A: linearising MIMO HOSM position controller, 1-sliding on i_d and 3-sliding on θ
(chapter Sec. 2.2.1, (34)–(50)).

One sample: the second-order Levant differentiator (49) on s2 = θ − θ_ref supplies (z0, z1, z2) ≈ (s2, ṡ2, s̈2)
and the speed x̂2 = z1 + θ̇_ref; w1 = −α1 sgn(i_d − i_dref) (47), w2 = the r = 3 nested law (48)/(50), optionally
time-scaled (after Levant & Michael 2009); the voltages u = B0⁻¹(−A0 + w) (43) are held over the coming period.
The object never touches the plant, so the same instance drives the batch simulation and a ROS node.
"""
import math
from typing import NamedTuple

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros import jit
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.pmsm import hosm
from robust_control_ros.pmsm import linearization as lin
from robust_control_ros.pmsm.differentiator import LevantDifferentiator
from robust_control_ros.pmsm.params import load_gain_preset
from robust_control_ros.pmsm.torque_estimator import CHAPTER_LAMBDAS, TorqueEstimator

__all__ = ['DISCRETIZATIONS', 'SchemeASignals', 'preset_for', 'SchemeAController']

DISCRETIZATIONS = ('euler', 'taylor')


class SchemeASignals(NamedTuple):
    """Internal signals of the last scheme-A sample, for logging.

    Attributes
    ----------
    s1, s2 : float
        Sliding variables i_d − i_dref (A) and θ − θ_ref (rad).
    z0, z1, z2 : float
        Differentiator state used by the law (pre-update), ≈ s2, ṡ2, s̈2.
    x2_hat : float
        Speed estimate z1 + θ̇_ref, rad/s.
    w1, w2 : float
        Sliding-mode inputs, A/s and rad/s³.
    tl_hat : float
        Load-torque estimate T̃_l (N·m), NaN without an estimator.
    u_d, u_q : float
        Voltages for the coming period, V.
    """

    s1: float
    s2: float
    z0: float
    z1: float
    z2: float
    x2_hat: float
    w1: float
    w2: float
    tl_hat: float
    u_d: float
    u_q: float


def preset_for(gains, scheme):
    """A :class:`~robust_control_ros.pmsm.params.GainPreset` from a preset or its name, checked for ``scheme``.

    Raises
    ------
    ConfigError
        Naming ``gains`` if the preset belongs to the other scheme or is not a preset.
    """
    if isinstance(gains, str):
        gains = load_gain_preset(gains)
    if not hasattr(gains, 'alpha2_total') or getattr(gains, 'scheme', None) != scheme:
        raise ConfigError('gains', f'must be a scheme-{scheme} gain preset, got {gains!r}')
    return gains


def _finite_inputs(theta_meas, i_meas, ref):
    try:
        theta = float(theta_meas)
        i_d, i_q = i_meas
        i_d, i_q = float(i_d), float(i_q)
        r = tuple(map(float, ref))
    except (TypeError, ValueError) as exc:
        raise CommandError(f'unusable measurement or reference: {exc}') from None
    if len(r) < 4:
        raise CommandError(f'reference must hold θ_ref and its first 3 derivatives, got {len(r)} values')
    isfinite = math.isfinite
    if not (isfinite(theta) and isfinite(i_d) and isfinite(i_q)):
        raise CommandError(f'measurement must be finite, got theta={theta}, i_d={i_d}, i_q={i_q}')
    for v in r:
        if not isfinite(v):
            raise CommandError(f'reference must be finite, got {r}')
    return theta, i_d, i_q, r


def _law_step(c, s1, s2, z0, z1, z2, r1, r3, i_d, i_q):
    """One scheme-A sample without a load estimator, Euler differentiator: what :meth:`SchemeAController.update`
    computes, the same operations in the same order, as a compiled kernel.

    ``c`` holds the constants (:meth:`SchemeAController._kernel_constants`): α1, α2, 1/λc2, 1/λc2², k1 … k10,
    τ, λ0 … λ2 of (49), their exponents 2/3 and 1/2, then 2/3, 1/6 and 3 of the r = 3 law, the guard current
    and the margin of B (every exponent is read at run time, so each power is the C library's ``pow``, as in
    Python, never a product or a square root the compiler put in its place).  Returns ``(status, w1, w2, x̂2, u_d, u_q, z0', z1', z2')``; a status other than 0 means "not
    computed here" (a non-finite value, a singular B): the caller runs the plain code, which raises.
    """
    if not (math.isfinite(s1) and math.isfinite(s2) and math.isfinite(z0) and math.isfinite(z1)
            and math.isfinite(z2)):
        return 1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    x2_hat = z1 + r1
    # w1: the r = 1 law on s1 (47)
    w1 = -c[0] * (1.0 if s1 > 0.0 else (-1.0 if s1 < 0.0 else 0.0))
    # w2: the r = 3 nested law on (z0, z1/λc, z2/λc²) (48), (50)
    q0 = z0
    q1 = z1 * c[2]
    q2 = z2 * c[3]
    if not (math.isfinite(q1) and math.isfinite(q2)):
        return 1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    a0 = abs(q0)
    psi1 = q1 + a0 ** c[20] * (1.0 if q0 > 0.0 else (-1.0 if q0 < 0.0 else 0.0))
    cube = abs(q1) ** c[22]
    root = (cube + a0 * a0) ** c[21]
    if not (math.isfinite(cube) and math.isfinite(root)) or 0.0 < cube <= 2.2250738585072014e-308:
        return 1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0    # Python's ** raises on overflow and on underflow
    psi = q2 + 2.0 * root * (1.0 if psi1 > 0.0 else (-1.0 if psi1 < 0.0 else 0.0))
    w2 = -c[1] * (1.0 if psi > 0.0 else (-1.0 if psi < 0.0 else 0.0))
    # drift terms A1, A2 (35), (37) at (x̂2, i_d, i_q)
    k1 = c[4]
    k2 = c[5]
    k3 = c[6]
    k4 = c[7]
    k5 = c[8]
    k7 = c[10]
    k8 = c[11]
    k9 = c[12]
    a1 = k4 * i_d + k5 * x2_hat * i_q
    g = k1 * i_d + k2
    a2 = (k1 * i_q * (k4 * i_d + k5 * x2_hat * i_q) + g * (k7 * x2_hat + k8 * x2_hat * i_d + k9 * i_q)
          + k3 * (g * i_q + k3 * x2_hat)) - r3
    # u = B⁻¹(w − A) (43), with the guard of B
    gb = k1 * min(max(i_d, -c[23]), c[23]) + k2
    if not abs(gb) >= c[24] * abs(k2):
        return 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    b11 = c[9]
    b21 = k1 * c[9] * i_q
    b22 = c[13] * gb
    u_d = (w1 - a1) / b11
    u_q = (w2 - a2 - b21 * u_d) / b22
    if not (math.isfinite(u_d) and math.isfinite(u_q)):
        return 3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    # the differentiator (49) on s2, Euler (LevantDifferentiator.update)
    tau = c[14]
    e = z0 - s2
    if e > 0.0:
        corr = -c[15] * e ** c[18]
    elif e < 0.0:
        corr = c[15] * (-e) ** c[18]
    else:
        corr = 0.0
    prev = corr + z1
    n0 = z0 + tau * prev
    e = z1 - prev
    if e > 0.0:
        corr = -c[16] * e ** c[19]
    elif e < 0.0:
        corr = c[16] * (-e) ** c[19]
    else:
        corr = 0.0
    prev = corr + z2
    n1 = z1 + tau * prev
    e = z2 - prev
    n2 = z2 - tau * c[17] * (1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0))
    return 0, w1, w2, x2_hat, u_d, u_q, n0, n1, n2


_law_step_nb = jit.kernel(_law_step) if jit.COMPILED else None


class SchemeAController:
    """Scheme A of the chapter: u = B0(x̂)⁻¹[−A0(x̂, t) + w] (43) with HOSM inputs w (47), (50).

    Parameters
    ----------
    params_nom : MotorParams
        Nominal motor; the controller, differentiator and estimator never see the true parameters.
    gains : GainPreset or str
        A scheme-A preset of ``config/pmsm/gains.yaml`` or its name: ``'scheme_a_chapter'`` (α1 = 5,
        α2 = 3300, λ = 150/160/400) or ``'scheme_a_robust'`` (α2 = 10⁶ *total*, λc = 6.7168,
        λ = 251.98/2121.3/2.2·10⁶). ``alpha2_total`` is the total gain α_b·λc³.
    tau : float
        Sampling period, s (125 µs in the reference scenarios).
    tl_comp : bool
        Feed the load-torque estimate forward: A20 → A20 − k3·T̃_l/J (the package's use of (62), S3-b). Creates a
        :class:`TorqueEstimator` if none is given.
    torque_estimator : TorqueEstimator, optional
        Estimator run alongside (S3-a logs T̃_l without feeding it forward).
    i_dref : float
        d-current reference, A (0: no reluctance torque, (34)).
    discretization : {'euler', 'taylor'}
        Discretisation of the differentiators; Euler is the chapter-like default.

    Notes
    -----
    The package's discrete algorithm, with the *pre-update* differentiator state (the package's rule; all
    scenario figures use it). The speed in A0 is the differentiated one, x̂2 = z1 + θ̇_ref — using the
    measured speed would be worse (3·10⁻² rad instead of 2.8·10⁻³ rad in S1): the currents are measured,
    the speed is not. The first sample initialises the differentiator with z0 = s2, z1 = z2 = 0 (plant and
    reference at rest).
    """

    def __init__(self, params_nom, gains, tau, tl_comp=False, *, torque_estimator=None, i_dref=0.0,
                 discretization='euler'):
        self.params = params_nom
        self.gains = preset_for(gains, 'A')
        self.discretization = cv.choice(discretization, 'discretization', DISCRETIZATIONS)
        self.tau = cv.number(tau, 'tau', lo=0.0, lo_open=True, hi=0.1, unit='s')
        self.tl_comp = cv.flag(tl_comp, 'tl_comp')
        self.i_dref = cv.number(i_dref, 'i_dref', lo=-6.0, hi=6.0, unit='A')
        self.k = lin.coefficients(params_nom)
        self._J = float(params_nom.J)
        if torque_estimator is None and self.tl_comp:
            torque_estimator = TorqueEstimator(params_nom, self.gains.estimator_lambdas or CHAPTER_LAMBDAS,
                                               self.discretization)
        self.torque_estimator = torque_estimator
        self.differentiator = LevantDifferentiator(2, self.gains.diff_s2_lambdas,
                                                   discretization=self.discretization)
        self._w1 = hosm.ScaledNestedLaw(1, self.gains.alpha1_total, self.gains.lam_c1)
        self._w2 = hosm.ScaledNestedLaw(3, self.gains.alpha2_total, self.gains.lam_c2)
        self._started = False
        self.signals = None
        self._kernel = self._kernel_constants()

    def _kernel_constants(self):
        """The constants of the compiled sample (:func:`_law_step`), or None where it does not apply (no numba, a
        load estimator, Taylor differentiators): then every sample runs the plain code."""
        if _law_step_nb is None or self.torque_estimator is not None or self.discretization != 'euler':
            return None
        d = self.differentiator
        return np.array((self._w1.alpha, self._w2.alpha, self._w2.factors[1], self._w2.factors[2], *self.k,
                         self.tau, *d.lambdas, d._exp[0], d._exp[1], 2.0 / 3.0, 1.0 / 6.0, 3.0, lin.I_D_GUARD,
                         lin.DET_MARGIN), dtype=np.float64)

    def reset(self):
        """Return to the state after construction (differentiators re-initialised on the next sample)."""
        self.differentiator.reset(None)
        if self.torque_estimator is not None:
            self.torque_estimator.reset()
        self._started = False
        self.signals = None

    def update(self, t, theta_meas, i_meas, ref):
        """Voltages for the period starting at t.

        Parameters
        ----------
        t : float
            Sample time t_k, s (the law itself is time-invariant; kept for the common interface).
        theta_meas : float
            Measured mechanical angle θ, rad.
        i_meas : (float, float)
            Measured (i_d, i_q), A.
        ref : sequence of float
            (θ_ref, θ̇_ref, θ̈_ref, θ⃛_ref[, θ_ref⁽⁴⁾]) at t, rad … rad/s³, e.g. from ``cos_squared_reference``.

        Returns
        -------
        (float, float)
            (u_d, u_q), V, to be held over [t, t + τ). :attr:`signals` holds the internal signals.

        Raises
        ------
        CommandError
            For a NaN/Inf or malformed measurement or reference, or a singular decoupling matrix; no
            internal state is changed then (the caller holds zero voltage).
        """
        theta, i_d, i_q, r = _finite_inputs(theta_meas, i_meas, ref)
        k = self.k
        s2 = theta - r[0]
        s1 = i_d - self.i_dref
        if self._started:
            z0, z1, z2 = self.differentiator.z     # floats already
        else:
            z0, z1, z2 = s2, 0.0, 0.0
        if self._kernel is not None:
            status, w1, w2, x2_hat, u_d, u_q, n0, n1, n2 = _law_step_nb(self._kernel, s1, s2, z0, z1, z2, r[1], r[3],
                                                                        i_d, i_q)
            if status == 0:
                self.differentiator.load((n0, n1, n2))
                self._started = True
                self.signals = SchemeASignals(s1, s2, z0, z1, z2, x2_hat, w1, w2, float('nan'), u_d, u_q)
                return u_d, u_q
            # not computed there: the plain code below raises what it always raised
        x2_hat = z1 + r[1]
        w1 = self._w1((s1,))
        w2 = self._w2((z0, z1, z2))
        a1 = lin.A1(k, x2_hat, i_d, i_q)            # − ẋ3ref, = 0 for a constant i_dref
        a2 = lin.A2(k, x2_hat, i_d, i_q) - r[3]
        tl_hat = float('nan')
        est = self.torque_estimator
        if est is not None:
            tl_hat = est.value(s2, i_d, i_q, r[1], r[2])
            if self.tl_comp:
                a2 -= k[2] * tl_hat / self._J
        u_d, u_q = lin.decoupled_control(k, w1, w2, a1, a2, i_d, i_q)
        if not (math.isfinite(u_d) and math.isfinite(u_q)):
            raise CommandError(f'control is not finite (u_d={u_d}, u_q={u_q})')
        # commit: only now that the output exists do the differentiators move on
        if not self._started:
            self.differentiator.reset((s2, 0.0, 0.0))
            self._started = True
        self.differentiator.update(s2, self.tau)
        if est is not None:
            est.advance(s2, self.tau)
        self.signals = SchemeASignals(s1, s2, z0, z1, z2, x2_hat, w1, w2, tl_hat, u_d, u_q)
        return u_d, u_q
