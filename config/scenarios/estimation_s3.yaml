# Estimator scenario S3 (package scenarios S3, S3-F after [M]): Mercorelli's 58 kW tram motor
# ([M] §1.8) at an imposed speed ramp, PI current control at 200 Hz with deliberately wrong decoupling
# (L_c 1 mH, R_c 0.1 Ohm, Phi_c 0.15 Wb), i_q* = 100 A and a -30/+10 A d-axis injection.  Mode B
# (decoupling_iv): RLS warm-up 0.2 s then recursive IV; flux observer (M-50c) at k_app = 2e-5 H and, as a
# second instance, at the chapter's k_app = 2 H.  The sensor noise levels are known to the estimator (the
# package's coupling gate).  Reference values (prototype, 12 seeds): R +0.11 +- 0.25 % (max 0.67), L_d -0.04 +-
# 0.23 % (max 0.41), L_q < 0.01 %, Phi -0.007 +- 0.013 %; +-2 % by 0.83 / 0.66 / 0.20 s; ripple 0.022 % and
# 2.3 %; plain RLS R +5.6 %, L_d -3.6 %.  S3-F: Mode A, the literal scheme, informative.
# Schema: robust_control_ros/estimation/scenarios.py.
system: estimation
name: estimation_s3
spec: "[M] decoupling parameter estimator, tram motor of [M] §1.8; package scenarios S3, S3-F"
description: PMSM Mode B (coupling gain identified, RIV) with flux observer; robustness; Mode A (faithful)
expect: pass
seeds: [0]
experiment:
  kind: pmsm_imposed_speed
  motor: {R: 0.08723, L_d: 0.8e-3, L_q: 0.8e-3, psi: 0.167, p: 22}
  loop: {bandwidth_hz: 200.0, R_c: 0.1, L_dc: 1.0e-3, L_qc: 1.0e-3, psi_c: 0.15}
  sample_time: 1.0e-4
  duration: 4.0
  speed: {final: 1497.5, ramp_time: 1.5}         # rad/s electrical: omega_el = min(t/1.5 s, 1) omega_n
  references: {i_q: 100.0, i_d_levels: [-30.0, 10.0], dwells: [5.0e-3, 10.0e-3, 20.0e-3]}
  noise: {current: 0.5, speed: 0.5}
  n_sub: 10
estimator:
  plant_model: pmsm_dq
  input_delay_samples: 1
  memory_time: 1.0
  p0: 0.1
  warmup_time: 0.2
  scale: {current: 100.0, voltage: 100.0, coupling: 1.5e5}
  initial: {R0: 0.12, L0: 1.0e-3, Phi0: 0.12}
  known: {pole_pairs: 22}
  noise: {current: 0.5, speed: 0.5}
  pmsm: {method: decoupling_iv, isotropic: true}
  flux: {k_app: 2.0e-5, omega_n: 1497.5, omega_min_ratio: 0.1, enable_after: 0.5}
runs:
  - {name: online, kind: online, extra_flux_gains: [2.0]}
  - {name: batch, kind: batch, method: iv}
cases:
  - name: nominal
    seeds: [0, 1]
    runs:
      - {name: online, kind: online, extra_flux_gains: [2.0]}
      - {name: batch, kind: batch, method: iv}
      - {name: rls, kind: online, estimator: {estimator: rls}}
  - name: guess_2mH
    estimator: {initial: {R0: 0.05, L0: 2.0e-3}}
    runs: [{name: online, kind: online}]
  - name: guess_0.4mH
    estimator: {initial: {R0: 0.3, L0: 0.4e-3}}
    runs: [{name: online, kind: online}]
  - name: memory_0.2s
    estimator: {memory_time: 0.2}
    runs: [{name: online, kind: online}]
  - name: memory_inf
    estimator: {memory_time: null}
    runs: [{name: online, kind: online}]
  - name: S3-F
    note: Mode A at 2 % of nominal speed, noise-free (package case S3-F)
    experiment: {speed: {final: 29.95, ramp_time: 1.5}, noise: {current: 0.0, speed: 0.0}}
    estimator: {pmsm: {method: mercorelli_faithful, recover: ie}, estimator: rls, noise: {current: null, speed: null}}
    runs: [{name: online, kind: online}]
  - name: S3-F_nominal_speed
    note: Mode A at nominal speed must not publish implausible values (INVALID or bounded)
    estimator: {pmsm: {method: mercorelli_faithful, recover: ie}, estimator: rls,
                bounds: {R_s: [0.01, 1.0], L_d: [1.0e-4, 1.0e-2]}}
    runs: [{name: online, kind: online}]
