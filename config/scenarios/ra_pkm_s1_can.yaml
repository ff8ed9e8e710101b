# RA-PKM S1 through the CAN bridge (docs/interfaces.md): ra_pkm_controller -> can_bridge -> virtual CAN -> three
# simulated CiA 402 drives (config/can/ra_pkm_drives.yaml, CST) -> the RA-PKM plant of S1.
#
# SYNC rate 250 Hz (controller Ts = 4 ms): the highest rate at which the bridge runs on this 2-core VM without
# missed cycles (at 1 kHz the node misses feedback within a second and runs at 0.78 of real time; see
# docs/performance.md).  torque_limit 1 N m = the drives' limit (a command beyond it faults the drive).
# The CAN path adds one SYNC of delay (the command computed from the feedback of SYNC k acts from SYNC k+1) and
# quantisation (encoder 2 pi / 131072 = 48 urad, velocity 48 urad/s, torque 86 uN m per per-mille unit).
# Tolerances: see the criteria and test/integration/test_can_nodes.py.
extends: ra_pkm_s1
name: ra_pkm_s1_can
description: decentralised PD (12) on the triangle through three simulated CiA 402 drives, virtual CAN at 250 Hz
controller: {mode: pd, torque_limit: 1.0, Ts: 0.004}
can: {config: ra_pkm_drives.yaml, simulate: true}
# Criteria: S1's figures (config/scenarios/ra_pkm_s1.yaml) with the CAN path's allowance.
# * One SYNC of delay T = 4 ms in a PD loop of time constant k_d / k_p = 0.04 s changes its figures by at most
#   about T k_p / k_d = 10 % to first order: rtol 0.10 on the motion figures (measured: +0.3 % to +2.4 %).
# * Quantisation: at rest a joint can sit one count off, which the PD turns into up to
#   k_p dq + k_d dq' + dtau/2 = 10 * 4.79e-5 + 0.4 * 4.79e-5 + 4.3e-5 = 5.41e-4 N m per drive, sqrt(3) * 5.41e-4
#   = 9.4e-4 N m for the norm: rest torques <= 9.4e-4 (S1: 0), null torque <= S1's 7.3e-4 + 9.4e-4.
criteria:
  - {metric: max_actuator_error, approx: 1.157e-3, rtol: 0.10}   # rad
  - {metric: max_ee_error, approx: 0.205e-3, rtol: 0.10}         # m
  - {metric: max_torque, approx: 0.0117, rtol: 0.10}             # N m
  - {metric: max_torque_norm, approx: 0.0149, rtol: 0.10}        # N m
  - {metric: rest_torque_norm, le: 9.4e-4}                       # N m: one encoder count per joint at rest
  - {metric: max_null_torque, le: 1.67e-3}                       # N m
  - {metric: null_torque_fraction, le: 0.10}                     # <= 10 % of max |c|
