"""Boom-barrier plant simulator and controller, configured from a scenario YAML.

    ros2 launch robust_control_ros barrier.launch.py [scenario:=barrier_open|/path/to/file.yaml]
    ros2 service call /barrier/barrier_controller/open std_srvs/srv/Trigger

The nodes get exactly the parameters that ``robust-control run`` gives them: both read the
scenario through ``robust_control_ros.scenario`` (one source of truth).  Recording is left to
``ros2 bag record -s mcap -a`` on a full ROS 2 install.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from robust_control_ros.scenario import load_scenario


def scenario_nodes(context):
    scenario = load_scenario(LaunchConfiguration('scenario').perform(context))
    return [
        Node(package='robust_control_ros', executable=name, name=name, namespace=scenario.namespace,
             parameters=[values], output='screen', emulate_tty=True)
        for name, values in scenario.ros_parameters().items()
    ]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='barrier_open',
                              description='scenario name in config/scenarios or path to a scenario YAML'),
        OpaqueFunction(function=scenario_nodes),
    ])
