"""Boom-barrier automation (Cunico et al., IEEE/ASME TMech 2022): plant, driver inverse, controllers, metrics.

Pure numpy/scipy/numba; nothing here imports rclpy.
"""

__all__ = []
