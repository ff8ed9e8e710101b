"""Mechanism and motor parameters of the 3-RRR RA-PKM (prototype of the chapter, Sec. 3.3, completed by the package's
choices), read from ``config/ra_pkm/params.yaml``.

One :class:`MechanismParams` instance describes the controller's model, another (possibly with moved base
joints: a geometric imperfection) the simulated plant. The kernels take the parameters as one
float64 vector (:meth:`MechanismParams.vector`) whose layout is given by the ``P_*`` indices below.
"""
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

__all__ = ['P_BASE', 'P_L1', 'P_L2', 'P_M1', 'P_M2', 'P_LC1', 'P_LC2', 'P_I1', 'P_I2', 'P_ME', 'P_JM', 'P_SIGMA',
           'P_VISC', 'P_COUL', 'P_COUL_V', 'P_GX', 'P_GY', 'N_PARAMS', 'SCALAR_RANGES', 'TRIPLE_RANGES', 'MOTOR_RANGES',
           'MechanismParams', 'MotorConstants', 'load_mechanism_params', 'load_motor_constants']

# ------------------------------------------------------------------ layout of the kernel parameter vector
#: B_i = (p[P_BASE + 2 i], p[P_BASE + 2 i + 1]), i = 0, 1, 2 (m)
P_BASE = 0
P_L1 = 6
P_L2 = 7
P_M1 = 8
P_M2 = 9
P_LC1 = 10
P_LC2 = 11
P_I1 = 12
P_I2 = 13
P_ME = 14
P_JM = 15
#: working mode σ_i = ±1 of limb i at p[P_SIGMA + i]
P_SIGMA = 16
#: viscous friction b_i at p[P_VISC + i], N·m·s/rad
P_VISC = 19
#: Coulomb friction level at p[P_COUL + i], N·m
P_COUL = 22
P_COUL_V = 25
P_GX = 26
P_GY = 27
N_PARAMS = 28

#: Accepted range of every scalar mechanism parameter: ``name -> (lo, hi, unit, lo_open)``. Physical limits
#: that catch unit slips (mm typed as m, g as kg), not design choices.
SCALAR_RANGES = {
    'base_side': (0.0, 10.0, 'm', True),
    'l1': (0.0, 10.0, 'm', True),
    'l2': (0.0, 10.0, 'm', True),
    'm1': (0.0, 100.0, 'kg', False),
    'm2': (0.0, 100.0, 'kg', False),
    'lc1': (0.0, 10.0, 'm', False),
    'lc2': (0.0, 10.0, 'm', False),
    'I1': (0.0, 10.0, 'kg m^2', False),
    'I2': (0.0, 10.0, 'kg m^2', False),
    'm_E': (0.0, 100.0, 'kg', False),
    'J_m': (0.0, 1.0, 'kg m^2', False),
    'coulomb_velocity': (0.0, 100.0, 'rad/s', True),
}
#: Three-entry lists: ``name -> (lo, hi, unit)``.
TRIPLE_RANGES = {
    'base_angles': (-10.0, 10.0, 'rad'),
    'viscous': (0.0, 100.0, 'N m s/rad'),
    'coulomb': (0.0, 100.0, 'N m'),
}
MOTOR_RANGES = {
    'R_a': (0.0, 100.0, 'Ohm', True),
    'k_t': (0.0, 10.0, 'N m/A', True),
}
_MECHANISM_KEYS = tuple(SCALAR_RANGES) + tuple(TRIPLE_RANGES) + ('working_mode', 'gravity')


