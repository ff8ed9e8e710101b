"""Per-system adapters of the plant simulator and the CAN bridge: one module per system.

Each module holds its system's plant-simulator model and, where the system has one, its CAN-bridge model,
so that both put the system's plant on the same topics the same way (a controller cannot tell them apart).
The contracts are :class:`robust_control_ros.systems.PlantModel` and :class:`robust_control_ros.systems.CanModel`;
the registry (:mod:`robust_control_ros.systems`) names each model as ``'module:Class'``.  What the CAN models
share is in :mod:`robust_control_ros.ros.plants.can_common`.
"""

__all__ = []
