# Estimator scenario S4 (package scenario after [M]): the salient ch13 PMSM (the motor of the package's PMSM
# plant, config/pmsm/params.yaml) under Mode B with isotropic: false.  8 kHz, PI at 150 Hz with wrong
# decoupling values, i_q* = 3 A, i_d* alternating -2/+1 A.  The initial L_q guess equals L0 = 0.02 H
# (the coupling gate keeps gamma at standstill).  Reference values (prototype, 7 seeds):
# |R| <= 0.07 %, L_d -0.15 ... -0.32 %, L_q +0.08 ... +0.11 %, |Phi| <= 0.02 %.
system: estimation
name: estimation_s4
spec: "[M] decoupling estimator on the salient PMSM of ch13; package scenario S4"
description: salient PMSM (ch13 motor), Mode B with separate L_d and L_q, flux observer
expect: pass
seeds: [0, 1]
experiment:
  kind: pmsm_imposed_speed
  motor: {R: 3.3, L_d: 0.027, L_q: 0.0034, psi: 0.341, p: 3}
  loop: {bandwidth_hz: 150.0, R_c: 3.0, L_dc: 0.025, L_qc: 0.004, psi_c: 0.32}
  sample_time: 1.25e-4
  duration: 4.0
  speed: {final: 0.8*942.5, ramp_time: 1.5}
  references: {i_q: 3.0, i_d_levels: [-2.0, 1.0], dwells: [5.0e-3, 10.0e-3, 20.0e-3]}
  noise: {current: 0.02, speed: 0.3}
  n_sub: 10
estimator:
  plant_model: pmsm_dq
  input_delay_samples: 1
  memory_time: 1.0
  scale: {current: 5.0, voltage: 100.0, coupling: 3000.0}
  initial: {R0: 4.0, L0: 0.02, Phi0: 0.3}
  known: {pole_pairs: 3}
  noise: {current: 0.02, speed: 0.3}
  pmsm: {method: decoupling_iv, isotropic: false}
  flux: {k_app: 2.0e-4, omega_n: 942.5, omega_min_ratio: 0.1, enable_after: 0.5}
runs:
  - {name: online, kind: online}
  - {name: batch, kind: batch, method: iv}
cases:
  - name: nominal
criteria:
  - {metric: rel_error, run: online, param: R_s, window: [3.0, 4.0], le: 0.01}
  - {metric: rel_error, run: online, param: L_d, window: [3.0, 4.0], le: 0.015}
  - {metric: rel_error, run: online, param: L_q, window: [3.0, 4.0], le: 0.01}
  - {metric: rel_error, run: online, param: Phi, window: [3.0, 4.0], le: 0.005}
  - {metric: rel_error, run: batch, param: R_s, le: 0.01}
  - {metric: rel_error, run: batch, param: L_d, le: 0.015}
  - {metric: rel_error, run: batch, param: L_q, le: 0.01}
  - {metric: rel_error, run: batch, param: Phi, le: 0.005}
  - {metric: time_to_status, run: online, status: CONVERGED, le: 2.5}
