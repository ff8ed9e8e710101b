# Identification over ROS 2: the staircase of voltage steps on the free gear-motor
# ([BB] Sec. IV-B, Fig. 5 left; like estimation_s2) on the rig simulator at 2 kHz, boom uncoupled.
# The same machine as identification_locked.  `robust-control identify` fits k_t (extension), b_mg, J_mg
# and tau_c from the bag (IV on eq. 12); the parameter_estimator node runs the in-service regression
# online (R_a, L_a, k_t).  Schema: robust_control_ros/identification/scenarios.py.
system: identification
name: identification_staircase
description: barrier gear-motor, staircase of voltage steps on the free motor at 2 kHz (k_t, b_mg, J_mg, tau_c)
experiment: staircase
machine:
  params: barrier/params.yaml
  scale: {k_t: 1.2, R_a: 1.2, J_mg: 1.2, tau_c: 1.2, b_mg: 1.2, L_a: 0.85}
rig:
  sample_time: 0.5e-3
  delay: 1.5e-4
  model: full                  # the free motor with L_a (the realistic data of S2b)
  noise: {current: 0.02, voltage: 0.02, speed: 0.5}
  seed: 5
excitation:
  kind: staircase
  levels: [4, 8, 12, 16, 20, 16, 12, 8, 4, 10, 18, 6]   # V, as S2
  dwell: 0.25                  # s per level (>= 4 tau_m)
estimator: {plant_model: dc_motor_inservice}
criteria:                      # S2b tolerances (second-order data: b 1.5 %, J 7 %); k_t, tau_c: extensions
  - {source: offline, param: k_t, le: 0.01}
  - {source: offline, param: b_mg, le: 0.35}     # with tau_c fitted too, b is weakly excited (std ~15 %)
  - {source: offline, param: J_mg, le: 0.07}
  - {source: offline, param: tau_c, le: 0.05}
  - {source: online, param: k_t, le: 0.01}
  - {source: online, param: R_a, le: 0.02}
