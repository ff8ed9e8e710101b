# RA-PKM S1 through the CAN bridge with the three simulated CiA 402 drives in a process of their own
# (sim_drives, robust_control_ros/can/device_host.py): ra_pkm_controller -> can_bridge -> udp_multicast CAN bus
# between processes of this host (group 239.74.163.2, port 43113, TTL 0: nothing leaves the host) ->
# sim_drives (three drives, config/can/ra_pkm_drives.yaml, CST) -> the RA-PKM plant of S1.  As ra_pkm_s1_can
# (separate execution, 250 Hz SYNC), but the drives are another process on the bus, as real drives would be.
#
# Watch the bus while it runs, as candump would on SocketCAN (SYNC 0x080, RPDO1 0x201-0x203, TPDO1/2
# 0x181-0x183 / 0x281-0x283, heartbeats 0x701-0x703, the bridge's TIME frame 0x100 at configure):
#   .venv/bin/python -m can.logger -i udp_multicast -c 239.74.163.2
#   .venv/bin/python -m can.viewer -i udp_multicast -c 239.74.163.2
# Or start the drives alone (robust-control drives ra_pkm_s1_can_udp) and the bridge and controller by hand.
#
# Stamps: can.stamps bus (the default with simulate: process): the bridge sends its epoch E in a CANopen TIME frame
# at configure and stamps the feedback of SYNC k with E + k T; sim_drives stamps the plant's row of SYNC k alike,
# so the runner pairs plant_state with the controller's rows as in ra_pkm_s1_can.  Criteria: ra_pkm_s1_can's.
extends: ra_pkm_s1_can.yaml
name: ra_pkm_s1_can_udp
description: decentralised PD (12) on the triangle, three simulated CiA 402 drives in their own process, udp_multicast CAN at 250 Hz
can: {config: ra_pkm_drives.yaml, simulate: process, bus: {interface: udp_multicast, channel: 239.74.163.2}}
