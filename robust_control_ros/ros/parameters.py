"""Node parameters declared in one place, with type, unit and range, refused with a clear reason.

A node lists its parameters as :class:`ParameterSpec` entries and declares them all with
:class:`ParameterSet` (or :func:`declare_parameters`).  Each becomes an ordinary ROS 2 parameter
whose descriptor carries the description, unit and range (``ros2 param describe`` shows them);
an override from a parameter file or ``--ros-args -p`` that is of the wrong type, out of range or
not finite stops the node at construction with a :class:`~robust_control_ros.errors.ConfigError`
naming the parameter and the accepted range (``node_main`` turns it into exit status 2); a change
at run time (``ros2 param set``) that breaks the same rule is refused with that reason and the old
value kept.
"""
import array
import math
from dataclasses import dataclass
from typing import Any, Optional, Tuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult

from robust_control_ros.errors import ConfigError

__all__ = ['EDGE_REL_TOL', 'kind_of', 'ParameterSpec', 'parameter_overrides', 'ParameterSet', 'declare_parameters']

#: Relative tolerance at range edges, the same as rclpy's (``Node.PARAM_REL_TOL``), so a value
#: rclpy's descriptor check accepts is never refused here.
EDGE_REL_TOL = 1e-6
_INT64_MIN = -2 ** 63
_INT64_MAX = 2 ** 63 - 1

_TYPE_TEXT = {'bool': 'a boolean', 'int': 'an integer', 'float': 'a number', 'str': 'a string',
              'bool[]': 'a list of booleans', 'int[]': 'a list of integers',
              'float[]': 'a list of numbers', 'str[]': 'a list of strings'}


def kind_of(value):
    """Parameter kind of a Python value: 'bool', 'int', 'float', 'str' or one of those + '[]'."""
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'int'
    if isinstance(value, float):
        return 'float'
    if isinstance(value, str):
        return 'str'
    if isinstance(value, (list, tuple, array.array)):
        items = list(value)
        if not items:
            return '[]'
        if all(isinstance(v, bool) for v in items):
            return 'bool[]'
        if all(isinstance(v, int) and not isinstance(v, bool) for v in items):
            return 'int[]'
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            return 'float[]'
        if all(isinstance(v, str) for v in items):
            return 'str[]'
    return type(value).__name__


def _fmt(number):
    return f'{number:g}' if isinstance(number, float) else str(number)


