"""Planar 2-DOF redundantly actuated PKM (3-RRR, point end-effector): kinematics, dynamics in minimal and
redundant coordinates, plant simulator, decentralised PD, antagonism filter, APD/CTC (A. Müller, "Robust
Modeling and Control Issues of Parallel Manipulators with Actuation Redundancy", book chapter; equation numbers
"(n)" in this package refer to it).

Pure numpy/numba; nothing here imports rclpy.
"""

__all__ = []
