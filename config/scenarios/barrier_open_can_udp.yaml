# barrier_open through the CAN bridge with the DBC motor board simulated in a process of its own (sim_drives,
# robust_control_ros/can/device_host.py): barrier_controller -> can_bridge -> udp_multicast CAN bus between the
# processes of this host (group 239.74.163.2, port 43113, TTL 0) -> sim_drives (the board of
# config/can/barrier_board.yaml, barrier_board.dbc) -> the same switched barrier plant.  As barrier_open_can: the
# duty computed from the measurement of t_k drives [t_k+1, t_k+2) (one period of delay), the DBC quantises delta
# to 1/1000 and theta_m to 2 pi/4096.
#
# Watch the bus while it runs (the bridge's BARRIER_CMD and the board's BARRIER_FB every 10 ms, the TIME frame
# 0x100 at configure):
#   .venv/bin/python -m can.logger -i udp_multicast -c 239.74.163.2
#   .venv/bin/python -m can.viewer -i udp_multicast -c 239.74.163.2
# Stamps: can.stamps bus, the bridge's epoch (TIME frame) + k periods for command k, on both sides of the bus.
extends: barrier_open_can.yaml
name: barrier_open_can_udp
description: Nominal opening through the DBC motor board in its own process on a udp_multicast CAN bus.
can: {config: barrier_board.yaml, simulate: process, bus: {interface: udp_multicast, channel: 239.74.163.2}}
