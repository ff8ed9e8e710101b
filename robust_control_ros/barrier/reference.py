"""Reference motion and feed-forward of the opening manoeuvre, on the controller's period grid.

The controller needs, at each t_k = kT, the motor angle θ_m*, the motor speed r = ω_m* and the
feed-forward average voltage u_ff (Sec. VI-A, (24)). The OCP (27) is one way to make
them; :meth:`BarrierReference.rest_to_rest` is a simpler one built from a quintic and the inverse of
the averaged model.
"""
import math
from dataclasses import dataclass

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.barrier import driver, mechanism
from robust_control_ros.errors import CommandError, ConfigError

__all__ = ['FEEDFORWARDS', 'VOLTAGE_MARGIN', 'ReferenceSample', 'BarrierReference', 'feedforward_band_clip']

FEEDFORWARDS = ('inverse_model', 'none')
#: Margin of the voltage band of the feed-forward, as a fraction of its width (μ of (26)).
VOLTAGE_MARGIN = 0.05


@dataclass(frozen=True)
class ReferenceSample:
    """Reference at time t (s): motor angle θ_m* (rad), motor speed ω_m* (rad/s), feed-forward u_ff (V)."""

    t: float
    theta_m: float
    omega_m: float
    u_ff: float


class BarrierReference:
    """Reference trajectory sampled on a uniform time grid (normally t_k = kT).

    Parameters
    ----------
    t : array_like
        Uniform, increasing sample times, s.
    theta_m, omega_m, u_ff : array_like
        Motor angle (rad), motor speed (rad/s) and feed-forward voltage (V) at those times.

    Raises
    ------
    ConfigError
        If the arrays are not 1-D, of equal non-zero length, finite, or the grid is not uniform.
    """

    def __init__(self, t, theta_m, omega_m, u_ff):
        arrays = {}
        for name, value in (('t', t), ('theta_m', theta_m), ('omega_m', omega_m), ('u_ff', u_ff)):
            a = np.array(value, dtype=float)
            if a.ndim != 1 or a.size == 0:
                raise ConfigError(f'reference.{name}', f'must be a non-empty 1-D array, got shape {a.shape}')
            if not np.all(np.isfinite(a)):
                raise ConfigError(f'reference.{name}', 'must be finite everywhere')
            a.setflags(write=False)
            arrays[name] = a
        n = arrays['t'].size
        for name, a in arrays.items():
            if a.size != n:
                raise ConfigError(f'reference.{name}', f'must have the length of t ({n}), got {a.size}')
        self.t, self.theta_m, self.omega_m, self.u_ff = (arrays[k] for k in ('t', 'theta_m', 'omega_m', 'u_ff'))
        if n > 1:
            dt = np.diff(self.t)
            self.dt = float(dt.mean())
            if self.dt <= 0.0 or np.max(np.abs(dt - self.dt)) > 1e-9 * max(1.0, abs(self.dt)):
                raise ConfigError('reference.t', 'must be uniform and increasing')
        else:
            self.dt = math.inf

    def __len__(self):
        return self.t.size

    @property
    def duration(self):
        """Time from the first to the last sample, s."""
        return float(self.t[-1] - self.t[0])

    def sample(self, t):
        """Reference at time t: the sample with index round((t − t_0)/Δt), held beyond either end.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        ReferenceSample

        Raises
        ------
        CommandError
            If t is not finite.
        """
        t = float(t)
        if not math.isfinite(t):
            raise CommandError(f'reference time must be finite, got {t}')
        if self.t.size == 1:
            k = 0
        else:
            k = int(math.floor((t - self.t[0]) / self.dt + 0.5))
            k = min(max(k, 0), self.t.size - 1)
        return ReferenceSample(t, float(self.theta_m[k]), float(self.omega_m[k]), float(self.u_ff[k]))

    @classmethod
    def rest_to_rest(cls, params, t_move, duration, theta_target=None, feedforward='inverse_model'):
        """Quintic rest-to-rest opening and its model-inverse feed-forward.

        Parameters
        ----------
        params : BarrierParams
            Nominal (controller) model.
        t_move : float
            Duration of the motion, s, in (0, 600].
        duration : float
            Time span of the reference, s, in (0, 3600]; samples at t_k = kT, k = 0 … round(duration/T).
            Beyond t_move the target is held.
        theta_target : float, optional
            Final bar angle, rad, in (0, π/2]; default ``params.theta_f``.
        feedforward : {'inverse_model', 'none'}
            'inverse_model': u_ff from the averaged model (9) with L_a → 0 (see Notes); 'none': zeros.

        Returns
        -------
        BarrierReference

        Raises
        ------
        ConfigError
            Naming ``reference.t_move``, ``reference.duration``, ``reference.theta_target`` or
            ``reference.feedforward``.

        Notes
        -----
        Bar motion θ*(t) = θ_target (10τ³ − 15τ⁴ + 6τ⁵), τ = t/t_move ∈ [0, 1]: zero speed and
        acceleration at both ends, so the bar arrives at the stop at rest. On the motor side
        θ_m* = θ*/N_g, ω_m* = dθ*/dt / N_g. With L_a → 0 in (9) the current that produces the motion is

            i* = (J_tot dω_m*/dt + b_tot(θ*) ω_m* + τ_r(θ*) N_g/η + τ_c tanh(ω_m*/ω_ε)) / k_t

        (smooth Coulomb as in the OCP) and u* = R_a i* + k_t ω_m*, clipped to the band
        [ū_a,m + μ, ū_a,M − μ], μ = 0.05 (ū_a,M − ū_a,m), at e = k_t ω_m* (26): the
        feed-forward never asks for a voltage the driver cannot give.
        """
        t_move = cv.number(t_move, 'reference.t_move', lo=0.0, hi=600.0, lo_open=True, unit='s')
        duration = cv.number(duration, 'reference.duration', lo=0.0, hi=3600.0, lo_open=True, unit='s')
        theta_target = params.theta_f if theta_target is None else cv.number(
            theta_target, 'reference.theta_target', lo=0.0, hi=0.5 * math.pi, lo_open=True, unit='rad')
        feedforward = cv.choice(feedforward, 'reference.feedforward', FEEDFORWARDS)

        n = int(round(duration / params.T))
        t = np.arange(n + 1) * params.T
        tau = np.clip(t / t_move, 0.0, 1.0)
        s = tau ** 3 * (10.0 + tau * (-15.0 + 6.0 * tau))
        ds = 30.0 * tau ** 2 * (1.0 - tau) ** 2 / t_move
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / t_move ** 2
        theta_bar = theta_target * s
        theta_m = theta_bar / params.N_g
        omega_m = theta_target * ds / params.N_g
        if feedforward == 'none':
            u_ff = np.zeros_like(t)
        else:
            alpha_m = theta_target * dds / params.N_g
            torque = (params.J_tot * alpha_m
                      + mechanism.total_damping(params, theta_bar) * omega_m
                      + mechanism.load_torque(params, theta_bar) * params.N_g / params.eta
                      + params.tau_c * np.tanh(omega_m / params.omega_eps))
            i_ff = torque / params.k_t
            e = params.k_t * omega_m
            u_ff = feedforward_band_clip(params.R_a * i_ff + e, e, params.V_hat)
        return cls(t, theta_m, omega_m, u_ff)

    @classmethod
    def from_ocp(cls, result):
        """The paper's reference and feed-forward from a solved OCP (paper Sec. VI-A).

        Parameters
        ----------
        result : OcpResult
            Solution of :func:`robust_control_ros.barrier.ocp.solve_reference_ocp`.

        Returns
        -------
        BarrierReference
            On the OCP grid t_k = k T_s, k = 0…N: r = x3* (speed reference), θ_m* = x2* (for the PD
            position error) and u_ff = u* (the node value, not the period mean).
        """
        return cls(result.t, result.theta_m, result.omega_m, result.u)


def feedforward_band_clip(u, e, V_hat, margin=VOLTAGE_MARGIN):
    """Clip u to the driver's band tightened by ``margin`` of its width, V (μ of (26)).

    Parameters
    ----------
    u, e : float or array_like
        Requested average voltage and back-EMF, V.
    V_hat : float
        Peak supply voltage, V.
    margin : float
        Fraction μ/(ū_a,M − ū_a,m) left free for the feedback on each side.
    """
    u_m = np.asarray(driver.voltage_min(e, V_hat))
    u_M = np.asarray(driver.voltage_max(e, V_hat))
    mu = margin * (u_M - u_m)
    clipped = np.clip(np.asarray(u, dtype=float), u_m + mu, u_M - mu)
    return float(clipped) if clipped.ndim == 0 else clipped
