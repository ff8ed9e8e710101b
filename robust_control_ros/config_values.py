"""Typed reading of configuration values (YAML scenarios, parameter files), with errors that name the field.

Numbers may be written as plain YAML numbers or as short arithmetic strings, because the sources
state many values that way ("1/300", "pi/2", "4*pi/3", "sqrt(2)*24").  Only numbers, ``pi``, ``e``,
``sqrt`` and the operators ``+ - * / **`` are accepted; nothing is ever passed to ``eval``.
"""
import ast
import contextlib
import math
import operator
from pathlib import Path

import yaml

from robust_control_ros.errors import ConfigError

__all__ = ['recorded_constraints', 'fields_renamed', 'number', 'integer', 'choice', 'items', 'flag', 'section',
           'checked_table', 'read_yaml_file', 'read_yaml_mapping', 'merged', 'flatten', 'checked_node_parameters',
           'node_sections', 'unflatten']

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}
_NAMES = {'pi': math.pi, 'e': math.e}
_FUNCTIONS = {'sqrt': math.sqrt}


#: The open :func:`recorded_constraints` blocks (each a dict field -> constraint); empty almost always.
_RECORDERS = []


@contextlib.contextmanager
def recorded_constraints():
    """Collect what the checks inside the block accept, by field: ``{field: constraint}``.

    The checks (:func:`number`, :func:`integer`, :func:`choice`) are the one place where a field's range,
    unit and choices are written; a node reads them here for its ROS parameter descriptors, so that
    ``ros2 param describe`` shows what the scenario reader and the builders accept.  A constraint is a dict
    with ``kind`` (``'float'``, ``'int'`` or ``'choice'``) and ``lo``, ``hi``, ``lo_open``, ``hi_open``,
    ``unit`` or ``choices``.  A field checked several times keeps every bound and unit any check gave.

    Yields
    ------
    dict
        Filled while the block runs.
    """
    found = {}
    _RECORDERS.append(found)
    try:
        yield found
    finally:     # by identity: two blocks that recorded alike (nothing, say) hold equal dicts
        del _RECORDERS[next(i for i, block in enumerate(_RECORDERS) if block is found)]


def _record(field, constraint):
    for found in _RECORDERS:
        known = found.get(field)
        if known is None or known['kind'] != constraint['kind']:
            found.setdefault(field, constraint)
            continue
        # the same field checked again (a plain read, then the builder's range check): keep every bound given
        for bound, is_open in (('lo', 'lo_open'), ('hi', 'hi_open')):
            if known.get(bound) is None and constraint.get(bound) is not None:
                known[bound], known[is_open] = constraint[bound], constraint[is_open]
        if not known.get('unit') and constraint.get('unit'):
            known['unit'] = constraint['unit']


@contextlib.contextmanager
def fields_renamed(old, new):
    """Checks inside the block that name a field ``old`` or ``old.<rest>`` speak of ``new`` / ``new.<rest>``.

    For a reader that checks its values by building an object whose own checks name the object's fields
    (``gains.alpha``) while the value came from a differently named section (``controller.alpha``): a
    :class:`ConfigError` leaving the block names the section's field, and what the checks record for
    :func:`recorded_constraints` is recorded under that name as well.

    Parameters
    ----------
    old, new : str
        Field prefixes, e.g. ``'gains'`` and ``'controller'``.

    Raises
    ------
    ConfigError
        Any raised inside the block; renamed if its field starts with ``old``.
    """
    def renamed(field):
        if field == old or field.startswith((old + '.', old + '[')):
            return new + field[len(old):]
        return None

    with recorded_constraints() if _RECORDERS else contextlib.nullcontext({}) as inner:
        try:
            yield
        except ConfigError as exc:
            field = renamed(exc.field)
            if field is None:
                raise
            raise ConfigError(field, exc.reason) from None
    for field, constraint in list(inner.items()):
        if renamed(field) is not None:
            _record(renamed(field), dict(constraint))


def _evaluate(node):
    if isinstance(node, ast.Expression):
        return _evaluate(node.body)
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return float(node.value)
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        return _BINARY[type(node.op)](_evaluate(node.left), _evaluate(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_evaluate(node.operand))
    if isinstance(node, ast.Name) and node.id in _NAMES:
        return _NAMES[node.id]
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _FUNCTIONS
            and len(node.args) == 1 and not node.keywords):
        return _FUNCTIONS[node.func.id](_evaluate(node.args[0]))
    raise ValueError('unsupported expression')


