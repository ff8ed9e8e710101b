"""Opening controllers of the barrier, run once per period t_k = kT (Sec. VI-B and VII).

Both are plain objects with ``update(t, measurement, ref) -> BarrierCommand``; they never touch the
plant, so the same object drives the batch simulation and the ROS controller node.
"""
import math
from dataclasses import astuple, dataclass, fields

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.barrier import driver
from robust_control_ros.errors import CommandError, ConfigError

__all__ = ['CONTROLLER_KINDS', 'BarrierCommand', 'FeedbackLinearisingPD', 'ProductionPD', 'make_controller']

CONTROLLER_KINDS = ('fl_pd', 'production_pd')


@dataclass(frozen=True)
class BarrierCommand:
    """Output of one controller update.

    Attributes
    ----------
    delta : float
        Duty cycle for the coming period, in [0, 1].
    u : float
        Requested average voltage u = u_ff + u_fb before saturation, V (24), (35).
    u_s : float
        Average voltage the driver is expected to deliver after saturation, V (inverse (19) with saturation).
    u_ff, u_fb : float
        Feed-forward and feedback parts of u, V.
    e_theta, e_omega : float
        Tracking errors θ_m* − θ̂_m (rad) and ω_m* − ω̂_m (rad/s), motor side.

    Notes
    -----
    The production PD acts on δ directly and has no voltage loop: its u, u_s, u_ff and u_fb are 0.
    """

    delta: float
    u: float
    u_s: float
    u_ff: float
    u_fb: float
    e_theta: float
    e_omega: float

    @classmethod
    def safe(cls):
        """The command that stops driving the motor: δ = 0 (the unpowered bar is held by friction)."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    @classmethod
    def labels(cls):
        """Names of the entries of :meth:`as_array`, in order."""
        return tuple(f.name for f in fields(cls))

    def as_array(self):
        """The command as a float64 vector ordered as :meth:`labels`."""
        return np.array(astuple(self), dtype=float)


def _tracking_errors(t, measurement, ref):
    """(e_θ, e_ω, u_ff, ω̂) from a measurement and a reference sample; CommandError if unusable."""
    if hasattr(ref, 'sample'):
        ref = ref.sample(t)
    try:
        theta_hat = float(measurement.theta_m)
        omega_hat = float(measurement.omega_m)
        theta_ref = float(ref.theta_m)
        omega_ref = float(ref.omega_m)
        u_ff = float(ref.u_ff)
    except (AttributeError, TypeError, ValueError) as exc:
        raise CommandError(f'unusable measurement or reference: {exc}') from None
    if not (math.isfinite(theta_hat) and math.isfinite(omega_hat)):
        raise CommandError(f'measurement must be finite, got theta_m={theta_hat}, omega_m={omega_hat}')
    if not (math.isfinite(theta_ref) and math.isfinite(omega_ref) and math.isfinite(u_ff)):
        raise CommandError(f'reference must be finite, got theta_m={theta_ref}, omega_m={omega_ref}, u_ff={u_ff}')
    return theta_ref - theta_hat, omega_ref - omega_hat, u_ff, omega_hat


class FeedbackLinearisingPD:
    """PD on the motor angle and speed errors through the inverse driver map (24), (35), (19).

    Parameters
    ----------
    params : BarrierParams
        Nominal model (k_t, V̂).
    k_p : float
        Position gain, V/rad (motor side), finite and ≥ 0.
    k_d : float
        Speed gain, V s/rad, finite and ≥ 0.
    bias_correction : bool
        If True, invert the real driver rather than (14): request u − c(e) from (19), where c(e) is
        the bias of (14) (``driver.driver_bias``). Not in the paper; off for paper-faithful runs.
    where : str
        Prefix of the field names in error messages.

    Raises
    ------
    ConfigError
        For a negative or non-finite gain, or a non-boolean ``bias_correction``.

    Notes
    -----
    u = u_ff + k_p e_θ + k_d e_ω (24), (35) with e = x* − x; positive gains are the stabilising sign
    (the −u_fb of (31); (32) as printed has the other sign). (δ, u_s) = fl_inverse(u, k_t ω̂_m) (19), which
    also saturates u to the range the
    driver can deliver at the measured back-EMF.
    """

    def __init__(self, params, k_p, k_d, bias_correction=False, *, where='controller'):
        self.params = params
        self.k_p = cv.number(k_p, f'{where}.k_p', lo=0.0, unit='V/rad')
        self.k_d = cv.number(k_d, f'{where}.k_d', lo=0.0, unit='V s/rad')
        self.bias_correction = cv.flag(bias_correction, f'{where}.bias_correction')
        self._k_t = params.k_t
        self._V_hat = params.V_hat

    def update(self, t, measurement, ref):
        """Command for the period starting at t.

        Parameters
        ----------
        t : float
            Period start time, s.
        measurement : BarrierMeasurement
            Sensed θ̂_m (rad) and ω̂_m (rad/s) at t.
        ref : ReferenceSample or BarrierReference
            Reference at t (a BarrierReference is sampled at t).

        Returns
        -------
        BarrierCommand

        Raises
        ------
        CommandError
            If the measurement or the reference is not finite.
        """
        e_theta, e_omega, u_ff, omega_hat = _tracking_errors(t, measurement, ref)
        u_fb = self.k_p * e_theta + self.k_d * e_omega
        u = u_ff + u_fb
        e_meas = self._k_t * omega_hat
        if self.bias_correction:
            e_c = min(max(e_meas, 0.0), driver.E_CLAMP * self._V_hat)
            bias = driver.driver_bias(e_c, self._V_hat)
            delta, u_s = driver.fl_inverse(u - bias, e_meas, self._V_hat)
            u_s += bias
        else:
            delta, u_s = driver.fl_inverse(u, e_meas, self._V_hat)
        return BarrierCommand(float(min(max(delta, 0.0), 1.0)), u, float(u_s), u_ff, u_fb, e_theta, e_omega)


class ProductionPD:
    """Model-free PD acting directly on the duty cycle: the "production" baseline (Sec. VII).

    Parameters
    ----------
    k_pb : float
        Position gain, 1/rad (motor side), finite and ≥ 0.
    k_db : float
        Speed gain, s/rad, finite and ≥ 0.
    where : str
        Prefix of the field names in error messages.

    Raises
    ------
    ConfigError
        For a negative or non-finite gain.

    Notes
    -----
    δ = clip(k_pb e_θ + k_db e_ω, 0, 1) on the same reference and sensing as the proposed controller,
    with no feed-forward and no feedback linearisation. The frozen baseline is (0.16, 0.02), the result of
    the package's tuning protocol (docs/evaluation.md).
    """

    def __init__(self, k_pb, k_db, *, where='controller'):
        self.k_pb = cv.number(k_pb, f'{where}.k_pb', lo=0.0, unit='1/rad')
        self.k_db = cv.number(k_db, f'{where}.k_db', lo=0.0, unit='s/rad')

    def update(self, t, measurement, ref):
        """Command for the period starting at t (arguments as :meth:`FeedbackLinearisingPD.update`).

        Raises
        ------
        CommandError
            If the measurement or the reference is not finite.
        """
        e_theta, e_omega, _, _ = _tracking_errors(t, measurement, ref)
        delta = min(max(self.k_pb * e_theta + self.k_db * e_omega, 0.0), 1.0)
        return BarrierCommand(delta, 0.0, 0.0, 0.0, 0.0, e_theta, e_omega)


def make_controller(params, spec, where='controller'):
    """Build a controller from a mapping.

    Parameters
    ----------
    params : BarrierParams
        Nominal model used by the feedback-linearising controller.
    spec : dict
        ``{'kind': 'fl_pd', 'k_p': …, 'k_d': …, 'bias_correction': False}`` (``bias_correction``
        optional, default False) or ``{'kind': 'production_pd', 'k_pb': …, 'k_db': …}``.
    where : str
        Prefix of the field names in error messages.

    Returns
    -------
    FeedbackLinearisingPD or ProductionPD

    Raises
    ------
    ConfigError
        For a non-mapping, an unknown kind, a missing or unknown key, or a bad gain.
    """
    if not isinstance(spec, dict):
        raise ConfigError(where, f'must be a mapping, got {type(spec).__name__}')
    if 'kind' not in spec:
        raise ConfigError(f'{where}.kind', f'is required but missing (one of {", ".join(CONTROLLER_KINDS)})')
    kind = cv.choice(spec['kind'], f'{where}.kind', CONTROLLER_KINDS)
    if kind == 'fl_pd':
        cv.section(spec, where, required=('kind', 'k_p', 'k_d'), optional=('bias_correction',))
        return FeedbackLinearisingPD(params, spec['k_p'], spec['k_d'], spec.get('bias_correction', False),
                                     where=where)
    cv.section(spec, where, required=('kind', 'k_pb', 'k_db'))
    return ProductionPD(spec['k_pb'], spec['k_db'], where=where)
