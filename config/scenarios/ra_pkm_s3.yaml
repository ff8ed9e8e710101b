# RA-PKM scenario S3 with S3b, S3c and the energy comparison E (package scenarios after chapter Sec. 3.2-3.3, Table 1).
# PD + antagonism filter c = R c_PD, R = A(A^T A)^-1 A^T built at the estimated configuration (LS kinematics).
# Cases: af = S3 (offsets), pd = S2 (for the comparisons), af_command = S3c (corrected command form (17)-(18)),
# af_unequal / af_command_unequal = S3c with unequal gains K_P = diag(10, 20, 5), K_D = diag(0.4, 0.8, 0.2),
# af_clean / pd_clean = S3b / S1 (no errors).
# CHECKED values: rest |c| ~ 4e-15 (frictionless plant: c in range(A(q_hat)) and A^T(q) c = 0 force c = 0),
# antagonistic part at the TRUE q 8.1e-5 N m in motion, 0 at q_hat; S3 - S2 EE difference 0.0065 mm; rest EE
# error 0.169 mm; E_cu (0.159, 0.160, 0.160) W s vs S2 (4.516, 6.605, 0.734): every motor saves energy
# (qualitative Table 1; ~96 % here, 36-66 % in the chapter: no friction, large offset); the sum of the
# mechanical work is unchanged (~0: rest to rest in a horizontal plane).  S3b - S1 EE difference 1.7e-8 m.
system: ra_pkm
name: ra_pkm_s3
spec: "chapter Sec. 3.2-3.3 (antagonism filter), Table 1; package scenarios S3, S3b, S3c, E"
description: PD + antagonism filter with offsets; command form; no-error twin; energy vs PD
expect: pass
duration: 8.0
reference: {kind: triangle}
plant: {offset: [4.0e-3, 3.0e-3, -2.0e-3]}
controller: {mode: pd_af}
cases:
  - name: af
  - name: pd
    controller: {mode: pd}
  - name: af_command
    controller: {af_form: command}
  - name: af_unequal
    controller: {gains: {pd: {k_p: [10.0, 20.0, 5.0], k_d: [0.4, 0.8, 0.2]}}}
  - name: af_command_unequal
    controller: {af_form: command, gains: {pd: {k_p: [10.0, 20.0, 5.0], k_d: [0.4, 0.8, 0.2]}}}
  - name: af_clean
    plant: {offset: [0.0, 0.0, 0.0]}
  - name: pd_clean
    plant: {offset: [0.0, 0.0, 0.0]}
    controller: {mode: pd}
criteria:
  # S3
  - {metric: rest_torque_norm, case: af, le: 1.0e-6}                     # N m (frictionless)
  - {metric: max_null_torque, case: af, le: 2.0e-4}                      # N m at the true q, in motion
  - {metric: max_null_torque, case: af, approx: 8.1e-5, rtol: 0.03}      # N m, CHECKED value
  - {metric: rest_null_torque, case: af, le: 1.0e-9}                     # N m, ~0 at rest
  - {metric: max_null_torque_est, case: af, le: 1.0e-12}                 # N m at q_hat: ~0 everywhere
  - {metric: ee_difference, case: af, against: pd, le: 2.0e-5}           # m (CHECKED 6.5e-6)
  - {metric: rest_ee_error, case: af, approx: 0.169e-3, rtol: 0.03}      # m, same as S2
  - {metric: max_torque, case: af, approx: 0.0117, rtol: 0.03}           # N m
  # E (Table 1, qualitatively)
  - {metric: copper_energy, case: af, approx: [0.159, 0.160, 0.160], rtol: 0.03}           # W s
  - {metric: torque_squared_integral, case: af, approx: [1.75e-4, 1.75e-4, 1.76e-4], rtol: 0.03}
  - {metric: copper_energy_ratio, case: af, against: pd, lt: 1.0}        # every motor's energy drops
  - {metric: work_sum_difference, case: af, against: pd, le: 1.0e-3}     # W s, mechanical work unchanged
  # S3c: command form = force form (algebraic identity), also with unequal gains
  - {metric: torque_difference, case: af_command, against: af, le: 1.0e-12}
  - {metric: torque_difference, case: af_command_unequal, against: af_unequal, le: 1.0e-12}
  - {metric: max_null_torque_est, case: af_command_unequal, le: 1.0e-12}
  # S3b
  - {metric: ee_difference, case: af_clean, against: pd_clean, le: 1.0e-6}   # m
  - {metric: max_null_torque, case: af_clean, le: 1.0e-12}                   # N m
