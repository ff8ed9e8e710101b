"""Planar 2-DOF redundantly actuated PKM (3-RRR, point end-effector): kinematics, dynamics in minimal and
redundant coordinates, plant simulator, decentralised PD, antagonism filter, APD/CTC (spec ra_pkm.md).

Pure numpy/numba; nothing here imports rclpy.
"""
