"""Scenarios with named cases (one closed-loop run per case), shared by the systems' own scenario schemas."""
from robust_control_ros.errors import ConfigError

__all__ = ['NamedCases', 'load_named_scenario', 'time_window']


class NamedCases:
    """Mixin for a scenario dataclass with a ``cases`` tuple of objects that have a ``name``."""

    def case(self, name=None):
        """The case called ``name`` (default: the first); ConfigError naming the known cases otherwise."""
        if name is None:
            return self.cases[0]
        for c in self.cases:
            if c.name == name:
                return c
        raise ConfigError('case', f'must be one of {", ".join(c.name for c in self.cases)}; got {name!r}')


def load_named_scenario(name, from_mapping):
    """Read ``config/scenarios/<name>.yaml`` (or a path) with a system's ``from_mapping(raw, where, path)``.

    The scenario's ``name`` must equal the file name, so that a scenario is always found under its name.

    Raises
    ------
    ConfigError
        For a missing file, one that is not YAML text or whose top level is not a mapping, a name that does
        not match the file, or any schema error.
    """
    from pathlib import Path

    from robust_control_ros import config_values as cv
    from robust_control_ros.resources import config_path
    path = Path(name)
    if path.suffix not in ('.yaml', '.yml'):
        path = config_path('scenarios', f'{name}.yaml')
    raw = cv.read_yaml_mapping(path, 'scenario')
    scenario = from_mapping(raw, where=path.stem, path=path)
    if scenario.name != path.stem:
        raise ConfigError(f'{path.stem}.name', f'must equal the file name {path.stem!r}, got {scenario.name!r}')
    return scenario


def time_window(value, field):
    """A criterion's ``window: [t_start, t_end]`` (s, t_end > t_start ≥ 0) as a tuple of floats."""
    from robust_control_ros import config_values as cv
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(field, f'must be [t_start, t_end] in s, got {value!r}')
    window = (cv.number(value[0], f'{field}[0]', lo=0.0, unit='s'), cv.number(value[1], f'{field}[1]', lo=0.0, unit='s'))
    if window[1] <= window[0]:
        raise ConfigError(field, f'must have t_end > t_start, got {value!r}')
    return window
