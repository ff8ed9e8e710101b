"""PMSM parameters (chapter Sec. 2.2.1, 2.2.2), the state-space coefficients k1…k10 of chapter eq. (32), parameter
mismatch (Sec. 2.2.1) and the named controller gain presets (chapter (47)–(58) and re-tuned sets).

The numbers live in ``config/pmsm/params.yaml`` and ``config/pmsm/gains.yaml``; this module says what
each one means, in which unit, which range is accepted, and how the coefficients follow from them.
"""
import math
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

__all__ = ['PARAMETER_RANGES', 'RELATIVE_CHANGE_RANGE', 'SCHEME_ORDERS', 'MotorParams', 'k_coeffs', 'perturbed',
           'load_motor_params', 'default_motor_params', 'GainPreset', 'gain_preset_from_mapping', 'gain_preset_names',
           'load_gain_preset']

#: Accepted range of every motor parameter: ``name -> (lo, hi, unit, lo_open)``.
#: Generous physical limits (a servo motor of a few watts up to a large drive); they catch unit slips
#: (mH typed as H, g·cm² as kg·m²), not design choices. ``B`` may be zero (frictionless variant).
PARAMETER_RANGES = {
    'P': (1, 50, 'pole pairs', False),
    'R': (0.0, 100.0, 'Ohm', True),
    'Ld': (0.0, 10.0, 'H', True),
    'Lq': (0.0, 10.0, 'H', True),
    'B': (0.0, 100.0, 'N m s/rad', False),
    'psi_f': (0.0, 10.0, 'Wb', True),
    'J': (0.0, 100.0, 'kg m^2', True),
}

#: Accepted relative parameter change of :func:`perturbed`: p_true = p_nom (1 + δ), δ in [-0.9, 10].
RELATIVE_CHANGE_RANGE = (-0.9, 10.0)

#: Closed-loop orders (r1 on s1 = i_d − i_dref, r2 on s2 = θ − θ_ref) of each scheme (chapter (34)–(37), (51)).
SCHEME_ORDERS = {'A': (1, 3), 'B': (2, 4)}


