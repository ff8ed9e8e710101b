"""PMSM position control with high-order sliding modes (Huangfu, Laghrouche, Liu, Miraoui, book chapter):
dq plant, reference, Levant differentiator, nested r-sliding laws, linearising controllers, observer and
load-torque estimator (chapter Sec. 2.2.1–2.2.3).

Pure numpy/numba; nothing here imports rclpy.
"""

__all__ = []