@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter: name, default, meaning, unit and accepted values.

    Parameters
    ----------
    name : str
        Parameter name (dots allowed: ``'plant.R_a'``).
    default : bool, int, float, str or list of one of those
        Default value; its type is the parameter's type.  A float parameter also accepts
        integers (a YAML ``2`` for ``2.0``); a list must not be empty (its element type would be
        unknown).
    description : str
        What the parameter means and, where it helps, the equation or docs/ page it comes from.
    unit : str, optional
        Physical unit, e.g. ``'Ohm'``, ``'s'``, ``'rad/s'``.
    min, max : int or float, optional
        Inclusive bounds for numbers (element-wise for lists of numbers).
    choices : sequence, optional
        The only accepted values (strings or integers).
    read_only : bool, optional
        Settable only at start-up (parameter file, command line), refused at run time.

    Raises
    ------
    ConfigError
        If this specification is inconsistent (unsupported type, ``min > max``, default out of range).

    Notes
    -----
    Floats must be finite: no parameter of this project has a meaning for NaN or infinity, and
    a NaN slips through any ``<`` comparison into the controller.
    """

    name: str
    default: Any
    description: str
    unit: str = ''
    min: Optional[float] = None
    max: Optional[float] = None
    choices: Optional[Tuple[Any, ...]] = None
    read_only: bool = False

    def __post_init__(self):
        kind = kind_of(self.default)
        if kind not in _TYPE_TEXT:
            raise ConfigError(self.name, f'default {self.default!r} has an unsupported type {kind} '
                                         f'(use bool, int, float, str or a non-empty list of one)')
        if kind == 'float[]':
            object.__setattr__(self, 'default', [float(v) for v in self.default])
        elif kind.endswith('[]'):
            object.__setattr__(self, 'default', list(self.default))
        if self.choices is not None:
            object.__setattr__(self, 'choices', tuple(self.choices))
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ConfigError(self.name, f'min {self.min} > max {self.max}')
        reason = self.check(self.default)
        if reason is not None:
            raise ConfigError(self.name, f'default {reason}')

    @property
    def kind(self):
        """'bool', 'int', 'float', 'str', or one of those followed by '[]' for a list."""
        return kind_of(self.default)

    def accepted(self):
        """Text of the accepted values, e.g. ``'a finite number in [0.01, 10] Ohm'``."""
        kind = self.kind
        text = _TYPE_TEXT[kind]
        if kind.startswith('float'):
            text = text.replace('number', 'finite number')
        if self.choices is not None:
            return f"{text}, one of {', '.join(repr(c) for c in self.choices)}"
        if kind not in ('int', 'float', 'int[]', 'float[]'):
            return text
        each = ', each' if kind.endswith('[]') else ''
        unit = f' {self.unit}' if self.unit else ''
        if self.min is not None and self.max is not None:
            return f'{text}{each} in [{_fmt(self.min)}, {_fmt(self.max)}]{unit}'
        if self.min is not None:
            return f'{text}{each} >= {_fmt(self.min)}{unit}'
        if self.max is not None:
            return f'{text}{each} <= {_fmt(self.max)}{unit}'
        return f'{text} ({self.unit})' if self.unit else text

    def coerce(self, value):
        """Return ``value`` in the parameter's type where that loses nothing (int -> float)."""
        kind, got = self.kind, kind_of(value)
        if kind == 'float' and got == 'int':
            return float(value)
        if kind == 'float[]' and got in ('int[]', 'float[]'):
            return [float(v) for v in value]
        if kind.endswith('[]') and isinstance(value, (tuple, array.array)):
            return list(value)
        return value

    def check(self, value):
        """Return why ``value`` is refused (text without the parameter name), or None if accepted.

        Parameters
        ----------
        value : object
            Candidate value, before or after :meth:`coerce`.

        Returns
        -------
        str or None
        """
        kind = self.kind
        got = kind_of(value)
        compatible = (got == kind or (kind == 'float' and got == 'int')
                      or (kind == 'float[]' and got == 'int[]') or (kind.endswith('[]') and got == '[]'))
        if not compatible:
            return f'must be {self.accepted()}, got {value!r} ({_TYPE_TEXT.get(got, got)})'
        is_list = kind.endswith('[]')
        for i, item in enumerate(list(value) if is_list else [value]):
            numeric = isinstance(item, (int, float)) and not isinstance(item, bool)
            shown = _fmt(item) if numeric else repr(item)
            got_text = f'got entry {i} = {shown}' if is_list else f'got {shown}'
            if isinstance(item, float) and not math.isfinite(item):
                return f'must be {self.accepted()}, {got_text}'
            if self.choices is not None and item not in self.choices:
                return f'must be {self.accepted()}, {got_text}'
            if numeric:
                low_ok = self.min is None or item >= self.min or math.isclose(
                    item, self.min, rel_tol=EDGE_REL_TOL)
                high_ok = self.max is None or item <= self.max or math.isclose(
                    item, self.max, rel_tol=EDGE_REL_TOL)
                if not (low_ok and high_ok):
                    return f'must be {self.accepted()}, {got_text}'
        return None

    def descriptor(self):
        """The ``rcl_interfaces/ParameterDescriptor`` shown by ``ros2 param describe``."""
        unit = f' [{self.unit}]' if self.unit else ''
        desc = ParameterDescriptor(description=f'{self.description}{unit}',
                                   additional_constraints=self.accepted(),
                                   read_only=bool(self.read_only))
        if self.min is not None or self.max is not None:
            if self.kind == 'float':
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(self.min) if self.min is not None else -math.inf,
                    to_value=float(self.max) if self.max is not None else math.inf, step=0.0)]
            elif self.kind == 'int':
                desc.integer_range = [IntegerRange(
                    from_value=math.ceil(self.min) if self.min is not None else _INT64_MIN,
                    to_value=math.floor(self.max) if self.max is not None else _INT64_MAX, step=1)]
        return desc


def parameter_overrides(node):
    """The node's start-up overrides (params files, ``-p``) by name, or None if rclpy hides them.

    rclpy (Kilted) keeps them in the private ``Node._parameter_overrides`` and has no public accessor;
    this is the one place that reads it.
    """
    return getattr(node, '_parameter_overrides', None)


