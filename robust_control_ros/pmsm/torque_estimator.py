"""On-line load-torque estimate from position and current measurements (chapter Sec. 2.2.3, (62)–(66)).

T̃_l = P[(L_d − L_q) i_d + ψ_f] i_q − B x̃2 − J x̃̇2 (62)/(66): the torque balance (28) solved for T_l with the
speed x̃2 = z1 + θ̇_ref and acceleration x̃̇2 = z2 + θ̈_ref from a dedicated second-order Levant differentiator
(65) on s2 = θ − θ_ref (chapter gains 130, 150, 500; a separate instance from the controller's (49), though the
chapter reuses (58)'s symbols).
"""
import math

from robust_control_ros.errors import CommandError
from robust_control_ros.pmsm.differentiator import LevantDifferentiator

__all__ = ['CHAPTER_LAMBDAS', 'TorqueEstimator']

#: Differentiator gains λ0, λ1, λ2 of (65) (chapter, sign of the last line restored).
CHAPTER_LAMBDAS = (130.0, 150.0, 500.0)


class TorqueEstimator:
    """Load-torque estimator of (66), nominal parameters.

    Parameters
    ----------
    params_nom : MotorParams
        Nominal motor (P, L_d, L_q, ψ_f, B, J).
    lambdas : sequence of 3 float
        Gains of the second-order differentiator (65).
    discretization : {'euler', 'taylor'}
        Discretisation of that differentiator.

    Notes
    -----
    The estimate at sample k uses the *pre-update* differentiator state (the package's rule), i.e. the
    state before s2(t_k) is fed in, so that :meth:`value` and :meth:`advance` can be separated: a
    controller first reads T̃_l for its feed-forward, and advances the differentiator only once its
    own output has been computed without error. The first call of :meth:`advance` (or of
    :meth:`value` on an unstarted estimator) initialises z0 = s2, z1 = z2 = 0 (motor and reference at rest).
    """

    def __init__(self, params_nom, lambdas=CHAPTER_LAMBDAS, discretization='euler'):
        self.params = params_nom
        self._kt_rel = float(params_nom.P) * (float(params_nom.Ld) - float(params_nom.Lq))
        self._kt = float(params_nom.P) * float(params_nom.psi_f)
        self._B = float(params_nom.B)
        self._J = float(params_nom.J)
        self.lambdas = tuple(float(v) for v in lambdas)
        self.discretization = discretization
        self.differentiator = LevantDifferentiator(2, self.lambdas, discretization=discretization)
        self._started = False

    def reset(self):
        """Forget the differentiator state; the next sample re-initialises it."""
        self.differentiator.reset(None)
        self._started = False

    def _z(self, s2):
        if not self._started:
            return s2, 0.0, 0.0
        z = self.differentiator.z
        return float(z[0]), float(z[1]), float(z[2])

    def value(self, s2, i_d, i_q, r1, r2):
        """T̃_l (N·m) of (66) from the current (pre-update) differentiator state.

        Parameters
        ----------
        s2 : float
            Position error θ − θ_ref at this sample, rad (only used before the first sample).
        i_d, i_q : float
            Measured currents, A.
        r1, r2 : float
            θ̇_ref (rad/s) and θ̈_ref (rad/s²) at this sample.
        """
        _, z1, z2 = self._z(s2)
        x2 = z1 + r1
        x2_dot = z2 + r2
        return (self._kt_rel * i_d + self._kt) * i_q - self._B * x2 - self._J * x2_dot

    def advance(self, s2, tau):
        """Feed s2(t_k) (rad) into the differentiator (65) over one step tau (s).

        Raises
        ------
        CommandError
            If s2 is not finite (the state is left untouched).
        """
        if not math.isfinite(s2):
            raise CommandError(f'torque estimator input must be finite, got s2={s2}')
        if not self._started:
            self.differentiator.reset((s2, 0.0, 0.0))
            self._started = True
        self.differentiator.update(s2, tau)

    def speed(self, s2, r1):
        """Speed estimate x̃2 = z1 + θ̇_ref of (64), rad/s (pre-update state)."""
        return self._z(s2)[1] + r1
