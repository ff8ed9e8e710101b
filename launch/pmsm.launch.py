"""PMSM plant simulator and HOSM controller (spec pmsm_hosm.md), configured from a scenario YAML.

    ros2 launch robust_control_ros pmsm.launch.py [scenario:=pmsm_s1]
    ros2 service call /pmsm/plant_simulator/reset std_srvs/srv/Trigger
    ros2 service call /pmsm/pmsm_hosm_controller/start std_srvs/srv/Trigger
"""
from robust_control_ros.ros.launch_description import scenario_launch_description, scenario_nodes  # noqa: F401


def generate_launch_description():
    return scenario_launch_description('pmsm_s1')
