# Estimator scenario S5 (package scenarios S5.1-S5.7): negative and robustness
# tests.  Each case starts from S1 (DC locked rotor) or S3 (PMSM Mode B) with `from:` and changes what the
# test is about; bad samples must be rejected and counted, estimates held and flagged, never corrupted.
# S5.7: with the measured terminal voltage zero-current
# intervals satisfy the model and must not be rejected; with the commanded voltage they must be.
# Schema: robust_control_ros/estimation/scenarios.py.
system: estimation
name: estimation_s5
spec: "package robustness scenarios S5.1-S5.7 on [BB] Sec. IV-B and [M] data"
description: no excitation, constant voltage, NaN, dropped samples, saturation, misalignment, zero current
expect: pass
seeds: [0]
experiment:
  kind: dc_rig
  setup: locked
  motor: {R_a: 2.0, L_a: 4.0e-3, k_t: 0.08}
  sample_time: 0.5e-3
  delay: 1.5e-4
  excitation: {kind: random_steps, levels: [2.0, 12.0], dwells: [5.0e-3, 10.0e-3, 20.0e-3], duration: 2.0}
  noise: {current: 0.02, voltage: 0.02}
estimator: {plant_model: dc_locked_rotor}
runs:
  - {name: iv, kind: batch, method: iv}
cases:
  # S5.1 S3 with i_d* = 0: POOR_EXCITATION and NO_D_AXIS_EXCITATION within 0.5 s, never CONVERGED
  - name: no_d_excitation
    from: estimation_s3
    experiment: {references: {i_d_levels: [0.0]}}
    runs: [{name: online, kind: online}]
  # S5.2 constant voltage in S1 (steady state, noise-free voltage): pe_min_eig = 0, POOR_EXCITATION, no NaN
  - name: constant_voltage
    from: estimation_s1
    experiment: {excitation: {kind: constant, level: 6.0, duration: 2.0}, discard: 0.1,
                 noise: {current: 0.02, voltage: 0.0}}
    runs: [{name: online, kind: online, estimator: {estimator: rls, memory_time: null, p0: 1.0e3}},
           {name: ls, kind: batch, method: ls}]
  # S5.3 NaN in 1 % of the samples (one field)
  - name: nan_s1
    from: estimation_s1
    corrupt: {kind: nan, fraction: 0.01, field: current}
    runs: &dc_runs [{name: iv, kind: batch, method: iv},
                    {name: online, kind: online, estimator: {estimator: rls, memory_time: null, p0: 1.0e3}}]
  - name: nan_s3
    from: estimation_s3
    corrupt: {kind: nan, fraction: 0.01, field: i_d}
    runs: &pmsm_runs [{name: online, kind: online}, {name: batch, kind: batch, method: iv}]
  # S5.4 1 % of the samples dropped (sequence gaps): counters, one segment per gap, tolerances
  - name: drop_s1
    from: estimation_s1
    corrupt: {kind: drop, fraction: 0.01}
    runs: *dc_runs
  - name: drop_s3
    from: estimation_s3
    corrupt: {kind: drop, fraction: 0.01}
    runs: *pmsm_runs
  # out-of-order samples (adjacent pairs swapped): dropped and counted
  - name: shuffle_s1
    from: estimation_s1
    corrupt: {kind: shuffle, fraction: 0.005}
    runs: *dc_runs
  # S5.5 2 % of the logged S3 voltages +20 % with VOLTAGE_SATURATED: every row using them excluded
  - name: saturate_s3
    from: estimation_s3
    corrupt: {kind: saturate, fraction: 0.02, field: u_d, gain: 1.2}
    runs: *pmsm_runs
  # S5.6 S3 fed with d = 0: the delay scan selects d = 1 and raises DELAY_MISMATCH
  - name: misaligned_s3
    from: estimation_s3
    estimator: {input_delay_samples: 0}
    runs: [{name: batch, kind: batch, method: iv}, {name: online, kind: online}]
  # S5.7 unidirectional driver, 10 % of the record commanded off (current clamped at 0)
  - name: zero_current_measured
    from: estimation_s1
    experiment: {driver: unidirectional, excitation: {kind: random_steps, levels: [2.0, 12.0],
                 dwells: [5.0e-3, 10.0e-3, 20.0e-3], duration: 2.0, off_fraction: 0.1}}
    estimator: {voltage_source: measured}
    runs: *dc_runs
  - name: zero_current_commanded
    from: estimation_s1
    experiment: {driver: unidirectional, voltage_channel: commanded,
                 excitation: {kind: random_steps, levels: [2.0, 12.0], dwells: [5.0e-3, 10.0e-3, 20.0e-3],
                              duration: 2.0, off_fraction: 0.1}}
    estimator: {voltage_source: commanded}
    runs: *dc_runs
  - name: zero_current_commanded_no_rule
    note: "the commanded voltage without the zero-current rule: the freewheel samples bias L_a"
    from: estimation_s1
    experiment: {driver: unidirectional, voltage_channel: commanded,
                 excitation: {kind: random_steps, levels: [2.0, 12.0], dwells: [5.0e-3, 10.0e-3, 20.0e-3],
                              duration: 2.0, off_fraction: 0.1}}
    estimator: {voltage_source: measured}
    runs: [{name: iv, kind: batch, method: iv}]
