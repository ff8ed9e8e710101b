# RA-PKM S1 at the drives' own 1 kHz SYNC in a composed loop (as ra_pkm_s1_can_1khz: the bridge and the controller
# in one loop, read -> update -> write per period), with the three simulated CiA 402 drives in a process of their
# own (sim_drives) on a udp_multicast CAN bus between processes of this host (group 239.74.163.2, port 43113,
# TTL 0).  The SYNC -> feedback latency now includes two processes and the loopback: docs/performance.md compares
# it with ra_pkm_s1_can_1khz (drives in the loop's process), robust-control bench --only composed measures both.
#
# Watch the bus while it runs:
#   .venv/bin/python -m can.logger -i udp_multicast -c 239.74.163.2
#   .venv/bin/python -m can.viewer -i udp_multicast -c 239.74.163.2
# Criteria: ra_pkm_s1_can.yaml's (one SYNC of delay is T = 1 ms here, as in ra_pkm_s1_can_1khz).
extends: ra_pkm_s1_can_1khz.yaml
name: ra_pkm_s1_can_1khz_udp
description: decentralised PD (12) on the triangle, composed loop at 1 kHz SYNC, drives in their own process over udp_multicast
can: {config: ra_pkm_drives.yaml, simulate: process, bus: {interface: udp_multicast, channel: 239.74.163.2}}