def number(value, field, *, lo=None, hi=None, unit='', lo_open=False, hi_open=False):
    """Return ``value`` as a finite float, checked against an optional range.

    Parameters
    ----------
    value : int, float or str
        A YAML number or an arithmetic string such as ``"pi/2"``.
    field : str
        Dotted name used in the error message, e.g. ``'controller.k_p'``.
    lo, hi : float, optional
        Bounds of the accepted range (closed unless ``lo_open``/``hi_open``).
    unit : str
        Unit shown in the error message.

    Raises
    ------
    ConfigError
        If the value is not a number or an accepted expression, is NaN/Inf, or is out of range.
    """
    if isinstance(value, bool):
        raise ConfigError(field, f'must be a number, got {value!r}')
    if _RECORDERS:
        _record(field, {'kind': 'float', 'lo': lo, 'hi': hi, 'lo_open': lo_open, 'hi_open': hi_open,
                        'unit': unit})
    if isinstance(value, (int, float)):
        result = float(value)
    elif isinstance(value, str):
        try:
            result = float(_evaluate(ast.parse(value.strip(), mode='eval')))
        except (SyntaxError, ValueError, TypeError, ZeroDivisionError, OverflowError):
            raise ConfigError(field, f'must be a number or an arithmetic expression such as "pi/2", '
                                     f'got {value!r}') from None
    else:
        raise ConfigError(field, f'must be a number, got {type(value).__name__} {value!r}')
    if not math.isfinite(result):
        raise ConfigError(field, f'must be finite, got {result}')
    if lo is not None or hi is not None:
        below = lo is not None and (result <= lo if lo_open else result < lo)
        above = hi is not None and (result >= hi if hi_open else result > hi)
        if below or above:
            left = '(' if lo_open else '['
            right = ')' if hi_open else ']'
            span = f'{left}{lo if lo is not None else "-inf"}, {hi if hi is not None else "inf"}{right}'
            raise ConfigError(field, f'must be in {span}{" " + unit if unit else ""}, got {result:g}')
    return result


def integer(value, field, *, lo=None, hi=None):
    """Return ``value`` as an int in ``[lo, hi]``; a float with an integral value is accepted."""
    if _RECORDERS:
        _record(field, {'kind': 'int', 'lo': lo, 'hi': hi, 'lo_open': False, 'hi_open': False, 'unit': ''})
    if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) != int(value):
        raise ConfigError(field, f'must be an integer, got {value!r}')
    result = int(value)
    if (lo is not None and result < lo) or (hi is not None and result > hi):
        raise ConfigError(field, f'must be an integer in [{lo}, {hi}], got {result}')
    return result


def choice(value, field, choices):
    """Return ``value`` if it is one of ``choices`` (strings)."""
    if _RECORDERS:
        _record(field, {'kind': 'choice', 'choices': tuple(choices)})
    if value not in choices:
        raise ConfigError(field, f'must be one of {", ".join(map(str, choices))}; got {value!r}')
    return value


def items(value, field, of=''):
    """Return ``value`` if it is a non-empty list; ``of`` names its entries in the message."""
    if not isinstance(value, list) or not value:
        raise ConfigError(field, f'must be a non-empty list{" of " + of if of else ""}')
    return value


def flag(value, field):
    """Return ``value`` if it is a YAML boolean."""
    if not isinstance(value, bool):
        raise ConfigError(field, f'must be true or false, got {value!r}')
    return value


def section(mapping, field, required=(), optional=()):
    """Check that ``mapping`` is a dict with exactly the allowed keys; return it.

    Raises
    ------
    ConfigError
        Naming ``field`` for a non-mapping, a missing required key, or an unknown key
        (a typo in a scenario must not be silently ignored).
    """
    if not isinstance(mapping, dict):
        raise ConfigError(field, f'must be a mapping, got {type(mapping).__name__}')
    for key in required:
        if key not in mapping:
            raise ConfigError(f'{field}.{key}' if field else key, 'is required but missing')
    allowed = set(required) | set(optional)
    for key in mapping:
        if key not in allowed:
            raise ConfigError(f'{field}.{key}' if field else str(key),
                              f'unknown key (allowed: {", ".join(sorted(allowed))})')
    return mapping


def checked_table(mapping, ranges, where, integers=()):
    """Every entry of a range table read from ``mapping``: parsed, range-checked, in table order.

    Parameters
    ----------
    mapping : dict
        Values by name (numbers or arithmetic strings).
    ranges : dict
        ``name -> (lo, hi, unit, lo_open[, hi_open])``; every name is required.
    where : str
        Prefix of the field names in error messages.
    integers : iterable of str
        Names whose values must be integers (an arithmetic string is evaluated first).

    Raises
    ------
    ConfigError
        Naming ``f'{where}.{name}'`` for a missing entry or a value :func:`number` / :func:`integer` refuses.
    """
    integers = set(integers)
    checked = {}
    for name, (lo, hi, unit, lo_open, *rest) in ranges.items():
        field = f'{where}.{name}'
        if name not in mapping:
            raise ConfigError(field, 'is required but missing')
        value = mapping[name]
        if name in integers:
            if isinstance(value, str):
                value = number(value, field)
            checked[name] = integer(value, field, lo=lo, hi=hi)
        else:
            checked[name] = number(value, field, lo=lo, hi=hi, unit=unit, lo_open=lo_open,
                                   hi_open=bool(rest and rest[0]))
    return checked


