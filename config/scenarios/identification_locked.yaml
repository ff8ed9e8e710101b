# Identification over ROS 2: the locked-rotor voltage steps of [BB] Sec. IV-B (like
# estimation_s1) on the rig simulator at 2 kHz, recorded into a bag.  The machine is
# the nominal barrier of config/barrier/params.yaml with its gear-motor off by up to 20 % (the unknown
# machine of the end-to-end test); `robust-control identify` fits R_a, L_a from the bag (IV on eq. 11),
# the parameter_estimator node estimates them online (RLS).  Schema:
# robust_control_ros/identification/scenarios.py.
system: identification
name: identification_locked
description: barrier gear-motor, locked-rotor voltage steps at 2 kHz (R_a, L_a)
experiment: locked_rotor
machine:
  params: barrier/params.yaml
  scale: {k_t: 1.2, R_a: 1.2, J_mg: 1.2, tau_c: 1.2, b_mg: 1.2, L_a: 0.85}
rig:
  sample_time: 0.5e-3          # s, 20x the 100 Hz controller
  delay: 1.5e-4                # s, acquisition delay Delta
  noise: {current: 0.02, voltage: 0.02}   # as S1: the locked rotor's encoder reads 0
  seed: 5
excitation:
  kind: random_steps
  levels: [2.0, 10.0]          # V
  dwells: [5.0e-3, 10.0e-3, 20.0e-3]
  duration: 1.0                # s
  seed: 5
estimator: {plant_model: dc_locked_rotor}
criteria:                      # S1 tolerances (IV), and the online RLS on the same data
  - {source: offline, param: R_a, le: 0.003}
  - {source: offline, param: L_a, le: 0.02}
  - {source: online, param: R_a, le: 0.003}
  - {source: online, param: L_a, le: 0.02}
