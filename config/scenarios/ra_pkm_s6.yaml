# RA-PKM scenario S6 and S6b (after chapter Sec. 4.2, 4.5): CTC in MINIMAL coordinates q_2 = (q^1, q^2)
# (chapter (20)), for comparison.  EXPECTED FAILURE: the model (6) is singular where the distal links 1 and 2
# are parallel (t = 1.513 and 5.609 s on this path).  torque_limit is raised to 1e4 N m so that the
# unsaturated behaviour shows.
# CHECKED values: cond(J_1) up to 3.6e4 at 1 ms sampling; max|c_i| 5.82 N m at t = 1.515 s (~500x the
# redundant CTC's 0.0117; required >= 10x; the size depends on how close a sample falls to the singular point).
# S6b (offsets): breaks down before the first crossing, |c| > 30 N m from t = 1.344 s, > 5e3 N m at 1.395 s,
# the plant then leaves its workspace (1.397 s).  Required: failure or max |c| > 100 N m.
system: ra_pkm
name: ra_pkm_s6
spec: "chapter Sec. 4.2, 4.5 (CTC in minimal coordinates), package scenarios S6, S6b"
description: minimal-coordinate CTC across its parameterization singularities (expected failure)
expect: failure
duration: 8.0
reference: {kind: triangle}
controller: {mode: ctc_minimal, minimal_pair: [1, 2], torque_limit: 1.0e4}
cases:
  - name: minimal
  - name: minimal_offset
    plant: {offset: [4.0e-3, 3.0e-3, -2.0e-3]}
  - name: redundant
    controller: {mode: ctc}
criteria:
  - {metric: max_cond_J1, case: minimal, window: [1.4, 1.6], gt: 1.0e3}    # near the crossing at 1.513 s
  - {metric: max_cond_J1, case: minimal, window: [5.5, 5.7], gt: 1.0e3}    # near the crossing at 5.609 s
  - {metric: max_torque_ratio, case: minimal, against: redundant, ge: 10.0}  # torque spikes >> S4
  - {metric: max_demand_norm, case: minimal_offset, gt: 100.0, or_failed: true}   # N m, S6b breakdown