def read_yaml_file(path, field, section=None):
    """Parse a YAML file; optionally return one top-level ``section`` of it.

    Raises
    ------
    ConfigError
        Naming ``field`` for a missing or unreadable file, one that is not UTF-8 text (a binary file), invalid
        YAML (with line and column), or a missing section.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(field, f'file not found: {path}')
    try:
        raw = yaml.safe_load(path.read_text(encoding='utf-8'))
    except UnicodeDecodeError as exc:
        raise ConfigError(field, f'{path} is not a YAML text file: byte {exc.start} is not UTF-8 '
                                 '(a binary file?)') from None
    except OSError as exc:
        raise ConfigError(field, f'cannot read {path}: {exc.strerror or exc}') from None
    except yaml.reader.ReaderError as exc:
        raise ConfigError(field, f'{path} is not a YAML text file: character {exc.position} is a control '
                                 f'character (#x{exc.character:04x}; a binary file?)') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark is not None else ''
        raise ConfigError(field, f'{path.name} is not valid YAML{where}: {getattr(exc, "problem", exc)}') from None
    if section is None:
        return raw
    if not isinstance(raw, dict) or section not in raw:
        raise ConfigError(field, f'{path.name} has no "{section}:" section')
    return raw[section]


def read_yaml_mapping(path, field):
    """Parse a YAML file whose top level must be a mapping of keys (a scenario); return that mapping.

    Raises
    ------
    ConfigError
        Naming ``field`` and the file for an empty file or a top level that is a list or a scalar, and for
        everything :func:`read_yaml_file` refuses.
    """
    raw = read_yaml_file(path, field)
    if raw is None:
        raise ConfigError(field, f'{path} is empty (expected a mapping of keys)')
    if not isinstance(raw, dict):
        kind = 'a list' if isinstance(raw, list) else f'the single value {_short(raw)}'
        raise ConfigError(field, f'{path} holds {kind} at its top level (expected a mapping of keys)')
    return raw


def _short(value, width=40):
    text = repr(value)
    return text if len(text) <= width else text[:width - 3] + '...'


def merged(base, override, keep=None):
    """``base`` updated by ``override``: nested mappings merged key by key, any other value replaced.

    Neither argument is changed, and the result shares no mutable value with them.  ``keep(value)``, where given,
    is True for an override mapping that replaces the base's mapping whole instead of being merged into it (for
    example one that names a new ``kind``).  A ``base`` that is not a mapping is replaced by ``override``; an
    ``override`` of None changes nothing.
    """
    import copy
    if override is None:
        return copy.deepcopy(base)
    if not isinstance(base, dict) or not isinstance(override, dict):
        return copy.deepcopy(override)
    out = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict) and not (keep is not None and keep(value)):
            out[key] = merged(out[key], value, keep)
        else:
            out[key] = copy.deepcopy(value)
    return out


def flatten(mapping, prefix=''):
    """``{'a': {'b': 1}}`` -> ``{'a.b': 1}``: nested sections as dotted ROS parameter names."""
    flat = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def checked_node_parameters(sections, readers):
    """Flat ROS parameters ``{node: {dotted name: value}}`` of every node's nested ``sections``, each node's read
    first by its reader in ``readers`` (``{node: reader(sections_of_that_node)}``), as the node reads them.

    A scenario whose nodes would refuse their parameters fails when it is loaded, naming the parameter, and the
    readers' ranges, units and choices are what :func:`recorded_constraints` records under the parameter names
    (the nodes' ROS parameter descriptors).  A node without a reader is passed as it is.
    """
    for node, values in sections.items():
        if node in readers:
            readers[node](values)
    return {node: flatten(values) for node, values in sections.items()}


def node_sections(flat):
    """The nested sections of one node's flat parameters (``{'plant.mode': ..}`` -> ``{'plant': {'mode': ..}}``);
    None if a name has no section (no dot)."""
    if any('.' not in key for key in flat):
        return None
    return {section: unflatten(flat, section) for section in dict.fromkeys(key.split('.', 1)[0] for key in flat)}


def unflatten(flat, prefix):
    """Inverse of :func:`flatten` for the parameters below ``prefix`` (e.g. ``'plant'``)."""
    nested = {}
    head = prefix + '.'
    for name, value in flat.items():
        if not name.startswith(head):
            continue
        keys = name[len(head):].split('.')
        target = nested
        for key in keys[:-1]:
            target = target.setdefault(key, {})
        target[keys[-1]] = value
    return nested
