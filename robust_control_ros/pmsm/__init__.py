"""PMSM position control with high-order sliding modes (Huangfu, Laghrouche, Liu, Miraoui, book chapter):
dq plant, reference, Levant differentiator, nested r-sliding laws, linearising controllers, observer and
load-torque estimator (spec ``pmsm_hosm.md``).

Pure numpy/numba; nothing here imports rclpy.
"""
