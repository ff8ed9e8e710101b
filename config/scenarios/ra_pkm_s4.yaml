# RA-PKM scenario S4 (package scenario after chapter Sec. 4.4.3, 4.5): computed-torque control in
# redundant coordinates (chapter (32) with the consistent acceleration v_c), pseudoinverse (27) with the
# max-det pair, no errors.  The path crosses every pair singularity twice (t = 1.513, 5.609 / 3.942, 4.847 /
# 2.276, 3.180 s); the model never changes, only the arithmetic pair of (27) does, 9 times.
# CHECKED values: max EE error 0.0052 mm, max|e_a| 0.0347 mrad, max|c_i| 0.0117 N m, max sample-to-sample
# torque change 8.2e-5 N m, chosen det(A1 A1^T) >= 0.051.  Case ctc_svd: rank-2 truncated SVD instead of (27).
system: ra_pkm
name: ra_pkm_s4
spec: "chapter Sec. 4.4.3, 4.5 (CTC in redundant coordinates), package scenario S4"
description: CTC in redundant coordinates through six pair-singularity crossings
expect: pass
duration: 8.0
reference: {kind: triangle}
controller: {mode: ctc}
cases:
  - name: ctc
  - name: ctc_svd
    controller: {pinv: svd}
criteria:
  - {metric: max_ee_error, case: ctc, le: 1.0e-5}                       # m
  - {metric: max_actuator_error, case: ctc, approx: 3.47e-5, rtol: 0.03}  # rad
  - {metric: max_torque, case: ctc, approx: 0.0117, rtol: 0.03}         # N m
  - {metric: max_torque_jump, case: ctc, le: 1.0e-4}                    # N m: smooth through the crossings
  - {metric: max_null_torque, case: ctc, le: 1.0e-12}                   # N m: antagonism ~0
  - {metric: pair_switches, case: ctc, approx: 9, atol: 0.0}            # pair switches, no torque jump
  - {metric: min_pair_det, case: ctc, ge: 0.05}
  - {metric: torque_difference, case: ctc_svd, against: ctc, le: 1.0e-12}   # (27) = truncated SVD
