"""Exception types shared by the core and the nodes.

Every error names the offending field so that a user can find it in the YAML file
or on the command line without reading a traceback.
"""

__all__ = ['ConfigError', 'CommandError']


class ConfigError(ValueError):
    """A configuration value (scenario, parameter file, node parameter) is invalid.

    Parameters
    ----------
    field : str
        Dotted path of the offending entry, e.g. ``'plant.params.R_a'``.
    message : str
        What is wrong and what would be accepted, e.g. ``'must be in [0.01, 10] Ohm, got -1'``.
    """

    def __init__(self, field, message):
        self.field = field
        self.reason = message
        super().__init__(f'{field}: {message}')


class CommandError(ValueError):
    """An actuator command or measurement vector is unusable (NaN, Inf, wrong length, out of range)."""