criteria:
  # Mode B, nominal and the robustness variants (same limits)
  - {metric: rel_error, run: online, param: R_s, window: [3.0, 4.0], le: 0.015, cases: &modeb [nominal, guess_2mH, guess_0.4mH, memory_0.2s, memory_inf]}
  - {metric: rel_error, run: online, param: L_d, window: [3.0, 4.0], le: 0.015, cases: *modeb}
  - {metric: rel_error, run: online, param: L_q, window: [3.0, 4.0], le: 0.003, cases: *modeb}
  - {metric: rel_error, run: online, param: Phi, window: [3.0, 4.0], le: 0.003, cases: *modeb}
  - {metric: ripple, run: online, param: Phi, window: [3.0, 4.0], le: 0.001, cases: *modeb}
  - {metric: time_to_status, run: online, status: CONVERGED, le: 2.5, cases: *modeb}
  - {metric: time_to_warning, run: online, code: SALIENCY_OR_MODEL_MISMATCH, gt: 4.0, cases: *modeb}
  - {metric: max_rel_error_after, run: online, param: R_s, t_from: 1.5, le: 0.02, cases: [nominal]}
  - {metric: max_rel_error_after, run: online, param: L_d, t_from: 1.5, le: 0.02, cases: [nominal]}
  - {metric: max_rel_error_after, run: online, param: L_q, t_from: 1.5, le: 0.02, cases: [nominal]}
  - {metric: max_rel_error_after, run: online, param: R_s, t_from: 2.5, le: 0.02, cases: [guess_2mH, guess_0.4mH, memory_0.2s, memory_inf],
     note: "variants: the prototype sim reaches +-2 % at 2.2 s for the 0.4 mH guess, so the band starts at the 2.5 s deadline"}
  - {metric: max_rel_error_after, run: online, param: L_d, t_from: 2.5, le: 0.02, cases: [guess_2mH, guess_0.4mH, memory_0.2s, memory_inf]}
  - {metric: extra_flux_rel_error, run: online, k_app: 2.0, window: [3.0, 4.0], le: 0.003, cases: [nominal]}
  - {metric: extra_flux_ripple, run: online, k_app: 2.0, window: [3.0, 4.0], le: 0.04, cases: [nominal]}
  # offline Mode B on the same record: IV, delay scan selects d = 1
  - {metric: rel_error, run: batch, param: R_s, le: 0.015, cases: [nominal]}
  - {metric: rel_error, run: batch, param: L_d, le: 0.015, cases: [nominal]}
  - {metric: rel_error, run: batch, param: L_q, le: 0.003, cases: [nominal]}
  - {metric: rel_error, run: batch, param: Phi, le: 0.003, cases: [nominal]}
  - {metric: selected_delay, run: batch, eq: 1, cases: [nominal]}
  # informative: plain RLS (no instruments) is biased by the closed-loop noise (prototype: R +5.6 %, L_d -3.6 %)
  - {metric: signed_rel_error, run: rls, param: R_s, window: [3.0, 4.0], ge: 0.03, cases: [nominal]}
  - {metric: signed_rel_error, run: rls, param: L_d, window: [3.0, 4.0], le: -0.02, cases: [nominal]}
  # S3-F (informative, Mode A)
  - {metric: rel_error, run: online, param: R_s, window: [3.0, 4.0], le: 0.03, cases: [S3-F]}
  - {metric: rel_error, run: online, param: L_d, window: [3.0, 4.0], le: 0.02, cases: [S3-F]}
  - {metric: published_out_of_bounds, run: online, param: R_s, bounds: [0.01, 1.0], le: 0, cases: [S3-F_nominal_speed]}
  # informative: at nominal speed the literal bootstrapped scheme is far off in R (here about +40 %;
  # the prototype's simulation diverged), which is why Mode B is the default
  - {metric: signed_rel_error, run: online, param: R_s, window: [3.0, 4.0], ge: 0.1, cases: [S3-F_nominal_speed]}
  - {metric: published_out_of_bounds, run: online, param: L_d, bounds: [1.0e-4, 1.0e-2], le: 0, cases: [S3-F_nominal_speed]}
