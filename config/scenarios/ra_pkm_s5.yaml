# RA-PKM scenario S5 (package scenario after chapter Sec. 4.5): CTC in redundant coordinates with encoder offsets.
# A minimum-norm law outputs c in range(A(q_hat)); at rest A^T(q) c = 0 forces c = 0 in this rigid,
# frictionless plant, so the chapter's non-zero CTC rest torques cannot be reproduced by offsets alone.
# CHECKED values: rest |c| 5e-10 N m, rest EE error 0.169 mm, max EE error 1.180 mm.
system: ra_pkm
name: ra_pkm_s5
spec: "chapter Sec. 4.5 (CTC with encoder offsets), package scenario S5"
description: CTC in redundant coordinates with encoder offsets
expect: pass
duration: 8.0
reference: {kind: triangle}
plant: {offset: [4.0e-3, 3.0e-3, -2.0e-3]}
controller: {mode: ctc}
cases:
  - name: ctc
criteria:
  - {metric: rest_torque_norm, le: 1.0e-6}                   # N m
  - {metric: rest_ee_error, approx: 0.169e-3, rtol: 0.03}    # m
  - {metric: max_ee_error, approx: 1.18e-3, rtol: 0.03}      # m
  - {metric: max_torque, le: 0.05}                           # N m: bounded
  - {metric: max_torque_jump, le: 1.0e-4}                    # N m: smooth