@dataclass(frozen=True)
class MechanismParams:
    """Geometry and inertia of the mechanism (chapter Sec. 2.1, Figs. 1–2, and Sec. 3.3; the tree-system model (2)).

    Attributes
    ----------
    base : tuple of three (x, y)
        Base joint positions B_1, B_2, B_3 in the base frame, m.
    l1, l2 : float
        Proximal and distal link lengths, m.
    m1, m2 : float
        Link masses, kg.
    lc1, lc2 : float
        Distance of each link's centre of mass from its proximal joint, m.
    I1, I2 : float
        Link inertias about their centres of mass, kg·m².
    m_E : float
        Point mass at the end-effector, attached to the tip of limb 2, kg.
    J_m : float
        Rotor inertia added to every base joint (direct drive), kg·m².
    working_mode : tuple of three int
        Elbow branch σ_i = ±1: q^{i+3} = σ_i arccos(·) (the package's default: +1 for every limb).
    viscous, coulomb : tuple of three float
        Viscous (N·m·s/rad) and Coulomb (N·m) friction on the actuated joints (0: frictionless, the default).
    coulomb_velocity : float
        Velocity scale v_c of the smooth Coulomb law f_c tanh(q̇/v_c), rad/s.
    gravity : (float, float)
        In-plane gravitational acceleration, m/s² (0: gravity normal to the plane, the default).
    """

    base: tuple
    l1: float
    l2: float
    m1: float
    m2: float
    lc1: float
    lc2: float
    I1: float
    I2: float
    m_E: float = 0.0
    J_m: float = 0.0
    working_mode: tuple = (1, 1, 1)
    viscous: tuple = (0.0, 0.0, 0.0)
    coulomb: tuple = (0.0, 0.0, 0.0)
    coulomb_velocity: float = 0.05
    gravity: tuple = (0.0, 0.0)

    def __post_init__(self):
        base = np.asarray(self.base, dtype=float)
        if base.shape != (3, 2) or not np.all(np.isfinite(base)):
            raise ConfigError('base', f'must be three finite (x, y) positions in m, got {self.base!r}')
        object.__setattr__(self, 'base', tuple(tuple(float(v) for v in row) for row in base))
        for name, (lo, hi, unit, lo_open) in SCALAR_RANGES.items():
            if name != 'base_side':
                object.__setattr__(self, name, cv.number(getattr(self, name), name, lo=lo, hi=hi, unit=unit,
                                                         lo_open=lo_open))
        for name in ('viscous', 'coulomb'):
            lo, hi, unit = TRIPLE_RANGES[name]
            object.__setattr__(self, name, _triple(getattr(self, name), name, lo, hi, unit))
        mode = self.working_mode
        if (not isinstance(mode, (list, tuple)) or len(mode) != 3
                or any(isinstance(s, bool) or s not in (1, -1) for s in mode)):
            raise ConfigError('working_mode', f'must be three entries +1 or -1, got {mode!r}')
        object.__setattr__(self, 'working_mode', tuple(int(s) for s in mode))
        g = self.gravity
        if not isinstance(g, (list, tuple)) or len(g) != 2:
            raise ConfigError('gravity', f'must be [g_x, g_y] in m/s^2, got {g!r}')
        object.__setattr__(self, 'gravity', tuple(cv.number(v, f'gravity[{i}]', lo=-100.0, hi=100.0, unit='m/s^2')
                                                  for i, v in enumerate(g)))

    @classmethod
    def from_mapping(cls, mapping, where='mechanism'):
        """Build the parameters from a mapping such as the ``mechanism:`` section of the YAML file.

        The base joints come from ``base_side`` L_B and ``base_angles``: B_i = (L_B/√3) e(angle_i), the
        vertices of an equilateral triangle centred at the origin (the package's placement; the chapter gives only the
        side, 400 mm, Sec. 3.3).

        Raises
        ------
        ConfigError
            Naming ``f'{where}.{name}'`` for a missing, unknown, non-numeric or out-of-range entry.
        """
        required = ('base_side', 'base_angles', 'l1', 'l2', 'm1', 'm2', 'lc1', 'lc2', 'I1', 'I2')
        cv.section(mapping, where, required=required,
                   optional=tuple(k for k in _MECHANISM_KEYS if k not in required))
        values = {}
        for name, (lo, hi, unit, lo_open) in SCALAR_RANGES.items():
            if name in mapping:
                values[name] = cv.number(mapping[name], f'{where}.{name}', lo=lo, hi=hi, unit=unit, lo_open=lo_open)
        for name, (lo, hi, unit) in TRIPLE_RANGES.items():
            if name in mapping:
                values[name] = _triple(mapping[name], f'{where}.{name}', lo, hi, unit)
        radius = values.pop('base_side') / math.sqrt(3.0)
        angles = values.pop('base_angles')
        values['base'] = tuple((radius * math.cos(a), radius * math.sin(a)) for a in angles)
        if 'working_mode' in mapping:
            mode = mapping['working_mode']
            if (not isinstance(mode, list) or len(mode) != 3
                    or any(isinstance(s, bool) or s not in (1, -1) for s in mode)):
                raise ConfigError(f'{where}.working_mode', f'must be three entries +1 or -1, got {mode!r}')
            values['working_mode'] = tuple(mode)
        if 'gravity' in mapping:
            g = mapping['gravity']
            if not isinstance(g, list) or len(g) != 2:
                raise ConfigError(f'{where}.gravity', f'must be [g_x, g_y] in m/s^2, got {g!r}')
            values['gravity'] = tuple(cv.number(v, f'{where}.gravity[{i}]', lo=-100.0, hi=100.0, unit='m/s^2')
                                      for i, v in enumerate(g))
        return cls(**values)

    def vector(self):
        """The parameters as the float64 vector the kernels read (layout: the module's ``P_*`` indices)."""
        p = np.zeros(N_PARAMS)
        p[P_BASE:P_BASE + 6] = np.ravel(self.base)
        p[P_L1], p[P_L2], p[P_M1], p[P_M2] = self.l1, self.l2, self.m1, self.m2
        p[P_LC1], p[P_LC2], p[P_I1], p[P_I2] = self.lc1, self.lc2, self.I1, self.I2
        p[P_ME], p[P_JM] = self.m_E, self.J_m
        p[P_SIGMA:P_SIGMA + 3] = self.working_mode
        p[P_VISC:P_VISC + 3] = self.viscous
        p[P_COUL:P_COUL + 3] = self.coulomb
        p[P_COUL_V] = self.coulomb_velocity
        p[P_GX], p[P_GY] = self.gravity
        return p

    def with_base_offsets(self, offsets):
        """The same mechanism with its base joints moved by ``offsets`` (three (dx, dy), m; geometric imperfection,
        scenario S10).

        Raises
        ------
        ConfigError
            Naming ``base_offsets`` unless it is three finite (dx, dy) pairs of at most 0.1 m.
        """
        d = np.asarray(offsets, dtype=float)
        if d.shape != (3, 2) or not np.all(np.isfinite(d)) or np.max(np.abs(d)) > 0.1:
            raise ConfigError('base_offsets', f'must be three finite (dx, dy) pairs within ±0.1 m, got {offsets!r}')
        return replace(self, base=tuple(map(tuple, np.asarray(self.base) + d)))


