"""Scenarios with named cases (one closed-loop run per case), shared by the systems' own scenario schemas."""
from robust_control_ros.errors import ConfigError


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
