# RA-PKM scenario S2 (package scenario after chapter Sec. 3.1, 3.3): decentralised PD with encoder offsets
# dq_a = (+4, +3, -2) mrad.  The PKM settles where A^T(q) c = 0 with c = -K_P (e_a + dq_a): a rest torque that
# is almost purely antagonistic (prestress), in the start window and at the end alike.
# CHECKED values: rest c = (-0.032165, -0.038991, 0.008784) N m (the exact nonlinear equilibrium; linear
# -k_p N dq = (-0.03220, -0.03897, 0.00874)), |eta^T c| = 0.0513 N m, rest EE error 0.169 mm, max null torque
# in motion 0.0516 N m, max|c_i| 0.0477 N m; energy proxy E_cu = (4.516, 6.605, 0.734) W s, int c^2 dt =
# (4.96e-3, 7.25e-3, 8.06e-4) N^2 m^2 s, mechanical work (-0.01064, +0.01093, -0.00033) W s (re-run): motors 1
# and 2 work against each other.
system: ra_pkm
name: ra_pkm_s2
spec: "chapter Sec. 3.1, 3.3 (PD with encoder offsets: prestress), package scenario S2"
description: decentralised PD with encoder offsets (prestress at rest)
expect: pass
duration: 8.0
reference: {kind: triangle}
plant: {offset: [4.0e-3, 3.0e-3, -2.0e-3]}
controller: {mode: pd}
cases:
  - name: pd
criteria:
  - {metric: rest_torque, approx: [-0.03217, -0.03899, 0.00878], rtol: 0.03}                     # N m
  - {metric: rest_torque, window: [0.8, 1.0], approx: [-0.03217, -0.03899, 0.00878], rtol: 0.03}  # start window
  - {metric: rest_torque_prediction_error, le: 0.03}      # vs -K_P (I - A(A^T K_P A)^-1 A^T K_P) dq_a
  - {metric: rest_null_torque, approx: 0.0513, rtol: 0.03}                 # N m
  - {metric: rest_null_fraction, ge: 0.99}                                 # almost all of it antagonistic
  - {metric: rest_ee_error, approx: 0.169e-3, rtol: 0.03}                  # m
  - {metric: max_null_torque, approx: 0.0516, rtol: 0.03}                  # N m
  - {metric: max_torque, approx: 0.0477, rtol: 0.03}                       # N m
  - {metric: copper_energy, approx: [4.516, 6.605, 0.734], rtol: 0.03}     # W s (energy comparison E, chapter Table 1)
  - {metric: torque_squared_integral, approx: [4.96e-3, 7.25e-3, 8.06e-4], rtol: 0.03}   # N^2 m^2 s
  - {metric: mechanical_work, approx: [-0.01064, 0.01093, -0.00033], rtol: 0.05, atol: 1.0e-4}  # W s
