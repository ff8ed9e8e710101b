# RA-PKM scenario S8 (package scenario after chapter Sec. 3.1-3.2): setpoint step of 5 cm from the
# centre, PD vs PD + AF, no errors.  x^d = (0.05, 0) m for t >= 0 (xd^d = xdd^d = 0), 0.5 s, plant at rest at
# x = 0; the estimator starts at x^d(0) and needs a few samples to reach the plant.
# Synchronisation antagonism of a setpoint step: only the second-order P part (the D part needs xd^d != 0).
# CHECKED values: PD |c(0)| = 3.472 N m with 4.6 % of it antagonistic; AF ~0 at the configuration R is built
# at (q_hat); same EE motion within 5.3e-7 m (criterion relaxed to 5e-6 m, the 3-step estimator lags in the
# first samples).
system: ra_pkm
name: ra_pkm_s8
spec: "chapter Sec. 3.1-3.2 (synchronisation antagonism, AF), package scenario S8"
description: 5 cm setpoint step, PD vs PD + antagonism filter
expect: pass
duration: 0.5
reference: {kind: setpoint, x: [0.05, 0.0]}
initial: [0.0, 0.0]
controller: {mode: pd}
cases:
  - name: pd
  - name: af
    controller: {mode: pd_af}
criteria:
  - {metric: null_ratio_start, case: pd, approx: 0.046, rtol: 0.03}
  - {metric: torque_norm_start, case: pd, approx: 3.472, rtol: 0.01}     # N m
  - {metric: null_ratio_start_est, case: af, le: 1.0e-12}                # at q_hat
  - {metric: null_ratio_start, case: af, le: 1.0e-6}                     # at the true q (estimator lag)
  - {metric: ee_difference, case: af, against: pd, le: 5.0e-6}           # m
