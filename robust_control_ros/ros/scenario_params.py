"""Declare a node's parameters from a scenario, so a node started alone gets the scenario's numbers.

Every node takes one string parameter ``scenario`` (a name in ``config/scenarios/`` or a path).
The node's own entries of that scenario become its declared parameters, with the scenario values
as defaults; a ``--params-file`` or ``-p name:=value`` override wins as usual in ROS 2.  An
override that names no parameter of the node (a typo) is refused rather than ignored.
"""
from rcl_interfaces.msg import ParameterDescriptor

from robust_control_ros import systems
from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.parameters import ParameterSpec, declare_parameters, parameter_overrides
from robust_control_ros.scenario import load_scenario

DEFAULT_SCENARIO = systems.DEFAULT_SCENARIO
#: The scenario a node takes its defaults from when started without ``-p scenario:=...``.
NODE_DEFAULT_SCENARIOS = systems.node_default_scenarios()


def declare_scenario_parameters(node, node_name, extra_specs=(), read_only_prefixes=('params.',)):
    """Declare ``scenario`` and the node's scenario parameters; return ``(scenario, values)``.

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
    scenario = load_scenario(name)
    parameters = scenario.node_parameters()
    if node_name not in parameters:
        raise ConfigError('scenario', f'{scenario.name} is a {scenario.system} scenario and has no {node_name} '
                                      f'(its nodes: {", ".join(parameters)}); pass -p scenario:=<one of yours>')
    defaults = parameters[node_name]
    specs = [ParameterSpec(key, value, description=f'scenario entry {key}',
                           read_only=key.startswith(read_only_prefixes))
             for key, value in defaults.items()]
    specs.extend(extra_specs)
    declared = {spec.name for spec in specs} | {'scenario', 'use_sim_time'}
    overrides = parameter_overrides(node) or {}
    unknown = sorted(set(overrides) - declared)
    if unknown:
        raise ConfigError(unknown[0], f'is not a parameter of {node_name} '
                                      f'(scenario {scenario.name}); check the spelling')
    values = declare_parameters(node, specs)
    return scenario, values
