"""What the ``launch/*.launch.py`` files start: the nodes of a scenario with the runner's parameters.

Only a full ROS 2 install has ``launch`` and ``launch_ros`` (they are not PyPI wheels), so they are imported
when a launch file calls these functions, never at import time.
"""
from robust_control_ros.scenario import load_scenario


def scenario_nodes(context):
    """One ``launch_ros`` Node per executable of the scenario named by the ``scenario`` launch argument."""
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node
    scenario = load_scenario(LaunchConfiguration('scenario').perform(context))
    return [
        Node(package='robust_control_ros', executable=name, name=name, namespace=scenario.namespace,
             parameters=[values], output='screen', emulate_tty=True)
        for name, values in scenario.ros_parameters().items()
    ]


def scenario_launch_description(default_scenario):
    """A LaunchDescription with the ``scenario`` argument (default ``default_scenario``) and its nodes."""
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value=default_scenario,
                              description='scenario name in config/scenarios or path to a scenario YAML'),
        OpaqueFunction(function=scenario_nodes),
    ])
