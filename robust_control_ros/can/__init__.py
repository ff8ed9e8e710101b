"""CAN hardware access: CiA 402 drives through canopen, a DBC-described board through cantools,
simulated devices on python-can's virtual bus, and the pure core of the ``can_bridge`` node.

Modules: :mod:`.config` (bus configuration YAML), :mod:`.scaling` (drive units <-> SI), :mod:`.objects`
(CANopen indices and the PDO layout), :mod:`.cia402` (master side of a drive), :mod:`.dbc` (the board's profile
and master side), :mod:`.faults`, :mod:`.device`, :mod:`.bridge` (lifecycle and one SYNC cycle),
:mod:`.sim_drive` and :mod:`.sim_board` (the simulated hardware), :mod:`.bench` (SYNC-rate benchmark).

Pure python-can / canopen / cantools / numpy; nothing here imports rclpy.
"""

__all__ = []
