"""Controller settings of the RA-PKM (chapter Secs. 3 and 4): mode, gains per law, torque limit, mode blending,
estimator, read from ``config/ra_pkm/controller.yaml`` and optionally overridden (by a scenario or a node parameter).
"""
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.ra_pkm.dynamics import PAIRS
from robust_control_ros.ra_pkm.laws import MODES
from robust_control_ros.resources import config_path

__all__ = ['GAIN_SETS', 'MODE_GAINS', 'AF_FORMS', 'PINV_METHODS', 'ControllerConfig', 'controller_config_from_mapping',
           'default_controller_mapping', 'load_controller_config']

#: Gain sets: which modes use them and the units of (k_p, k_d).
GAIN_SETS = {
    'pd': ('N m/rad', 'N m s/rad'),            # pd and pd_af (chapter (12))
    'apd': ('N m/rad', 'N m s/rad'),           # chapter (28), K̃ on the actuated coordinates
    'ctc': ('1/s^2', '1/s'),                   # chapter (32), acceleration-level gains
    'ctc_minimal': ('1/s^2', '1/s'),           # chapter (20), on q_2 (the pair's entries are used)
}
#: Gain set of each mode.
MODE_GAINS = {'pd': 'pd', 'pd_af': 'pd', 'apd': 'apd', 'ctc': 'ctc', 'ctc_minimal': 'ctc_minimal'}
AF_FORMS = ('force', 'command')
PINV_METHODS = ('explicit', 'svd')
_KEYS = ('mode', 'Ts', 'torque_limit', 'switch_time', 'prestress', 'af_form', 'pinv', 'minimal_pair', 'gains',
         'estimator')
_ESTIMATOR_KEYS = ('iterations', 'tolerance', 'max_residual', 'min_limb_sine')


@dataclass(frozen=True, eq=False)
class ControllerConfig:
    """Checked controller settings.

    Attributes
    ----------
    mode : str
        Initial mode, one of :data:`~robust_control_ros.ra_pkm.laws.MODES`.
    Ts : float
        Sample period, s (1 ms by default).
    torque_limit : float
        |c_i| ≤ torque_limit, always enforced, N·m.
    switch_time : float
        Duration over which a mode switch fades the torque difference out, s (0: hard switch).
    prestress : float
        Desired prestress μ added as μ η̂(q̂) by the antagonism-free modes, N·m (0 in the scenarios).
    af_form : str
        ``'force'`` (c = R c_PD) or ``'command'`` (position/velocity commands (17)–(18), corrected).
    pinv : str
        ``'explicit'`` ((27), max-det pair) or ``'svd'`` (rank-2 truncated SVD).
    minimal_pair : int
        Index into :data:`~robust_control_ros.ra_pkm.dynamics.PAIRS` of q_2 for ``ctc_minimal``.
    gains : dict
        ``set -> (k_p (3), k_d (3))`` for the sets of :data:`GAIN_SETS`.
    iterations, tolerance : int, float
        Gauss–Newton steps per sample and early-stop |Δx| (m) of the configuration estimate (``estimation.py``).
    max_residual : float
        Largest |wrap(q_a^IK(x̂) − q̃_a)| (rad) accepted as a reconcilable measurement; above it (a working-mode
        flip, an encoder fault) the update refuses.
    min_limb_sine : float
        Smallest |sin q^{i+3}| accepted at q̂ and q^d (near a stretched/folded limb the EE maps blow up).
    """

    mode: str
    Ts: float
    torque_limit: float
    switch_time: float
    prestress: float
    af_form: str
    pinv: str
    minimal_pair: int
    gains: dict
    iterations: int
    tolerance: float
    max_residual: float
    min_limb_sine: float

    def gains_of(self, mode):
        """(k_p, k_d) arrays (3) of ``mode``."""
        return self.gains[MODE_GAINS[mode]]