criteria:
  # S5.1
  - {metric: time_to_warning, run: online, code: POOR_EXCITATION, le: 0.5, cases: [no_d_excitation]}
  - {metric: time_to_warning, run: online, code: NO_D_AXIS_EXCITATION, le: 0.5, cases: [no_d_excitation]}
  - {metric: status_count, run: online, status: CONVERGED, eq: 0, cases: [no_d_excitation]}
  # S5.2
  - {metric: pe_min_eig, run: online, eq: 0, cases: [constant_voltage]}
  - {metric: time_to_warning, run: online, code: POOR_EXCITATION, le: 0.5, cases: [constant_voltage]}
  - {metric: status_count, run: online, status: CONVERGED, eq: 0, cases: [constant_voltage]}
  - {metric: nonfinite_outputs, run: online, eq: 0, cases: [constant_voltage]}
  - {metric: has_warning, run: ls, code: POOR_EXCITATION, eq: 1, cases: [constant_voltage]}
  # S5.3, S5.4, out of order: counters match and the S1 / S3 tolerances hold
  - {metric: counter_mismatch, run: online, code: NONFINITE_INPUT, eq: 0, cases: [nan_s1, nan_s3]}
  - {metric: counter_mismatch, run: iv, code: NONFINITE_INPUT, eq: 0, cases: [nan_s1]}
  - {metric: counter_mismatch, run: batch, code: NONFINITE_INPUT, eq: 0, cases: [nan_s3]}
  - {metric: counter_mismatch, run: online, code: GAP, eq: 0, cases: [drop_s1, drop_s3, shuffle_s1]}
  - {metric: counter_mismatch, run: iv, code: GAP, eq: 0, cases: [drop_s1, shuffle_s1]}
  - {metric: counter_mismatch, run: online, code: OUT_OF_ORDER, eq: 0, cases: [shuffle_s1]}
  - {metric: counter_mismatch, run: iv, code: OUT_OF_ORDER, eq: 0, cases: [shuffle_s1]}
  - {metric: segments_mismatch, run: iv, eq: 0, cases: [drop_s1]}
  - {metric: segments_mismatch, run: batch, eq: 0, cases: [drop_s3]}
  - {metric: rel_error, run: iv, param: R_a, le: 0.003, cases: &s1cases [nan_s1, drop_s1, shuffle_s1, zero_current_measured, zero_current_commanded]}
  - {metric: rel_error, run: iv, param: L_a, le: 0.02, cases: *s1cases}
  - {metric: rel_error, run: online, param: R_a, le: 0.003, cases: *s1cases}
  - {metric: rel_error, run: online, param: L_a, le: 0.02, cases: *s1cases}
  - {metric: rel_error, run: online, param: R_s, window: [3.0, 4.0], le: 0.015, cases: &s3cases [nan_s3, drop_s3, saturate_s3]}
  - {metric: rel_error, run: online, param: L_d, window: [3.0, 4.0], le: 0.015, cases: *s3cases}
  - {metric: rel_error, run: online, param: L_q, window: [3.0, 4.0], le: 0.003, cases: *s3cases}
  - {metric: rel_error, run: online, param: Phi, window: [3.0, 4.0], le: 0.003, cases: *s3cases}
  - {metric: rel_error, run: batch, param: R_s, le: 0.015, cases: *s3cases}
  - {metric: rel_error, run: batch, param: L_d, le: 0.015, cases: *s3cases}
  # S5.5
  - {metric: counter_mismatch, run: online, code: SATURATION, eq: 0, cases: [saturate_s3]}
  - {metric: corrupted_rows_used, run: batch, eq: 0, cases: [saturate_s3]}
  # S5.6
  - {metric: selected_delay, run: batch, eq: 1, cases: [misaligned_s3]}
  - {metric: has_warning, run: batch, code: DELAY_MISMATCH, eq: 1, cases: [misaligned_s3]}
  - {metric: rel_error, run: batch, param: R_s, le: 0.015, cases: [misaligned_s3]}
  # online with the wrong d: L_d about -20 % (batch R about -29 %, prototype -30 %); the isotropy check flags it
  - {metric: signed_rel_error, run: online, param: L_d, window: [3.0, 4.0], le: -0.1, cases: [misaligned_s3]}
  - {metric: has_warning, run: online, code: SALIENCY_OR_MODEL_MISMATCH, eq: 1, cases: [misaligned_s3]}
  # S5.7
  - {metric: counter, run: online, code: ZERO_CURRENT, eq: 0, cases: [zero_current_measured]}
  - {metric: counter, run: iv, code: ZERO_CURRENT, eq: 0, cases: [zero_current_measured]}
  - {metric: counter, run: online, code: ZERO_CURRENT, gt: 0, cases: [zero_current_commanded]}
  - {metric: counter, run: iv, code: ZERO_CURRENT, gt: 0, cases: [zero_current_commanded]}
  - {metric: rel_error, run: iv, param: L_a, ge: 0.01, cases: [zero_current_commanded_no_rule],
     note: "informative: about 3 % without the rule against 0.3 % with it"}
