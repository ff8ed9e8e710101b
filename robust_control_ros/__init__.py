"""Robust controllers from the control literature, run in closed loop over ROS 2."""

__version__ = '0.1.0'
