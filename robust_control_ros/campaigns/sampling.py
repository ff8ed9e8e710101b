"""Distributions of perturbed parameters and the draws of one sample, deterministic from (seed, index).

Each parameter of each sample has its own generator, ``numpy.random.default_rng([seed, index, crc32(path)])``:
sample ``i`` is the same whatever N, the chunking, the worker or the order in which samples run, and adding a
parameter to a campaign leaves the draws of the others unchanged.
"""
import math
import zlib
from dataclasses import dataclass

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError

__all__ = ['DISTRIBUTIONS', 'Distribution', 'distribution_from_mapping', 'grid_point', 'draw_sample']

#: Distribution kind -> (required keys, optional keys).
DISTRIBUTIONS = {
    'uniform': (('low', 'high'), ('scale',)),
    'normal': (('mean', 'std'), ('low', 'high', 'scale')),
    'loguniform': (('low', 'high'), ('scale',)),
    'integer': (('low', 'high'), ()),
}
#: Draws of a bounded normal before giving up (a bound far in the tail is refused when the file is read).
_MAX_REJECTIONS = 1000


@dataclass(frozen=True)
class Distribution:
    """One perturbed parameter.

    Attributes
    ----------
    kind : str
        ``uniform`` on [low, high], ``normal`` (mean, std, optionally truncated to [low, high] by rejection),
        ``loguniform`` (log-uniform on [low, high], 0 < low) or ``integer`` (uniform on low..high inclusive).
    low, high, mean, std : float
    scale : bool
        The draw multiplies the scenario's nominal value at the path instead of replacing it.
    """

    kind: str
    low: float = None
    high: float = None
    mean: float = None
    std: float = None
    scale: bool = False

    def draw(self, rng):
        """One value from ``rng`` (a ``numpy.random.Generator``)."""
        if self.kind == 'uniform':
            return float(rng.uniform(self.low, self.high))
        if self.kind == 'loguniform':
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        if self.kind == 'integer':
            return int(rng.integers(int(self.low), int(self.high), endpoint=True))
        lo = -math.inf if self.low is None else self.low
        hi = math.inf if self.high is None else self.high
        for _ in range(_MAX_REJECTIONS):
            x = float(rng.normal(self.mean, self.std))
            if lo <= x <= hi:
                return x
        return float(min(max(self.mean, lo), hi))

    def typical(self):
        """A value inside the support (checked against the scenario schema when the campaign is read)."""
        if self.kind == 'normal':
            lo = -math.inf if self.low is None else self.low
            hi = math.inf if self.high is None else self.high
            return float(min(max(self.mean, lo), hi))
        if self.kind == 'integer':
            return int(self.low)
        return float(self.low if self.kind == 'uniform' else math.sqrt(self.low * self.high))


def distribution_from_mapping(raw, where):
    """A :class:`Distribution` from ``{dist: uniform, low: 0.8, high: 1.2}``; ConfigError naming the field."""
    if not isinstance(raw, dict):
        raise ConfigError(where, f'must be a mapping such as {{dist: uniform, low: 0.8, high: 1.2}}, got {raw!r}')
    kind = cv.choice(raw.get('dist'), f'{where}.dist', tuple(DISTRIBUTIONS))
    required, optional = DISTRIBUTIONS[kind]
    cv.section(raw, where, required=('dist',) + required, optional=optional)
    values = {k: cv.number(raw[k], f'{where}.{k}') for k in ('low', 'high', 'mean', 'std') if k in raw}
    scale = cv.flag(raw.get('scale', False), f'{where}.scale')
    if 'low' in values and 'high' in values and not values['high'] > values['low']:
        raise ConfigError(f'{where}.high', f'must be greater than low ({values["low"]:g}), got {values["high"]:g}')
    if kind == 'loguniform' and values['low'] <= 0.0:
        raise ConfigError(f'{where}.low', f'must be > 0 for a loguniform distribution, got {values["low"]:g}')
    if kind == 'integer':
        for k in ('low', 'high'):
            if values[k] != int(values[k]):
                raise ConfigError(f'{where}.{k}', f'must be an integer, got {values[k]:g}')
    if kind == 'normal':
        if values['std'] <= 0.0:
            raise ConfigError(f'{where}.std', f'must be > 0, got {values["std"]:g}')
        lo, hi = values.get('low', -math.inf), values.get('high', math.inf)
        if not lo < hi:
            raise ConfigError(f'{where}.high', f'must be greater than low ({lo:g}), got {hi:g}')
        # refuse a window that a rejection sampler would almost never hit (below about 1e-3 of the mass)
        cdf = [0.5 * (1.0 + math.erf((x - values['mean']) / (values['std'] * math.sqrt(2.0)))) for x in (lo, hi)]
        if cdf[1] - cdf[0] < 1e-3:
            raise ConfigError(where, f'the bounds [{lo:g}, {hi:g}] hold almost none of normal({values["mean"]:g}, '
                                     f'{values["std"]:g})')
    return Distribution(kind, scale=scale, **values)


def grid_point(grid, index):
    """Values of the grid at flat ``index`` (last path fastest): ``{path: value}``; ``{}`` for no grid."""
    point = {}
    for path, values in reversed(list(grid.items())):
        index, k = divmod(index, len(values))
        point[path] = values[k]
    return dict(reversed(list(point.items())))


def draw_sample(parameters, seed, index):
    """Draws of sample ``index``: ``{path: value}`` in the order of ``parameters`` (path -> Distribution)."""
    out = {}
    for path, dist in parameters.items():
        rng = np.random.default_rng([int(seed), int(index), zlib.crc32(path.encode())])
        out[path] = dist.draw(rng)
    return out