@dataclass(frozen=True)
class MotorParams:
    """Electrical and mechanical parameters of the dq model (chapter eqs. (25)–(28)).

    Attributes
    ----------
    P : int
        Pole pairs; electrical speed ω_e = P Ω, θ_e = P θ (the chapter's text after (28) has them inverted).
    R : float
        Stator resistance, Ω.
    Ld, Lq : float
        d- and q-axis inductances, H.
    B : float
        Viscous friction, N·m·s/rad.
    psi_f : float
        Permanent-magnet flux linkage ψ_f, Wb (torque constant K_t = P ψ_f, N·m/A).
    J : float
        Rotor plus load inertia, kg·m².

    Notes
    -----
    Direct construction checks every range of :data:`PARAMETER_RANGES`; :meth:`from_mapping` is the
    way in from a file and also evaluates arithmetic strings.
    """

    P: int
    R: float
    Ld: float
    Lq: float
    B: float
    psi_f: float
    J: float

    def __post_init__(self):
        for name, value in _checked_values(asdict(self), 'MotorParams').items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_mapping(cls, mapping, where='params'):
        """Build a parameter set from a mapping such as a parsed YAML file.

        Parameters
        ----------
        mapping : dict
            Every field of :class:`MotorParams` exactly once (numbers or arithmetic strings).
        where : str
            Prefix of field names in error messages, e.g. ``'plant.motor'``.

        Returns
        -------
        MotorParams

        Raises
        ------
        ConfigError
            Naming ``f'{where}.{name}'`` for a missing or unknown key, a non-number, a non-finite value,
            or a value outside :data:`PARAMETER_RANGES`.
        """
        cv.section(mapping, where, required=[f.name for f in fields(cls)])
        return cls(**_checked_values(mapping, where))

    def to_mapping(self):
        """Plain ``{name: number}`` that :meth:`from_mapping` turns back into ``self``."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @property
    def K_t(self):
        """Torque constant K_t = P ψ_f of the non-salient part of eq. (27), N·m/A."""
        return self.P * self.psi_f

    @property
    def i_d_singular(self):
        """d-current at which the decoupling matrix of eq. (40) is singular, −ψ_f/(L_d − L_q), A.

        ``-inf`` for a non-salient motor (L_d = L_q), which is never singular.
        """
        if self.Ld == self.Lq:
            return -math.inf
        return -self.psi_f / (self.Ld - self.Lq)


def _checked_values(mapping, where):
    """Each field parsed and range-checked; ``P`` as int."""
    return cv.checked_table(mapping, PARAMETER_RANGES, where, integers=('P',))


def k_coeffs(p):
    """State-space coefficients of chapter eq. (32), in the chapter's numbering.

    Parameters
    ----------
    p : MotorParams

    Returns
    -------
    numpy.ndarray, shape (11,)
        ``k[1] … k[10]``; ``k[0]`` is NaN so that an off-by-one index fails loudly instead of silently.
        k1 = P(L_d − L_q)/J, k2 = Pψ_f/J, k3 = −B/J, k4 = −R/L_d, k5 = P L_q/L_d, k6 = 1/L_d,
        k7 = −Pψ_f/L_q, k8 = −P L_d/L_q, k9 = −R/L_q, k10 = 1/L_q (units: k1 1/(A·s²)·… as needed so that
        eq. (33) is in rad/s² and A/s).

    Notes
    -----
    Keeping the chapter's numbering lets every formula of (35)–(54) (A1, A2, B, A1', A2') be held against the
    chapter line by line. With J = 0.0037 the values are 19.135, 276.49, −0.91892, −122.22, 0.37778,
    37.037, −300.88, −23.824, −970.59, 294.12.
    """
    k = np.empty(11)
    k[0] = math.nan
    k[1] = p.P * (p.Ld - p.Lq) / p.J
    k[2] = p.P * p.psi_f / p.J
    k[3] = -p.B / p.J
    k[4] = -p.R / p.Ld
    k[5] = p.P * p.Lq / p.Ld
    k[6] = 1.0 / p.Ld
    k[7] = -p.P * p.psi_f / p.Lq
    k[8] = -p.P * p.Ld / p.Lq
    k[9] = -p.R / p.Lq
    k[10] = 1.0 / p.Lq
    return k


def perturbed(p, dR=0.0, dLd=0.0, dLq=0.0, dB=0.0):
    """Parameters of a "true" plant that differs from the nominal model by relative changes (chapter Sec. 2.2.1).

    Parameters
    ----------
    p : MotorParams
        Nominal parameters (used by controller, differentiators, observer and estimator).
    dR, dLd, dLq, dB : float
        Relative changes δ of R, L_d, L_q and B: p_true = p_nom (1 + δ); the chapter's box is
        |δR| ≤ 0.5, |δL_d|, |δL_q| ≤ 0.25, |δB| ≤ 0.2. Accepted range :data:`RELATIVE_CHANGE_RANGE`.

    Returns
    -------
    MotorParams

    Raises
    ------
    ConfigError
        Naming ``dR``, ``dLd``, ``dLq`` or ``dB`` when outside :data:`RELATIVE_CHANGE_RANGE`.

    Notes
    -----
    ψ_f, J and P are not treated as uncertain in the chapter, so they cannot be changed here.
    """
    lo, hi = RELATIVE_CHANGE_RANGE
    d = {name: cv.number(value, name, lo=lo, hi=hi)
         for name, value in (('dR', dR), ('dLd', dLd), ('dLq', dLq), ('dB', dB))}
    return replace(p, R=p.R * (1.0 + d['dR']), Ld=p.Ld * (1.0 + d['dLd']),
                   Lq=p.Lq * (1.0 + d['dLq']), B=p.B * (1.0 + d['dB']))


def load_motor_params(path, variant=None, where=None):
    """Read a motor parameter file shaped like ``config/pmsm/params.yaml``.

    Parameters
    ----------
    path : str or pathlib.Path
    variant : str, optional
        Name of an entry of the file's ``variants:`` section whose keys override ``motor:``.
    where : str, optional
        Prefix of field names in error messages; defaults to the file name.

    Returns
    -------
    MotorParams

    Raises
    ------
    ConfigError
        For a missing file, invalid YAML, a missing ``motor:`` section, an unknown variant or any error
        of :meth:`MotorParams.from_mapping`.
    """
    path = Path(path)
    where = path.name if where is None else where
    raw = cv.read_yaml_file(path, where)
    cv.section(raw, where, required=('motor',), optional=('variants',))
    motor = dict(cv.section(raw['motor'], f'{where}.motor', optional=PARAMETER_RANGES))
    if variant is not None:
        variants = raw.get('variants') or {}
        cv.section(variants, f'{where}.variants', optional=variants.keys())
        if variant not in variants:
            raise ConfigError('variant', f'must be one of {", ".join(sorted(variants)) or "(none)"}; '
                                         f'got {variant!r}')
        overrides = cv.section(variants[variant], f'{where}.variants.{variant}', optional=PARAMETER_RANGES)
        motor.update(overrides)
        return MotorParams.from_mapping(motor, where=f'{where}.variants.{variant}')
    return MotorParams.from_mapping(motor, where=f'{where}.motor')


def default_motor_params(variant=None):
    """The chapter's simulation motor (Sec. 2.2.2, J = 0.0037 kg·m²), read from ``config/pmsm/params.yaml``.

    Parameters
    ----------
    variant : {None, 'J_small', 'equal_inductances'}
        ``'J_small'``: the chapter's Sec. 2.2.1 inertia J = 0.00037 kg·m²; ``'equal_inductances'``:
        L_q = L_d = 0.027 H (the printed L_q equals B's value).
    """
    return load_motor_params(config_path('pmsm', 'params.yaml'), variant=variant, where='params')


# ---------------------------------------------------------------------------------------------- gains
@dataclass(frozen=True)
class GainPreset:
    """One named set of controller and differentiator gains (chapter (47)–(58); re-tuned sets).

    Attributes
    ----------
    name, scheme, description : str
        Preset name, ``'A'`` (scheme A, eqs. (34)–(50)) or ``'B'`` (dynamic extension, eqs. (51)–(58)).
    alpha1_total, lam_c1 : float
        Total relay gain (A/s for r1 = 1, A/s² for r1 = 2) and time-scaling factor of the i_d channel.
    alpha2_total, lam_c2 : float
        Total relay gain (rad/s^r2) and time-scaling factor of the position channel;
        ``alpha2_total = alpha_base · lam_c2**r2`` (total gain of the time-scaled law).
    diff_s2_lambdas : tuple of float
        λ0 … λn of the differentiator on s2 (n = r2 − 1).
    diff_s1_lambdas : tuple of float or None
        λ0, λ1 of the differentiator on s1 (scheme B only, n = 1).
    estimator_lambdas : tuple of float or None
        λ0 … λ2 of the torque estimator's differentiator, eq. (65) (scheme A presets).
    """

    name: str
    scheme: str
    description: str
    alpha1_total: float
    lam_c1: float
    alpha2_total: float
    lam_c2: float
    diff_s2_lambdas: tuple
    diff_s1_lambdas: tuple = None
    estimator_lambdas: tuple = None

    @property
    def r1(self):
        """Sliding order of the i_d channel."""
        return SCHEME_ORDERS[self.scheme][0]

    @property
    def r2(self):
        """Sliding order of the position channel."""
        return SCHEME_ORDERS[self.scheme][1]

    @property
    def alpha1_base(self):
        """Base gain of the i_d channel, alpha1_total / lam_c1**r1."""
        return self.alpha1_total / self.lam_c1 ** self.r1

    @property
    def alpha2_base(self):
        """Base gain of the position channel, alpha2_total / lam_c2**r2 (3300 and 50 for the chapter laws)."""
        return self.alpha2_total / self.lam_c2 ** self.r2


def _lambdas(value, field, count):
    if not isinstance(value, (list, tuple)) or len(value) != count:
        raise ConfigError(field, f'must be a list of {count} positive gains, got {value!r}')
    return tuple(cv.number(v, f'{field}[{i}]', lo=0.0, lo_open=True) for i, v in enumerate(value))


def gain_preset_from_mapping(name, mapping, where='presets'):
    """Check and build one :class:`GainPreset` from its YAML mapping.

    Raises
    ------
    ConfigError
        For unknown/missing keys, a non-positive gain, a λ list whose length does not match the
        differentiator order of the scheme, or scheme-B-only keys in a scheme-A preset.
    """
    field = f'{where}.{name}'
    cv.section(mapping, field, required=('scheme', 'alpha1_total', 'lam_c1', 'alpha2_total', 'lam_c2',
                                         'diff_s2_lambdas'),
               optional=('description', 'diff_s1_lambdas', 'estimator_lambdas'))
    scheme = cv.choice(mapping['scheme'], f'{field}.scheme', tuple(SCHEME_ORDERS))
    r1, r2 = SCHEME_ORDERS[scheme]
    if scheme == 'B' and 'diff_s1_lambdas' not in mapping:
        raise ConfigError(f'{field}.diff_s1_lambdas', 'is required for scheme B (differentiator (56) on s1)')
    if scheme == 'A' and 'diff_s1_lambdas' in mapping:
        raise ConfigError(f'{field}.diff_s1_lambdas', 'is only used by scheme B (scheme A measures i_d)')
    positive = dict(lo=0.0, lo_open=True)
    return GainPreset(
        name=name, scheme=scheme, description=str(mapping.get('description', '')),
        alpha1_total=cv.number(mapping['alpha1_total'], f'{field}.alpha1_total', **positive),
        lam_c1=cv.number(mapping['lam_c1'], f'{field}.lam_c1', **positive),
        alpha2_total=cv.number(mapping['alpha2_total'], f'{field}.alpha2_total', **positive),
        lam_c2=cv.number(mapping['lam_c2'], f'{field}.lam_c2', **positive),
        diff_s2_lambdas=_lambdas(mapping['diff_s2_lambdas'], f'{field}.diff_s2_lambdas', r2),
        diff_s1_lambdas=(_lambdas(mapping['diff_s1_lambdas'], f'{field}.diff_s1_lambdas', r1)
                         if 'diff_s1_lambdas' in mapping else None),
        estimator_lambdas=(_lambdas(mapping['estimator_lambdas'], f'{field}.estimator_lambdas', 3)
                           if 'estimator_lambdas' in mapping else None),
    )


def _gain_file(path):
    path = config_path('pmsm', 'gains.yaml') if path is None else Path(path)
    raw = cv.read_yaml_file(path, path.name, section='presets')
    return cv.section(raw, 'presets', optional=raw.keys() if isinstance(raw, dict) else ())


def gain_preset_names(path=None):
    """Names of the presets in ``config/pmsm/gains.yaml`` (or ``path``), in file order."""
    return list(_gain_file(path))


def load_gain_preset(name, path=None):
    """One named gain preset (``config/pmsm/gains.yaml``).

    Parameters
    ----------
    name : str
        ``'scheme_a_chapter'`` (S1–S3, S5), ``'scheme_a_robust'`` (S4), ``'scheme_b_recommended'`` (S6)
        or ``'scheme_b_chapter'`` (S6c), or any other preset of the file.
    path : str or pathlib.Path, optional
        Preset file; default ``config/pmsm/gains.yaml``.

    Returns
    -------
    GainPreset

    Raises
    ------
    ConfigError
        Naming ``preset`` for an unknown name, or the offending field of the preset.
    """
    presets = _gain_file(path)
    if name not in presets:
        raise ConfigError('preset', f'must be one of {", ".join(presets)}; got {name!r}')
    return gain_preset_from_mapping(name, presets[name])
