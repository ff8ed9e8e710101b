# RA-PKM S1 through the CAN bridge at the drives' own 1 kHz SYNC (config/can/ra_pkm_drives.yaml): the bridge,
# the three simulated CiA 402 drives and the controller in one composed loop (docs/interfaces.md, "Execution
# modes"): one bus cycle per period, read (the feedback of SYNC k) -> the controller's update -> write (the
# command leaves with SYNC k+1), no DDS hop inside the loop.  In separate execution the bridge holds 250 Hz only
# (ra_pkm_s1_can.yaml).  docs/performance.md has the measured timing (lost feedback, SYNC -> feedback latency).
# Criteria: ra_pkm_s1_can.yaml's.  One SYNC of delay is now T = 1 ms: T k_p / k_d = 2.5 % to first order, inside
# their rtol 0.10; quantisation is the same.
extends: ra_pkm_s1_can.yaml
name: ra_pkm_s1_can_1khz
description: decentralised PD (12) on the triangle through three simulated CiA 402 drives, 1 kHz SYNC, composed loop
controller: {Ts: 0.001}
ros: {execution: composed}