@dataclass(frozen=True)
class MotorConstants:
    """Motor constants of the energy proxy (the package's copper-loss estimate of the chapter's Table 1 energies):
    armature resistance R_a (Ω), torque constant k_t (N·m/A)."""

    R_a: float
    k_t: float

    def __post_init__(self):
        for name, (lo, hi, unit, lo_open) in MOTOR_RANGES.items():
            object.__setattr__(self, name, cv.number(getattr(self, name), name, lo=lo, hi=hi, unit=unit,
                                                     lo_open=lo_open))


def _triple(value, field, lo, hi, unit):
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ConfigError(field, f'must be a list of three numbers ({unit}), got {value!r}')
    return tuple(cv.number(v, f'{field}[{i}]', lo=lo, hi=hi, unit=unit) for i, v in enumerate(value))


def _read(path):
    path = config_path('ra_pkm', 'params.yaml') if path is None else Path(path)
    raw = cv.read_yaml_file(path, path.name)
    cv.section(raw, path.name, required=('mechanism', 'motor'), optional=('variants',))
    return raw, path.name


def load_mechanism_params(path=None, variant=None, overrides=None):
    """The mechanism of ``config/ra_pkm/params.yaml``, optionally changed.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        Parameter file; default ``config/ra_pkm/params.yaml``.
    variant : str, optional
        Name of an entry of the file's ``variants:`` section whose keys override ``mechanism:``
        (``'rotor_inertia'``: J_m of the RE30; ``'segment_mass_0134'``: the alternative reading of the chapter's
        "weight of one arm (134 g)" as one segment).
    overrides : dict, optional
        Further ``mechanism:`` keys, applied last (e.g. from a scenario).

    Returns
    -------
    MechanismParams

    Raises
    ------
    ConfigError
        Naming the offending field.
    """
    raw, where = _read(path)
    mapping = dict(cv.section(raw['mechanism'], f'{where}.mechanism', optional=_MECHANISM_KEYS))
    if variant is not None:
        variants = raw.get('variants') or {}
        if variant not in variants:
            raise ConfigError('variant', f'must be one of {", ".join(sorted(variants)) or "(none)"}; got {variant!r}')
        mapping.update(cv.section(variants[variant], f'{where}.variants.{variant}', optional=_MECHANISM_KEYS))
        where = f'{where}.variants.{variant}'
    if overrides:
        mapping.update(cv.section(overrides, 'mechanism', optional=_MECHANISM_KEYS))
        where = 'mechanism'
    return MechanismParams.from_mapping(mapping, where=where if overrides or variant else f'{where}.mechanism')


def load_motor_constants(path=None):
    """R_a and k_t of the energy proxy (the package's values for the chapter's Maxon RE30 motors) from the ``motor:``
    section."""
    raw, where = _read(path)
    m = cv.section(raw['motor'], f'{where}.motor', required=tuple(MOTOR_RANGES))
    return MotorConstants(**cv.checked_table(m, MOTOR_RANGES, f'{where}.motor'))
