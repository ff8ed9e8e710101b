"""Physical parameters of the boom barrier (the package's parameter set) and the quantities derived from them.

The numbers themselves live in ``config/barrier/params.yaml``; this module only says what each one
means, in which unit, which range is physically acceptable, and how the derived quantities follow
((4)-(8)).  Every accepted range is listed in :data:`PARAMETER_RANGES`.
"""
import math
from dataclasses import asdict, dataclass, fields, replace
from functools import cached_property
from pathlib import Path


from robust_control_ros import config_values as cv
from robust_control_ros.barrier import mechanism
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

__all__ = ['PARAMETER_RANGES', 'BarrierParams', 'load_barrier_params', 'default_barrier_params']

#: Accepted range of every parameter: ``name -> (lo, hi, unit, lo_open, hi_open)``.
#: The bounds are generous physical limits (a small 24 V gear-motor up to an industrial drive);
#: they catch unit slips (mH typed as H, degrees typed as radians), not design choices.
PARAMETER_RANGES = {
    'V_ac': (0.0, 1000.0, 'V rms', True, False),
    'f_mains': (1.0, 1000.0, 'Hz', False, False),
    'V_D': (0.0, 5.0, 'V', False, False),
    'n_br': (0, 4, '', False, False),
    'i_aM': (0.0, 1000.0, 'A', True, False),
    'R_a': (0.0, 100.0, 'Ohm', True, False),
    'L_a': (0.0, 1.0, 'H', True, False),
    'k_t': (0.0, 10.0, 'N m/A', True, False),
    'N_g': (0.0, 1.0, '(bar rad per motor rad)', True, False),
    'eta': (0.0, 1.0, '', True, False),
    'J_mg': (0.0, 10.0, 'kg m^2', True, False),
    'b_mg': (0.0, 10.0, 'N m s/rad', False, False),
    'tau_c': (0.0, 100.0, 'N m', False, False),
    'l_a': (0.0, 20.0, 'm', True, False),
    'm_a': (0.0, 1000.0, 'kg', True, False),
    'k_s': (0.0, 1.0e7, 'N/m', True, False),
    'l_s0': (0.0, 10.0, 'm', True, False),
    'l_l': (0.0, 10.0, 'm', True, False),
    'd': (0.0, 10.0, 'm', True, False),
    'phi': (-2.0 * math.pi, 2.0 * math.pi, 'rad', False, False),
    'beta': (-2.0 * math.pi, 2.0 * math.pi, 'rad', False, False),
    'b_s': (0.0, 1.0e6, 'N s/m', False, False),
    'g': (0.0, 100.0, 'm/s^2', True, False),
    'theta_e': (0.0, 0.5 * math.pi, 'rad', True, True),
    'theta_f': (0.0, 0.5 * math.pi, 'rad', True, False),
    'omega_eps': (0.0, 1.0e4, 'rad/s', True, False),
    'rho': (0.0, 1.0e5, 'rad/s', True, False),
}


