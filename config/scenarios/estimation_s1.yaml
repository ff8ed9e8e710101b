# Estimator scenario S1 (package scenario after [BB] Sec. IV-B): DC locked-rotor electrical
# identification of [BB] §IV-B, eq. (10)-(11).  The lab acquisition measures the terminal voltage, so
# input_delay_samples = 0 (a global default of 1 fails S1).  Batch IV gives the pass values
# (LS carries an errors-in-variables bias of L_a of about -0.5 %, informative); online RLS with
# lambda = 1 and p0 = 1e3 must reproduce batch LS.  Schema: robust_control_ros/estimation/scenarios.py.
# Reference values (independent re-run, 200 seeds): R +0.011 +- 0.010 % (max 0.035), L_a LS -0.50 +- 0.18 %, IV
# +0.03 +- 0.18 %, delay 0.1518 +- 0.0026 ms.
system: estimation
name: estimation_s1
spec: "[BB] Sec. IV-B, eq. (10)-(11), locked-rotor test; package scenario S1"
description: DC locked rotor, R_a and L_a by IV on (11), delay diagnostic, online RLS vs batch
expect: pass
seeds: [0, 1, 2]
experiment:
  kind: dc_rig
  setup: locked
  motor: {R_a: 2.0, L_a: 4.0e-3, k_t: 0.08}
  sample_time: 0.5e-3            # s (2 kHz, 20x the 100 Hz controller)
  delay: 1.5e-4                  # s, acquisition delay Delta
  excitation: {kind: random_steps, levels: [2.0, 12.0], dwells: [5.0e-3, 10.0e-3, 20.0e-3], duration: 2.0}
  noise: {current: 0.02, voltage: 0.02}
estimator:
  plant_model: dc_locked_rotor
  input_delay_samples: 0
  scale: {current: 5.0, voltage: 12.0}
  initial: {R0: 3.0, L0: 6.0e-3}
runs:
  - {name: ls, kind: batch, method: ls}
  - {name: iv, kind: batch, method: iv}
  - {name: online, kind: online, estimator: {estimator: rls, memory_time: null, p0: 1.0e3}}
cases:
  - name: delay_0.15ms
  - name: delay_0
    experiment: {delay: 0.0}
  - name: delay_0.45ms
    experiment: {delay: 4.5e-4}
  - name: global_default_d1       # a global default d = 1 fails S1 ...
    note: the measured voltage read with input_delay_samples = 1; the delay scan finds d = 0 again
    estimator: {input_delay_samples: 1}
    runs:
      - {name: ls_d1, kind: batch, method: ls, delay_scan: false}
      - {name: iv_scan, kind: batch, method: iv}
criteria:
  - {metric: rel_error, run: iv, param: R_a, le: 0.003}
  - {metric: rel_error, run: iv, param: L_a, le: 0.02}
  - {metric: abs_error, run: iv, param: delay, le: 3.0e-5}
  - {metric: coverage, run: iv, param: R_a, tol: 0.003, le: 1.0}
  - {metric: coverage, run: iv, param: L_a, tol: 0.02, le: 1.0}
  - {metric: std, run: iv, param: R_a, gt: 0.0}
  - {metric: std, run: iv, param: L_a, gt: 0.0}
  - {metric: rel_error, run: ls, param: R_a, le: 0.003, note: "LS, informative: R meets the same tolerance"}
  - {metric: online_vs_batch, run: online, param: R_a, ref: ls, le: 1.0e-3}
  - {metric: online_vs_batch, run: online, param: L_a, ref: ls, le: 1.0e-3}
  - {metric: selected_delay, run: iv, eq: 0}
  # with d = 1, R is off by about +0.46 % (outside the 0.3 % tolerance) and the delay
  # diagnostic collapses to about 0; the offline delay scan selects d = 0 and flags DELAY_MISMATCH
  - {metric: rel_error, run: ls_d1, param: R_a, ge: 0.003, cases: [global_default_d1]}
  - {metric: abs_error, run: ls_d1, param: delay, ge: 1.0e-4, cases: [global_default_d1]}
  - {metric: selected_delay, run: iv_scan, eq: 0, cases: [global_default_d1]}
  - {metric: has_warning, run: iv_scan, code: DELAY_MISMATCH, eq: 1, cases: [global_default_d1]}
  - {metric: rel_error, run: iv_scan, param: R_a, le: 0.003, cases: [global_default_d1]}