class ParameterSet:
    """Declare a node's parameters and keep their current, validated values.

    Parameters
    ----------
    node : rclpy.node.Node
        Node to declare the parameters on.
    specs : sequence of ParameterSpec
        The parameters; names must be unique and not yet declared.
    on_change : callable, optional
        ``on_change(name, value)`` after each accepted change at run time (not for the initial
        values).  Further listeners with :meth:`add_listener`.

    Raises
    ------
    ConfigError
        If an override (parameter file, ``--ros-args -p``) is of the wrong type, not finite, out
        of range or not among the choices; the message names the parameter and what is accepted.

    Notes
    -----
    Overrides are checked by :meth:`ParameterSpec.check` before the parameter is declared, so
    the error says what is accepted in the project's words (rclpy's own exceptions say neither),
    and an integer given for a float parameter is converted instead of refused.  rclpy keeps the
    overrides in ``Node._parameter_overrides`` and offers no public accessor in Kilted; if that
    attribute is absent the parameter is declared directly and rclpy's exception is translated.

    At run time three node callbacks apply the same rule: a pre-set callback converts integers
    for float parameters, rclpy's descriptor check applies the range (its reason names the
    parameter, Min and Max), and an on-set callback refuses non-finite numbers, choices and
    list entries out of range.  A refused change leaves the old value.
    """

    def __init__(self, node, specs, on_change=None):
        self._node = node
        self.specs = {}
        for spec in specs:
            if spec.name in self.specs:
                raise ConfigError(spec.name, 'declared twice in the same parameter list')
            self.specs[spec.name] = spec
        self._values = {}
        self._listeners = [on_change] if on_change is not None else []
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._accepted)
        for spec in self.specs.values():
            self._values[spec.name] = self._declare(spec)

    def _declare(self, spec):
        from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                                      ParameterAlreadyDeclaredException)
        overrides = parameter_overrides(self._node)
        try:
            if overrides is not None and spec.name in overrides:
                raw = overrides[spec.name].value
                reason = spec.check(raw)
                if reason is not None:
                    raise ConfigError(spec.name, reason)
                param = self._node.declare_parameter(spec.name, spec.coerce(raw), spec.descriptor(),
                                                     ignore_override=True)
            else:
                param = self._node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise ConfigError(spec.name, f'must be {spec.accepted()} ({exc})') from None
        except ParameterAlreadyDeclaredException:
            raise ConfigError(spec.name, 'declared twice on this node') from None
        return param.value

    def _pre_set(self, parameters):
        from rclpy.parameter import Parameter
        out = []
        for param in parameters:
            spec = self.specs.get(param.name)
            if spec is not None and spec.kind in ('float', 'float[]') and param.value is not None:
                value = spec.coerce(param.value)
                if value is not param.value:
                    param = Parameter(param.name, value=value)
            out.append(param)
        return out

    def _validate(self, parameters):
        for param in parameters:
            spec = self.specs.get(param.name)
            if spec is None:
                continue
            reason = spec.check(param.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=f'{param.name}: {reason}')
        return SetParametersResult(successful=True)

    def _accepted(self, parameters):
        for param in parameters:
            if param.name not in self.specs:
                continue
            initial = param.name not in self._values
            self._values[param.name] = param.value
            if not initial:
                for listener in self._listeners:
                    listener(param.name, param.value)

    def add_listener(self, callback):
        """Call ``callback(name, value)`` after every accepted run-time change."""
        self._listeners.append(callback)

    def __getitem__(self, name):
        return self._values[name]

    def __contains__(self, name):
        return name in self._values

    def get(self, name, default=None):
        """Current value of ``name`` (``default`` if it is not one of this set's parameters)."""
        return self._values.get(name, default)

    @property
    def values(self):
        """Current values, ``{name: value}`` (a copy)."""
        return dict(self._values)


def declare_parameters(node, specs):
    """Declare ``specs`` on ``node`` (see :class:`ParameterSet`) and return their values.

    Parameters
    ----------
    node : rclpy.node.Node
    specs : sequence of ParameterSpec

    Returns
    -------
    dict of str to value
        The effective values after overrides.

    Raises
    ------
    ConfigError
        As :class:`ParameterSet`.
    """
    return ParameterSet(node, specs).values
