"""RA-PKM plant simulator and controller (spec ra_pkm.md), configured from a scenario YAML.

    ros2 launch robust_control_ros ra_pkm.launch.py [scenario:=ra_pkm_s3]
    ros2 service call /ra_pkm/plant_simulator/reset std_srvs/srv/Trigger
    ros2 service call /ra_pkm/ra_pkm_controller/start std_srvs/srv/Trigger
    ros2 param set /ra_pkm/ra_pkm_controller controller.mode ctc
"""
from robust_control_ros.ros.launch_description import scenario_launch_description, scenario_nodes  # noqa: F401


def generate_launch_description():
    return scenario_launch_description('ra_pkm_s3')
