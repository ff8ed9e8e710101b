"""Identification experiments over ROS 2: scenario files, their nodes and the run report (docs/interfaces.md,
"Parameter estimation").

Modules
-------
scenarios
    ``config/scenarios/identification_*.yaml`` as data (strict loader naming the bad field).
configure, runspec
    Scenario -> node parameters, and how a run is started, recorded and summarised
    (the pattern of :mod:`robust_control_ros.pmsm`).
excitation
    The open-loop sources the ``excitation_source`` node runs: rig voltage schedules, PMSM d-axis injection.
loop_cores
    The rig and the excitation source as plain loop objects: what the separate nodes adapt to topics and the
    composed loop (``control_loop``) calls directly.
topics
    Message layouts of the rig's topics and the excitation source's state.

The offline step (``robust-control identify``) is :mod:`robust_control_ros.estimation.identify_command`.
Nothing here imports rclpy.
"""

__all__ = []
