"""Declare a node's parameters from a scenario, so a node started alone gets the scenario's numbers.

Every node takes one string parameter ``scenario`` (a name in ``config/scenarios/`` or a path).
The node's own entries of that scenario become its declared parameters, with the scenario values
as defaults; a ``--params-file`` or ``-p name:=value`` override wins as usual in ROS 2.  An
override that names no parameter of the node (a typo) is refused rather than ignored.

A node started with a complete parameter file (``robust-control run``, the launch files, a composed loop: every
entry of the node plus ``scenario``) takes that file as the truth: its system's reader of that node
(``NODE_READERS``, :func:`robust_control_ros.systems.node_reader`) checks the values and gives the ranges, units
and choices of the descriptors, and the scenario file is not read again.  Anything less (a few ``-p`` overrides, a
value the reader refuses) takes the scenario's values as the defaults, as above.
"""
import array
from dataclasses import dataclass
from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor

from robust_control_ros import config_values as cv
from robust_control_ros import systems
from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.parameters import ParameterSpec, declare_parameters, kind_of, parameter_overrides
from robust_control_ros.scenario import load_scenario, scenario_outline

__all__ = ['DEFAULT_SCENARIO', 'NODE_DEFAULT_SCENARIOS', 'NodeScenario', 'declare_scenario_parameters',
           'complete_parameters', 'checked_constraint', 'scenario_spec']

DEFAULT_SCENARIO = systems.DEFAULT_SCENARIO
#: The scenario a node takes its defaults from when started without ``-p scenario:=...``.
NODE_DEFAULT_SCENARIOS = systems.node_default_scenarios()


@dataclass(frozen=True)
class NodeScenario:
    """The scenario a node started with a complete parameter file belongs to (the file is not checked again).

    Attributes
    ----------
    name, path : str
    nodes : tuple of str
        The scenario's executables (:func:`~robust_control_ros.scenario.scenario_outline`): the peers a node expects.
    """

    name: str
    path: str
    nodes: tuple


def declare_scenario_parameters(node, node_name, extra_specs=(), read_only_prefixes=('params.',)):
    """Declare ``scenario`` and the node's scenario parameters; return ``(scenario, values)``.

    ``scenario`` is the loaded :class:`~robust_control_ros.scenario.Scenario`, or a :class:`NodeScenario` (its name
    and path) when the node's parameter file was complete (module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
    node_name : str
        Key of this node in :meth:`Scenario.node_parameters`.
    extra_specs : sequence of ParameterSpec
        Node-level parameters that are not part of the scenario.
    read_only_prefixes : tuple of str
        Parameters under these prefixes cannot change at run time (the model of a running plant).

    Raises
    ------
    ConfigError
        For an unknown scenario, an override of an unknown parameter, or a bad value.
    """
    name = node.declare_parameter(
        'scenario', NODE_DEFAULT_SCENARIOS.get(node_name, DEFAULT_SCENARIO),
        ParameterDescriptor(description='scenario name (config/scenarios/) or YAML path giving the defaults',
                            read_only=True)).value
    overrides = parameter_overrides(node) or {}
    outline = _outline(name) if 'scenario' in overrides else None
    complete = complete_parameters(node_name, overrides, {spec.name for spec in extra_specs}, outline)
    if complete is not None:
        defaults, checked = complete
        scenario = NodeScenario(name=Path(name).stem, path=name, nodes=outline[1])
    else:
        with cv.recorded_constraints() as checked:     # what the scenario reader and the builders accept
            scenario = load_scenario(name)
            parameters = scenario.node_parameters()
        if node_name not in parameters:
            raise ConfigError('scenario', f'{scenario.name} is a {scenario.system} scenario and has no {node_name} '
                                          f'(its nodes: {", ".join(parameters)}); pass -p scenario:=<one of yours>')
        defaults = parameters[node_name]
    specs = [scenario_spec(key, value, checked_constraint(checked, key, value),
                           read_only=key.startswith(read_only_prefixes))
             for key, value in defaults.items()]
    specs.extend(extra_specs)
    declared = {spec.name for spec in specs} | {'scenario', 'use_sim_time'}
    unknown = sorted(set(overrides) - declared)
    if unknown:
        raise ConfigError(unknown[0], f'is not a parameter of {node_name} '
                                      f'(scenario {scenario.name}); check the spelling')
    values = declare_parameters(node, specs)
    return scenario, values


