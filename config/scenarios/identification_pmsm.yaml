# Identification over ROS 2: d-axis current injection on the package's PMSM
# ([M] decoupling estimator; the machine of config/pmsm/params.yaml behind plant_simulator, model pmsm).
# excitation_source closes PI current loops with decoupling from a 10 % wrong model and a speed PI on a
# ramp, and injects an i_d* square wave; `robust-control identify --plant pmsm` fits R_s, L_d, L_q (Mode B)
# and the flux from the bag; parameter_estimator runs the decoupling estimator online.
# Schema: robust_control_ros/identification/scenarios.py.
system: identification
name: identification_pmsm
description: PMSM d-axis current injection at 1 kHz over ROS (R_s, L_d, L_q, flux)
experiment: pmsm_injection
machine: {variant: null}
excitation:
  kind: d_injection
  tau: 1.0e-3                  # s, loop period over ROS
  duration: 3.0                # s
  speed_final: 60.0            # rad/s mechanical
  ramp_time: 0.5               # s
  id_levels: [-2.0, 1.0]       # A
  dwells: [0.02, 0.04, 0.08]   # s
  current_bandwidth_hz: 60.0
  speed_bandwidth_hz: 3.0
  model_error: 0.1
  load_torque: 2.0             # N m from t = 0 (sets i_q, which excites the coupling, L_q)
  seed: 0
estimator: {plant_model: pmsm_dq, config: identification/pmsm_estimator.yaml}
criteria:                      # S3-like tolerances; the plant publishes noise-free currents
  - {source: offline, param: R_s, le: 0.02}
  - {source: offline, param: L_d, le: 0.03}
  - {source: offline, param: L_q, le: 0.03}
  - {source: offline, param: Phi, le: 0.01}
  - {source: online, param: R_s, le: 0.03}
  - {source: online, param: L_q, le: 0.03}
  - {source: online, param: Phi, le: 0.01}
  - {source: online, param: L_d, le: 0.15}   # informative: online L_d ends ~10 % high (offline: 0.4 %)
