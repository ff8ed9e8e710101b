"""Passivity-based image-space regulator for a 3-DOF arm watched by a fixed camera (A. L. Rodríguez and
Y. Tang, "Robust Visual Servoing of Robot Manipulators Based on Passivity", book chapter; equation numbers
"(n)" in this package refer to it): RRR arm dynamics, pinhole camera, marker image
rendering and blob tracking, reconstruction of the joint image angles φ, the saturated output-feedback
law (15)–(18), its Lyapunov function, batch scenarios S0–S11, N1, N2, T1.

Pure numpy/scipy/numba; nothing here imports rclpy.
"""

__all__ = []
