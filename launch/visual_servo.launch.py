"""Visual servoing: arm + camera simulator, feature tracker and passivity-based controller (spec visual_servo.md).

    ros2 launch robust_control_ros visual_servo.launch.py [scenario:=visual_servo_s1]
    ros2 service call /visual_servo/plant_simulator/reset std_srvs/srv/Trigger
    ros2 service call /visual_servo/visual_servo_controller/start std_srvs/srv/Trigger
"""
from robust_control_ros.ros.launch_description import scenario_launch_description, scenario_nodes  # noqa: F401


def generate_launch_description():
    return scenario_launch_description('visual_servo_s1')
