# Estimator scenario S2 (package scenarios S2a/S2b after [BB] Sec. IV-B): the free gear-motor from
# voltage to speed, [BB] eq. (12), b_mg and J_mg with k_t and R_a known.  Plain LS is biased by the noisy
# speed regressor (J about -8 %, informative); IV (3 iterations, simulated-output instruments) and OE meet
# the tolerances.  S2a-Q: speed from a 12-bit encoder differenced at 2 kHz, about 1.25 rad/s of
# MA(1) noise: LS J about -44 %, IV still consistent.  S2b: data with L_a = 4 mH, the first-order model's
# structural bias (J +3.9 % IV, -2.6 % OE, -4.1 % LS).  Schema: robust_control_ros/estimation/scenarios.py.
system: estimation
name: estimation_s2
spec: "[BB] Sec. IV-B, eq. (12), free gear-motor test; package scenarios S2a, S2b, S2a-Q"
description: DC mechanical (12), b_mg and J_mg by LS / IV / OE; encoder variant; second-order data
expect: pass
seeds: [0, 1, 2]
experiment:
  kind: dc_rig
  setup: free
  model: first_order             # L_a -> 0: the model (12) itself
  motor: {R_a: 2.0, L_a: 4.0e-3, k_t: 0.08, J: 2.0e-4, b: 1.0e-3}
  sample_time: 0.5e-3
  delay: 1.5e-4
  excitation: {kind: staircase, levels: [4, 8, 12, 16, 20, 16, 12, 8, 4, 10, 18, 6], dwell: 0.25}
  noise: {speed: 0.5, voltage: 0.02}
estimator:
  plant_model: dc_mechanical
  input_delay_samples: 0
  scale: {voltage: 12.0, speed: 100.0}
  known: {k_t: 0.08, R_a: 2.0}
runs:
  - {name: ls, kind: batch, method: ls}
  - {name: iv, kind: batch, method: iv}
  - {name: oe, kind: batch, method: oe}
cases:
  - name: S2a
  - name: S2a-Q
    note: speed differenced from a 4096-count encoder instead of white noise
    experiment: {noise: {speed: 0.0, voltage: 0.02}, encoder_cpr: 4096}
  - name: S2b
    note: second-order data (L_a = 4 mH, tau_e/tau_m = 1/24)
    experiment: {model: full}
criteria:
  - {metric: rel_error, run: iv, param: b_mg, le: 0.005, cases: [S2a, S2a-Q]}
  - {metric: rel_error, run: iv, param: J_mg, le: 0.025, cases: [S2a]}
  - {metric: rel_error, run: oe, param: b_mg, le: 0.005, cases: [S2a]}
  - {metric: rel_error, run: oe, param: J_mg, le: 0.025, cases: [S2a]}
  - {metric: rel_error, run: iv, param: J_mg, le: 0.06, cases: [S2a-Q]}
  - {metric: coverage, run: iv, param: J_mg, tol: 0.025, le: 1.0, cases: [S2a]}
  - {metric: std, run: oe, param: J_mg, gt: 0.0, cases: [S2a]}
  # informative: the LS bias of the prototype and the re-run (J about -8 % on S2a, -44 % with the encoder)
  - {metric: signed_rel_error, run: ls, param: J_mg, le: -0.05, cases: [S2a]}
  - {metric: signed_rel_error, run: ls, param: J_mg, le: -0.3, cases: [S2a-Q]}
  # S2b: any estimator, b within 1.5 %, J within 7 % (structural bias of the first-order model)
  - {metric: rel_error, run: ls, param: b_mg, le: 0.015, cases: [S2b]}
  - {metric: rel_error, run: iv, param: b_mg, le: 0.015, cases: [S2b]}
  - {metric: rel_error, run: oe, param: b_mg, le: 0.015, cases: [S2b]}
  - {metric: rel_error, run: ls, param: J_mg, le: 0.07, cases: [S2b]}
  - {metric: rel_error, run: iv, param: J_mg, le: 0.07, cases: [S2b]}
  - {metric: rel_error, run: oe, param: J_mg, le: 0.07, cases: [S2b]}
  - {metric: selected_delay, run: iv, eq: 0, cases: [S2a]}