def _gain_vector(value, field, unit):
    if isinstance(value, (list, tuple)):
        if len(value) != 3:
            raise ConfigError(field, f'must be one positive number or a list of three, got {value!r}')
        out = [cv.number(v, f'{field}[{i}]', lo=0.0, lo_open=True, hi=1e7, unit=unit) for i, v in enumerate(value)]
    else:
        out = [cv.number(value, field, lo=0.0, lo_open=True, hi=1e7, unit=unit)] * 3
    return np.array(out)


def controller_config_from_mapping(mapping, where='controller'):
    """Check a complete ``controller:`` mapping and return a :class:`ControllerConfig`.

    Raises
    ------
    ConfigError
        Naming ``f'{where}.<key>'`` for a missing, unknown or out-of-range entry.
    """
    cv.section(mapping, where, required=_KEYS)
    gains_raw = cv.section(mapping['gains'], f'{where}.gains', required=tuple(GAIN_SETS))
    gains = {}
    for name in GAIN_SETS:
        g = cv.section(gains_raw[name], f'{where}.gains.{name}', required=('k_p', 'k_d'))
        unit_p, unit_d = GAIN_SETS[name]
        gains[name] = (_gain_vector(g['k_p'], f'{where}.gains.{name}.k_p', unit_p),
                       _gain_vector(g['k_d'], f'{where}.gains.{name}.k_d', unit_d))
    est = cv.section(mapping['estimator'], f'{where}.estimator', required=_ESTIMATOR_KEYS)
    pair = mapping['minimal_pair']
    pairs_1based = [[i + 1, j + 1] for i, j in PAIRS]
    if pair not in pairs_1based:
        raise ConfigError(f'{where}.minimal_pair', f'must be one of {pairs_1based} (1-based actuators), got {pair!r}')
    return ControllerConfig(
        mode=cv.choice(mapping['mode'], f'{where}.mode', MODES),
        Ts=cv.number(mapping['Ts'], f'{where}.Ts', lo=1e-5, hi=0.1, unit='s'),
        torque_limit=cv.number(mapping['torque_limit'], f'{where}.torque_limit', lo=0.0, lo_open=True, hi=1e6,
                               unit='N m'),
        switch_time=cv.number(mapping['switch_time'], f'{where}.switch_time', lo=0.0, hi=10.0, unit='s'),
        prestress=cv.number(mapping['prestress'], f'{where}.prestress', lo=-100.0, hi=100.0, unit='N m'),
        af_form=cv.choice(mapping['af_form'], f'{where}.af_form', AF_FORMS),
        pinv=cv.choice(mapping['pinv'], f'{where}.pinv', PINV_METHODS),
        minimal_pair=pairs_1based.index(pair),
        gains=gains,
        iterations=cv.integer(est['iterations'], f'{where}.estimator.iterations', lo=1, hi=100),
        tolerance=cv.number(est['tolerance'], f'{where}.estimator.tolerance', lo=0.0, hi=1e-3, unit='m'),
        max_residual=cv.number(est['max_residual'], f'{where}.estimator.max_residual', lo=0.0, lo_open=True,
                               hi=1.0, unit='rad'),
        min_limb_sine=cv.number(est['min_limb_sine'], f'{where}.estimator.min_limb_sine', lo=0.0, hi=0.9),
    )


def default_controller_mapping(path=None):
    """The ``controller:`` section of ``config/ra_pkm/controller.yaml`` (or ``path``) as a plain mapping."""
    path = config_path('ra_pkm', 'controller.yaml') if path is None else Path(path)
    return cv.read_yaml_file(path, path.name, section='controller')


def load_controller_config(overrides=None, path=None):
    """The default settings of ``config/ra_pkm/controller.yaml``, updated by ``overrides`` (a partial mapping).

    Raises
    ------
    ConfigError
        Naming the offending field (``controller.<key>``).
    """
    base = default_controller_mapping(path)
    if overrides:
        cv.section(overrides, 'controller', optional=_KEYS)
    return controller_config_from_mapping(cv.merged(base, overrides), 'controller')
