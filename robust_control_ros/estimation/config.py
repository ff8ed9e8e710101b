"""Estimator settings: defaults from ``config/estimation/estimator.yaml``, checked overrides, derived values.

The settings are the package's own (per-plugin input delay, p0 of S1, PMSM excitation and coupling gate,
zero-current rule, instrument lag).  Every key a plant model accepts is
listed in the defaults file; an override with any other key is refused, naming the field, so a typo in a
scenario or a node parameter cannot be silently ignored.
"""
import math
from dataclasses import dataclass
from functools import lru_cache

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

__all__ = ['PLANT_MODELS', 'ONLINE_ESTIMATORS', 'OFFLINE_ESTIMATORS', 'PMSM_METHODS', 'default_settings',
           'EstimatorConfig', 'estimator_config', 'flux_gain']

#: The estimation problems (``dc_motor_inservice`` is the experimental extension).
PLANT_MODELS = ('dc_locked_rotor', 'dc_mechanical', 'dc_motor_inservice', 'pmsm_dq')
ONLINE_ESTIMATORS = ('rls', 'riv')
OFFLINE_ESTIMATORS = ('ls', 'iv', 'oe')
PMSM_METHODS = ('decoupling_iv', 'mercorelli_faithful')

#: Checks of every setting: dotted name -> (kind, options).  kind 'number' takes lo/hi/unit/lo_open;
#: ``nullable`` allows null.  Keys not listed here are mappings (sections) or free lists.
_CHECKS = {
    'sample_time': ('number', dict(lo=1e-7, hi=10.0, unit='s', nullable=True)),
    'sample_time_tolerance': ('number', dict(lo=0.0, hi=0.5, lo_open=True)),
    'memory_time': ('number', dict(lo=0.0, hi=1e6, unit='s', lo_open=True, nullable=True)),
    'p0': ('number', dict(lo=0.0, hi=1e9, lo_open=True)),
    'trace_max': ('number', dict(lo=0.0, hi=1e12, lo_open=True)),
    'warmup_time': ('number', dict(lo=0.0, hi=1e4, unit='s')),
    'outlier_sigma': ('number', dict(lo=0.0, hi=1e3, lo_open=True, nullable=True)),
    'status_period': ('number', dict(lo=0.0, hi=10.0, unit='s', lo_open=True)),
    'high_rejection_rate': ('number', dict(lo=0.0, hi=1.0)),
    'pe.window': ('number', dict(lo=0.0, hi=1e3, unit='s', lo_open=True)),
    'pe.min_eig': ('number', dict(lo=0.0, hi=1.0)),
    'pe.max_cond': ('number', dict(lo=1.0, hi=1e12)),
    'pe.max_rel_std_R': ('number', dict(lo=0.0, hi=1e3, lo_open=True)),
    'convergence.window': ('number', dict(lo=0.0, hi=1e3, unit='s', lo_open=True)),
    'convergence.rel_change': ('number', dict(lo=0.0, hi=1.0, lo_open=True)),
    'convergence.rel_std': ('number', dict(lo=0.0, hi=10.0, lo_open=True)),
    'noise.current': ('number', dict(lo=0.0, hi=1e4, unit='A', nullable=True)),
    'noise.voltage': ('number', dict(lo=0.0, hi=1e4, unit='V', nullable=True)),
    'noise.speed': ('number', dict(lo=0.0, hi=1e5, unit='rad/s', nullable=True)),
    'offline.estimator': ('choice', dict(choices=OFFLINE_ESTIMATORS, nullable=True)),
    'offline.delay_margin': ('number', dict(lo=0.0, hi=1.0)),
    'input_delay_samples': ('integer', dict(lo=0, hi=10)),
    'estimator': ('choice', dict(choices=ONLINE_ESTIMATORS)),
    'scale.current': ('number', dict(lo=0.0, hi=1e6, unit='A', lo_open=True)),
    'scale.voltage': ('number', dict(lo=0.0, hi=1e6, unit='V', lo_open=True)),
    'scale.speed': ('number', dict(lo=0.0, hi=1e6, unit='rad/s', lo_open=True)),
    'scale.coupling': ('number', dict(lo=0.0, hi=1e12, unit='A rad/s', lo_open=True)),
    'initial.R0': ('number', dict(lo=0.0, hi=1e4, unit='Ohm', lo_open=True)),
    'initial.L0': ('number', dict(lo=0.0, hi=100.0, unit='H', lo_open=True)),
    'initial.Lq0': ('number', dict(lo=0.0, hi=100.0, unit='H', lo_open=True, nullable=True)),
    'initial.Phi0': ('number', dict(lo=0.0, hi=100.0, unit='Wb', lo_open=True)),
    'initial.b0': ('number', dict(lo=0.0, hi=100.0, unit='N m s/rad')),
    'initial.J0': ('number', dict(lo=0.0, hi=100.0, unit='kg m^2', lo_open=True)),
    'initial.k_t0': ('number', dict(lo=0.0, hi=100.0, unit='N m/A', lo_open=True)),
    'known.k_t': ('number', dict(lo=0.0, hi=100.0, unit='N m/A', lo_open=True, nullable=True)),
    'known.k_t_std': ('number', dict(lo=0.0, hi=100.0, unit='N m/A')),
    'known.R_a': ('number', dict(lo=0.0, hi=1e4, unit='Ohm', lo_open=True, nullable=True)),
    'known.R_a_std': ('number', dict(lo=0.0, hi=1e4, unit='Ohm')),
    'known.pole_pairs': ('integer', dict(lo=1, hi=200)),
    'limits.u_sat': ('number', dict(lo=0.0, hi=1e5, unit='V', lo_open=True, nullable=True)),
    'limits.i_clip': ('number', dict(lo=0.0, hi=1e5, unit='A', lo_open=True, nullable=True)),
    'limits.i_min': ('number', dict(lo=0.0, hi=1e5, unit='A', nullable=True)),
    'limits.u_start': ('number', dict(lo=0.0, hi=1e5, unit='V', nullable=True)),
    'limits.omega_lock': ('number', dict(lo=0.0, hi=1e5, unit='rad/s', nullable=True)),
    'limits.omega_stick': ('number', dict(lo=0.0, hi=1e5, unit='rad/s')),
    'voltage_source': ('choice', dict(choices=('measured', 'commanded'))),
    'min_transitions': ('integer', dict(lo=0, hi=1000)),
    'coulomb': ('flag', {}),
    'iv_iterations': ('integer', dict(lo=1, hi=50)),
    'b_share_min': ('number', dict(lo=0.0, hi=1.0)),
    'pmsm.method': ('choice', dict(choices=PMSM_METHODS)),
    'pmsm.isotropic': ('flag', {}),
    'pmsm.isotropy_tol': ('number', dict(lo=0.0, hi=10.0, lo_open=True)),
    'pmsm.els': ('flag', {}),
    'pmsm.recover': ('choice', dict(choices=('zoh', 'ie'))),
    'pmsm.iv_lag': ('integer', dict(lo=2, hi=10)),
    'pmsm.coupling_kc': ('number', dict(lo=0.0, hi=1e4)),
    'flux.k_app': ('number', dict(lo=0.0, hi=1e3, unit='H', lo_open=True, nullable=True)),
    'flux.bandwidth_at_nominal_hz': ('number', dict(lo=0.0, hi=1e5, unit='Hz', lo_open=True)),
    'flux.omega_n': ('number', dict(lo=0.0, hi=1e6, unit='rad/s', lo_open=True, nullable=True)),
    'flux.omega_min_ratio': ('number', dict(lo=0.0, hi=10.0)),
    'flux.enable_after': ('number', dict(lo=0.0, hi=1e6, unit='s')),
}