@dataclass(frozen=True)
class BarrierParams:
    """Parameter set of the barrier model (paper Table I; the values are the package's, the paper hides them).

    All values in SI units; motor-side quantities unless the name says bar.

    Attributes
    ----------
    V_ac : float
        Transformer secondary voltage, V rms.
    f_mains : float
        Mains frequency, Hz. One PWM (and control) period is one half-wave, T = 1/(2 f_mains).
    V_D : float
        Diode forward drop (flyback and bridge diodes), V.
    n_br : int
        Number of conducting bridge diodes subtracted from the rectified voltage (0 = paper, 2 = real).
    i_aM : float
        Maximum period-mean driver current, A.
    R_a, L_a : float
        Armature resistance (Ohm) and inductance (H), eq. (1).
    k_t : float
        Torque / back-EMF constant, N m/A = V s/rad, eq. (2)-(3).
    N_g : float
        Gear ratio, bar rad per motor rad (< 1), eq. (5).
    eta : float
        Gear efficiency, eq. (6)-(8).
    J_mg, b_mg, tau_c : float
        Gear-motor inertia (kg m^2), viscous friction (N m s/rad) and Coulomb friction (N m), motor side.
    l_a, m_a : float
        Bar length (m) and mass (kg); the bar is an ideal rod, J_a = m_a l_a^2 / 3.
    k_s, l_s0, l_l, d, phi, beta, b_s : float
        Spring stiffness (N/m), free strut length (m), lever (m), hinge-anchor distance (m), lever angle
        on the bar (rad), anchor direction (rad) and strut damper (N s/m), Sec. III-B.
    g : float
        Gravity, m/s^2.
    theta_e : float
        Bar angle at which the spring balances gravity, rad; fixes the pre-compression ``s0``.
    theta_f : float
        Open (target) bar angle, rad.
    omega_eps : float
        Speed scale of the smooth Coulomb model tanh(omega/omega_eps) used by model-based design, rad/s.
    rho : float
        Disk radius of the LMI pole region (package choice), rad/s.

    Notes
    -----
    Direct construction checks every range of :data:`PARAMETER_RANGES`; :meth:`from_mapping` is the
    way in from a file and also evaluates arithmetic strings.
    """

    V_ac: float
    f_mains: float
    V_D: float
    n_br: int
    i_aM: float
    R_a: float
    L_a: float
    k_t: float
    N_g: float
    eta: float
    J_mg: float
    b_mg: float
    tau_c: float
    l_a: float
    m_a: float
    k_s: float
    l_s0: float
    l_l: float
    d: float
    phi: float
    beta: float
    b_s: float
    g: float
    theta_e: float
    theta_f: float
    omega_eps: float
    rho: float

    def __post_init__(self):
        checked = _checked_values(asdict(self), 'BarrierParams')
        for name, value in checked.items():
            object.__setattr__(self, name, value)
        _check_geometry(self, 'BarrierParams')

    # ----------------------------------------------------------------- derived quantities
    @property
    def V_hat(self):
        """Peak of the rectified mains voltage, V̂ = √2 V_ac, V."""
        return math.sqrt(2.0) * self.V_ac

    @property
    def T(self):
        """PWM / control period, one mains half-wave, T = 1/(2 f_mains), s."""
        return 1.0 / (2.0 * self.f_mains)

    @property
    def J_a(self):
        """Bar inertia about the hinge, J_a = m_a l_a² / 3 (4a), kg m²."""
        return self.m_a * self.l_a ** 2 / 3.0

    @property
    def J_tot(self):
        """Motor-side total inertia, J_tot = J_mg + J_a N_g²/η (7), kg m²."""
        return self.J_mg + self.J_a * self.N_g ** 2 / self.eta

    @property
    def G(self):
        """Gravity torque of the horizontal bar, G = ½ g m_a l_a, N m."""
        return 0.5 * self.g * self.m_a * self.l_a

    @cached_property
    def s0(self):
        """Spring pre-compression that balances gravity at θ_e, m.

        Notes
        -----
        From τ_r(θ_e) = 0 with (4b, corrected): s0 = −G cos θ_e / (k_s h(θ_e)) − l_s0 + l_s(θ_e).
        """
        l_s, h = mechanism.strut_geometry(self, self.theta_e)
        return float(-self.G * math.cos(self.theta_e) / (self.k_s * h) - self.l_s0 + l_s)

    @property
    def b_bar(self):
        """Nominal motor-side damping b_tot(θ_e) used by the linear design ((34) is constant), N m s/rad."""
        return float(mechanism.total_damping(self, self.theta_e))

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_mapping(cls, mapping, where='params'):
        """Build a parameter set from a mapping such as a parsed YAML file.

        Parameters
        ----------
        mapping : dict
            Every field of :class:`BarrierParams` exactly once. Values are numbers or arithmetic
            strings (``"1/300"``, ``"pi/2"``, ``"sqrt(2)*24"``) evaluated without ``eval``.
        where : str
            Prefix of the field names in error messages, e.g. ``'plant.params'``.

        Returns
        -------
        BarrierParams

        Raises
        ------
        ConfigError
            Naming ``f'{where}.{name}'`` for a missing or unknown key, a value that is not a number or
            an accepted expression, a non-finite value, or one outside :data:`PARAMETER_RANGES`; or
            naming the geometry when the strut degenerates (zero length or no moment arm at θ_e).
        """
        names = [f.name for f in fields(cls)]
        cv.section(mapping, where, required=names)
        values = _checked_values(mapping, where)
        probe = _GeometryProbe(values)
        _check_geometry(probe, where)
        return cls(**values)

    def to_mapping(self):
        """Plain ``{name: float}`` (``n_br`` as int) that :meth:`from_mapping` turns back into ``self``."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def with_mismatch(self, J_scale=1.0, fr_scale=1.0):
        """Parameters of a plant that differs from the nominal model (J_scale, fr_scale).

        Parameters
        ----------
        J_scale : float
            Multiplies both inertias J_a and J_mg, in [0.1, 10].
        fr_scale : float
            Multiplies the friction terms b_mg, b_s and τ_c, in [0, 10].

        Returns
        -------
        BarrierParams

        Raises
        ------
        ConfigError
            Naming ``J_scale`` or ``fr_scale`` when out of range.

        Notes
        -----
        J_a is derived from m_a, so J_a is scaled through m_a. The mismatch is one of inertia only:
        to keep the bar's weight m_a g (hence the gravity torque G, the balance pre-compression s0 and
        the static load at the stops) unchanged, g is divided by the same factor. Scaling the mass
        alone would also move the load torque τ_r by up to 12 N m, i.e. a different mechanism.
        """
        J_scale = cv.number(J_scale, 'J_scale', lo=0.1, hi=10.0)
        fr_scale = cv.number(fr_scale, 'fr_scale', lo=0.0, hi=10.0)
        if J_scale == 1.0 and fr_scale == 1.0:
            return self
        return replace(self, m_a=self.m_a * J_scale, g=self.g / J_scale, J_mg=self.J_mg * J_scale,
                       b_mg=self.b_mg * fr_scale, b_s=self.b_s * fr_scale, tau_c=self.tau_c * fr_scale)


class _GeometryProbe:
    """Attribute view of checked values, enough for :func:`mechanism.strut_geometry`."""

    def __init__(self, values):
        self.__dict__.update(values)


def _checked_values(mapping, where):
    """Each field parsed and range-checked; ``n_br`` as int."""
    return cv.checked_table(mapping, PARAMETER_RANGES, where, integers=('n_br',))


def _check_geometry(p, where):
    """Refuse a strut that passes through the lever pivot or has no moment arm at the balance angle."""
    theta = [0.5 * math.pi * j / 90.0 for j in range(91)]
    l_s = [mechanism.strut_geometry(p, th)[0] for th in theta]
    if min(l_s) <= 1e-6:
        raise ConfigError(f'{where}.d', f'strut length must stay > 0 on [0, pi/2] (d, l_l, beta - phi give '
                                        f'min {min(l_s):.3g} m)')
    _, h_e = mechanism.strut_geometry(p, p.theta_e)
    if abs(h_e) < 1e-9:
        raise ConfigError(f'{where}.beta', 'the strut has no moment arm at theta_e, so no pre-compression can '
                                           'balance gravity there (choose beta - phi away from 0 and pi)')


def load_barrier_params(path, where=None):
    """Read a parameter file (a flat YAML mapping, see ``config/barrier/params.yaml``).

    Parameters
    ----------
    path : str or pathlib.Path
    where : str, optional
        Prefix of field names in error messages; defaults to the file name.

    Returns
    -------
    BarrierParams

    Raises
    ------
    ConfigError
        For a missing file, invalid YAML, or any error of :meth:`BarrierParams.from_mapping`.
    """
    path = Path(path)
    where = path.name if where is None else where
    return BarrierParams.from_mapping(cv.read_yaml_file(path, where), where=where)


def default_barrier_params():
    """The PROPOSED parameter set of the package, read from ``config/barrier/params.yaml``."""
    return load_barrier_params(config_path('barrier', 'params.yaml'), where='params')