def complete_parameters(node_name, overrides, extra_names=(), outline=None):
    """``(values, constraints)`` when ``overrides`` (name -> rclpy Parameter) are a complete parameter file of
    ``node_name`` (``scenario`` and every entry its system's reader needs, each accepted), else None.

    ``constraints`` are what the reader recorded (:func:`~robust_control_ros.config_values.recorded_constraints`).
    ``outline`` is :func:`~robust_control_ros.scenario.scenario_outline` of the file's scenario (read here if not
    given).  Any refusal or gap gives None: the node then reads the scenario as a node started alone does, and
    reports a bad value from there, as ever.
    """
    if 'scenario' not in overrides:
        return None
    outline = outline or _outline(overrides['scenario'].value)
    values = {key: _plain(p.value) for key, p in overrides.items()
              if key not in ('scenario', 'use_sim_time') and key not in extra_names}
    sections = cv.node_sections(values) if values else None
    reader = systems.node_reader(node_name, outline[0]) if sections and outline else None
    if reader is None:
        return None
    try:
        with cv.recorded_constraints() as checked:
            reader(sections)
    except Exception:  # noqa: BLE001 (an incomplete or refused file: the scenario's defaults decide, see above)
        return None
    return values, checked


def _outline(name):
    """:func:`~robust_control_ros.scenario.scenario_outline` of ``name``, or None if the file cannot say (the
    scenario reader then reports why)."""
    try:
        return scenario_outline(name)
    except ConfigError:
        return None


def _plain(value):
    """A parameter value as the scenario reader gives it (lists, not arrays)."""
    return list(value) if isinstance(value, (array.array, tuple)) else value


def checked_constraint(checked, key, value=None):
    """The constraint the scenario's checks recorded for the parameter ``key``, or None.

    A check names its field as the scenario file does (``controller.k_p``), sometimes under the file's or a
    section's name (``pmsm_s1.controller.scheme``, ``params.motor.R`` for ``params.R``): an exact name wins,
    then the one field ending in ``.<key>``, then the one with the same first and last parts.  A list ``value``
    takes the constraint its entries were checked with (``plant.q0[0]`` ...), when every entry was checked with
    the same one (a ROS range applies to every element alike).
    """
    if isinstance(value, (list, tuple)) and value:
        entries = [_named_constraint(checked, f'{key}[{i}]') for i in range(len(value))]
        if all(entries) and all(e == entries[0] for e in entries) and entries[0]['kind'] in ('float', 'int'):
            return entries[0]
        return None
    return _named_constraint(checked, key)


def _named_constraint(checked, key):
    if key in checked:
        return checked[key]
    ending = [field for field in checked if field.endswith('.' + key)]
    if len(ending) == 1:
        return checked[ending[0]]
    head, last = key.split('.', 1)[0], key.rsplit('.', 1)[-1]
    alike = [field for field in checked if field.split('.', 1)[0] == head and field.rsplit('.', 1)[-1] == last]
    return checked[alike[0]] if len(alike) == 1 else None


def scenario_spec(key, value, constraint, read_only=False):
    """The :class:`ParameterSpec` of a scenario entry, with the range, unit or choices its check accepts.

    ``ros2 param describe`` then shows them, and :class:`~robust_control_ros.ros.parameters.ParameterSet`
    refuses a value outside them at run time with the same words as the scenario reader.  An open bound
    (``> 0``) is said in the description and given to ROS as the closed one (ROS ranges are closed): a value
    beyond it is refused at once, the bound itself by the node's own rebuild.
    A constraint the default does not meet (a field matched by name only) is dropped.
    """
    description = f'scenario entry {key}'
    kind = constraint['kind'] if constraint else None
    extra = {}
    if kind == 'choice' and isinstance(value, str):
        extra = {'choices': constraint['choices']}
    elif kind in ('float', 'int') and kind_of(value) in ('float', 'int', 'float[]', 'int[]'):
        lo, hi = constraint['lo'], constraint['hi']
        # an open bound is shown (and refused beyond) as the closed one; the bound itself is the node's to refuse
        extra = {'unit': constraint['unit'], 'min': lo, 'max': hi}
        bounds = [f'> {lo:g}' if constraint['lo_open'] and lo is not None else '',
                  f'< {hi:g}' if constraint['hi_open'] and hi is not None else '']
        if any(bounds):
            extra['description'] = f'{description}; must be {" and ".join(b for b in bounds if b)}'
    if extra:
        try:
            return ParameterSpec(key, value, **{'description': description, 'read_only': read_only, **extra})
        except ConfigError:
            pass                                 # the default does not meet it: a field matched by name only
    return ParameterSpec(key, value, description=description, read_only=read_only)