@lru_cache(maxsize=1)
def _defaults_file():
    return cv.read_yaml_file(config_path('estimation', 'estimator.yaml'), 'estimator.yaml')


def default_settings(plant_model):
    """The defaults of ``plant_model`` as a nested mapping (common section merged with the model's)."""
    cv.choice(plant_model, 'plant_model', PLANT_MODELS)
    raw = _defaults_file()
    return cv.merged(raw['common'], raw[plant_model])


def _check_overrides(over, allowed, where):
    """Refuse keys that the defaults of the model do not have (typos, settings of another model)."""
    cv.section(over, where, optional=tuple(allowed))
    for key, value in over.items():
        if isinstance(allowed[key], dict):
            if value is None:
                raise ConfigError(f'{where}.{key}', 'must be a mapping, got null')
            _check_overrides(value, allowed[key], f'{where}.{key}')


def _checked(name, value, where):
    kind, options = _CHECKS[name]
    field = f'{where}.{name}'
    options = dict(options)
    nullable = options.pop('nullable', False)
    if value is None:
        if not nullable:
            raise ConfigError(field, 'must be set (null is not accepted)')
        return None
    if kind == 'number':
        return cv.number(value, field, **options)
    if kind == 'integer':
        return cv.integer(value, field, **options)
    if kind == 'choice':
        return cv.choice(value, field, options['choices'])
    return cv.flag(value, field)


@dataclass(frozen=True)
class EstimatorConfig:
    """Checked settings of one estimator instance.

    Attributes
    ----------
    plant_model : str
        One of :data:`PLANT_MODELS`.
    values : dict
        Every setting by dotted name (``'pe.window'``), defaults filled in.

    Notes
    -----
    ``config['pe.window']`` reads a setting.  The derived quantities below convert the time-based
    settings into samples (forgetting as a memory time, λ = 1 − T_s/T_mem).
    """

    plant_model: str
    values: dict

    def __getitem__(self, name):
        return self.values[name]

    def get(self, name, default=None):
        return self.values.get(name, default)

    @property
    def sample_time(self):
        """T_s, s; ConfigError if it was not given."""
        ts = self.values['sample_time']
        if ts is None:
            raise ConfigError('estimator.sample_time', 'is required (the sampling period of the data, s)')
        return ts

    @property
    def forgetting(self):
        """λ = 1 − T_s/T_mem, 1 for no forgetting."""
        t_mem = self.values['memory_time']
        return 1.0 if t_mem is None else max(0.0, 1.0 - self.sample_time / t_mem)

    def samples(self, name):
        """A time setting (``'pe.window'``, ``'warmup_time'``, …) as a whole number of samples ≥ 1."""
        return max(1, int(round(self.values[name] / self.sample_time)))

    def with_values(self, **changes):
        """A copy with dotted settings replaced (``with_values(**{'pe.window': 0.5})``), checked again."""
        flat = {k: v for k, v in dict(self.values, **changes).items() if k != 'bounds'}
        nested = _nest(flat)
        nested['bounds'] = {name: list(pair) for name, pair in changes.get('bounds', self.values['bounds']).items()}
        return estimator_config(self.plant_model, nested)


