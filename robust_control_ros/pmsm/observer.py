"""Speed and dq-current observer from the position alone (chapter (59)–(61), (63)–(64)).

The speed is the differentiated position, x̃2 = ṡ2 + θ̇_ref (59); the currents follow by inverting the
i_d equation and the torque balance of (33) with the load ignored (60):

    x̃3 = [ṡ1 − k5 x̃4 x̃2 − k6 u1 + ẋ3ref] / k4,     x̃4 = [s̈2 − k3 x̃2 + θ̈_ref] / (k1 x̃3 + k2)

(chapter prints k6·u2: typo), solved by one Jacobi step per sample (61). It needs a continuous
u1 and ṡ1, i.e. the dynamic extension of scheme B; under a load x̃4 is biased by −T_l/(P[(L_d − L_q)x3 + ψ_f])
(a limitation of the chapter's observer), and it has no robustness to R or L errors (it is a model inversion).
"""
import math

from robust_control_ros.errors import CommandError
from robust_control_ros.pmsm import linearization as lin

__all__ = ['speed_estimate', 'acceleration_estimate', 'CurrentObserver']


def speed_estimate(z1, theta_ref_dot):
    """x̃2 = ṡ2 + θ̇_ref (59)/(64), rad/s, with ṡ2 taken from a differentiator on s2 (z1, rad/s)."""
    return z1 + theta_ref_dot


def acceleration_estimate(z2, theta_ref_ddot):
    """dx̃2/dt = s̈2 + θ̈_ref (64, dot restored), rad/s², with s̈2 from a differentiator (z2)."""
    return z2 + theta_ref_ddot


class CurrentObserver:
    """Jacobi recursion (61) for the dq currents, nominal parameters.

    Parameters
    ----------
    params_nom : MotorParams
        Nominal motor.
    x3_0, x4_0 : float
        Initial estimates x̃3, x̃4, A (0 for a motor at rest).

    Attributes
    ----------
    x3, x4 : float
        Current estimates x̃3 ≈ i_d, x̃4 ≈ i_q, A.

    Notes
    -----
    One iteration per sample suffices: the map's contraction factor is ≈ 2·10⁻⁴·|x2 x4|, so
    the estimates converge to the fixed point of (60) as the differentiator outputs settle.
    """

    def __init__(self, params_nom, x3_0=0.0, x4_0=0.0):
        self.params = params_nom
        self.k = lin.coefficients(params_nom)
        self._x0 = (float(x3_0), float(x4_0))
        self.x3, self.x4 = self._x0

    def reset(self):
        """Back to the initial estimates."""
        self.x3, self.x4 = self._x0

    def peek(self, s1_dot, s2_ddot, x2, u1, theta_ref_ddot, i_dref_dot=0.0):
        """The next estimates (x̃3, x̃4) of (61) without changing the state.

        Parameters
        ----------
        s1_dot : float
            ṡ1 from the first-order differentiator (56) on s1, A/s.
        s2_ddot : float
            s̈2 from the third-order differentiator (58) on s2, rad/s².
        x2 : float
            Speed estimate x̃2, rad/s.
        u1 : float
            d-axis voltage applied during this sample, V.
        theta_ref_ddot : float
            θ̈_ref, rad/s².
        i_dref_dot : float
            ẋ3ref, A/s (0 for a constant i_d reference).

        Returns
        -------
        (float, float)
            (x̃3, x̃4) at this sample, A.

        Raises
        ------
        CommandError
            If an input is not finite or k1·x̃3 + k2 vanishes.
        """
        if not lin.all_finite(s1_dot, s2_ddot, x2, u1, theta_ref_ddot, i_dref_dot):
            raise CommandError('observer inputs must be finite')
        k1, k2, k3, k4, k5, k6 = self.k[:6]
        g = k1 * self.x3 + k2
        if not abs(g) >= lin.DET_MARGIN * abs(k2):
            raise CommandError(f'observer singular at x3 = {self.x3:g} A')
        x3 = (s1_dot - k5 * self.x4 * x2 - k6 * u1 + i_dref_dot) / k4
        x4 = (s2_ddot - k3 * x2 + theta_ref_ddot) / g
        if not (math.isfinite(x3) and math.isfinite(x4)):
            raise CommandError('observer estimate is not finite')
        return x3, x4

    def set(self, x3, x4):
        """Commit estimates computed by :meth:`peek`."""
        self.x3, self.x4 = float(x3), float(x4)

    def step(self, s1_dot, s2_ddot, x2, u1, theta_ref_ddot, i_dref_dot=0.0):
        """One Jacobi step (61): :meth:`peek` then :meth:`set`; returns (x̃3, x̃4), A."""
        x3, x4 = self.peek(s1_dot, s2_ddot, x2, u1, theta_ref_ddot, i_dref_dot)
        self.set(x3, x4)
        return x3, x4
