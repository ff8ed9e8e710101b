"""Boom-barrier plant simulator and controller, configured from a scenario YAML.

    ros2 launch robust_control_ros barrier.launch.py [scenario:=barrier_open|/path/to/file.yaml]
    ros2 service call /barrier/barrier_controller/open std_srvs/srv/Trigger

The nodes get exactly the parameters that ``robust-control run`` gives them: both read the
scenario through ``robust_control_ros.scenario`` (one source of truth).  Recording is left to
``ros2 bag record -s mcap -a`` on a full ROS 2 install.
"""
from robust_control_ros.ros.launch_description import scenario_launch_description, scenario_nodes  # noqa: F401


def generate_launch_description():
    return scenario_launch_description('barrier_open')