def _nest(flat):
    out = {}
    for name, value in flat.items():
        keys = name.split('.')
        target = out
        for key in keys[:-1]:
            target = target.setdefault(key, {})
        target[keys[-1]] = value
    return out


def estimator_config(plant_model, overrides=None, where='estimator'):
    """Settings of an estimator for ``plant_model``: the defaults file with ``overrides`` merged in.

    Parameters
    ----------
    plant_model : str
        One of :data:`PLANT_MODELS`.
    overrides : dict, optional
        Nested (``{'pe': {'window': 0.5}}``) or dotted (``{'pe.window': 0.5}``) settings.
    where : str
        Prefix of the field names in error messages.

    Returns
    -------
    EstimatorConfig

    Raises
    ------
    ConfigError
        Naming the field for an unknown key, a bad value, or inconsistent settings.
    """
    plant_model = cv.choice(plant_model, f'{where}.plant_model', PLANT_MODELS)
    defaults = default_settings(plant_model)
    over = overrides or {}
    if not isinstance(over, dict):
        raise ConfigError(where, f'must be a mapping, got {type(over).__name__}')
    if any('.' in str(k) for k in over):
        over = _nest({str(k): v for k, v in over.items()})
    over = dict(over)
    bounds = _bounds(over.pop('bounds', {}) or {}, f'{where}.bounds')
    _check_overrides(over, defaults, where)
    merged = cv.flatten(cv.merged(defaults, over))
    values = {'bounds': bounds}
    for name, value in merged.items():
        if name == 'offline.delay_scan':
            if not isinstance(value, (list, tuple)) or not value:
                raise ConfigError(f'{where}.{name}', f'must be a non-empty list of delays in samples, got {value!r}')
            values[name] = tuple(cv.integer(v, f'{where}.{name}[{i}]', lo=0, hi=10) for i, v in enumerate(value))
        else:
            values[name] = _checked(name, value, where)
    config = EstimatorConfig(plant_model, values)
    _check_consistency(config, where)
    return config


def _bounds(raw, where):
    """``bounds: {name: [min, max]}`` (null for an open side); names are checked by the estimator."""
    if not isinstance(raw, dict):
        raise ConfigError(where, f'must be a mapping name -> [min, max], got {raw!r}')
    out = {}
    for name, pair in raw.items():
        field = f'{where}.{name}'
        if not isinstance(pair, list) or len(pair) != 2:
            raise ConfigError(field, f'must be [min, max] (null for no limit), got {pair!r}')
        lo = None if pair[0] is None else cv.number(pair[0], f'{field}[0]')
        hi = None if pair[1] is None else cv.number(pair[1], f'{field}[1]')
        if lo is not None and hi is not None and hi <= lo:
            raise ConfigError(field, f'must have max > min, got {pair!r}')
        out[str(name)] = (lo, hi)
    return out


def _check_consistency(config, where):
    if config.values['sample_time'] is not None:
        ts = config.values['sample_time']
        for name in ('pe.window', 'convergence.window', 'status_period'):
            if config.values[name] < ts * (1.0 - 1e-9):
                raise ConfigError(f'{where}.{name}', f'must be at least one sample ({ts:g} s), got '
                                                     f'{config.values[name]:g}')
    if config.plant_model == 'pmsm_dq':
        k_app, omega_n = config.values['flux.k_app'], config.values['flux.omega_n']
        if k_app is None and omega_n is None:
            raise ConfigError(f'{where}.flux.omega_n', 'is required when flux.k_app is not given '
                                                       '(k_app = L q-axis omega_f / omega_n)')
    if config.plant_model == 'dc_mechanical' and config.values['known.k_t'] is None:
        raise ConfigError(f'{where}.known.k_t', 'is required: [BB] §IV-B takes k_t from the data sheet')
    if config.plant_model == 'dc_mechanical' and config.values['known.R_a'] is None:
        raise ConfigError(f'{where}.known.R_a', 'is required: R_a comes from the locked-rotor test ([BB] eq. (11))')


def flux_gain(config, L_q):
    """k_app of the flux observer, H: the setting, or L_q ω_f/ω_n from the bandwidth at nominal speed
    (observer (M-50c), the package's corrected [M] eq. (50))."""
    k_app = config['flux.k_app']
    if k_app is not None:
        return k_app
    return L_q * 2.0 * math.pi * config['flux.bandwidth_at_nominal_hz'] / config['flux.omega_n']
