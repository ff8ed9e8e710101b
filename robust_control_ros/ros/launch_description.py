"""What the ``launch/*.launch.py`` files start: the nodes of a scenario with the runner's parameters.

Only a full ROS 2 install has ``launch`` and ``launch_ros`` (they are not PyPI wheels), so they are imported
when a launch file calls these functions, never at import time.

``execution:=separate`` starts one process per node, ``execution:=composed`` the one ``control_loop`` process of
a composed run (docs/interfaces.md, "Execution modes"); the default is the scenario's own.
"""
import tempfile

import yaml

from robust_control_ros.scenario import composed_parameters, load_scenario

__all__ = ['scenario_nodes', 'scenario_launch_description']


def scenario_nodes(context):
    """The ``launch_ros`` Node(s) of the scenario named by the ``scenario`` launch argument."""
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node
    scenario = load_scenario(LaunchConfiguration('scenario').perform(context))
    execution = LaunchConfiguration('execution').perform(context)
    if execution:
        scenario = scenario.with_execution(execution)
    if scenario.execution == 'composed':
        # no name= here: a name would be a __node remap, which renames every node of the process
        with tempfile.NamedTemporaryFile('w', prefix=f'{scenario.name}_composed_', suffix='.yaml',
                                         delete=False) as handle:
            yaml.safe_dump(composed_parameters(scenario), handle, sort_keys=False)
        outside = scenario.ros_parameters()       # processes of their own beside the loop (sim_drives)
        return [Node(package='robust_control_ros', executable='control_loop', namespace=scenario.namespace,
                     parameters=[handle.name], output='screen', emulate_tty=True)] + [
            Node(package='robust_control_ros', executable=name, name=name, namespace=scenario.namespace,
                 parameters=[outside[name]], output='screen', emulate_tty=True)
            for name in scenario.outside_loop_nodes]
    return [
        Node(package='robust_control_ros', executable=name, name=name, namespace=scenario.namespace,
             parameters=[values], output='screen', emulate_tty=True)
        for name, values in scenario.ros_parameters().items()
    ]


def scenario_launch_description(default_scenario):
    """A LaunchDescription with the ``scenario`` and ``execution`` arguments and the scenario's nodes."""
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value=default_scenario,
                              description='scenario name in config/scenarios or path to a scenario YAML'),
        DeclareLaunchArgument('execution', default_value='',
                              description="separate (a process per node) or composed (one process, one loop); "
                                          "default: the scenario's"),
        OpaqueFunction(function=scenario_nodes),
    ])
