"""Robust controllers from the control literature, run in closed loop over ROS 2."""

__all__ = []

__version__ = '0.1.0'
