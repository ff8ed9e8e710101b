# PMSM scenario S7 (package unit scenario; chapter (20), Sec. 2.1): Levant's robust exact differentiator alone on
# f(t) = sin(omega t), L = omega^(n+1), Levant-2003 gains, pre-update errors |z_i(t_k) - f^(i)(t_k)|.
# Batch only; schema and runner: robust_control_ros/pmsm/unit_scenarios.py (`python -m robust_control_ros.pmsm.unit_scenarios pmsm_s7`).
system: pmsm_unit
name: pmsm_s7
kind: differentiator
spec: "chapter (20) differentiator, package unit scenario S7 and its accuracy table"
description: differentiator accuracy (within 2x of the accuracy table below), convergence before 1.5 s, noise bound
tau: 1.0e-4             # s
omega: 2*pi             # rad/s
accuracy:
  duration: 10.0        # s
  window: [5.0, 10.0]   # s: the accuracy table's max errors are taken here
  table_factor: 2.0     # pass if table / 2 <= max error <= 2 * table, for every z_i
  converge_before: 1.5  # s: after this every error stays below 10x its final max
  cases:                # accuracy table (package's prototype): max|z_i - f^(i)| on the window, i = 0..n
    - {n: 1, discretization: euler, table: [2.3e-6, 1.4e-2]}
    - {n: 1, discretization: taylor, table: [2.3e-6, 1.4e-2]}
    - {n: 2, discretization: euler, table: [2.1e-9, 2.0e-3, 8.8e-2]}
    - {n: 2, discretization: taylor, table: [2.4e-9, 1.8e-5, 1.0e-1]}
    - {n: 3, discretization: euler, table: [1.3e-12, 2.0e-3, 2.5e-2, 0.59]}
    - {n: 3, discretization: taylor, table: [2.4e-12, 2.5e-8, 2.0e-4, 0.89]}
noise:                  # uniform measurement noise |eta| <= eps, fixed seed (package rule)
  duration: 8.0         # s, errors on [5, 8] s
  seed: 7
  factor: 6.0           # pass if max|z_i - f^(i)| <= factor * L^(i/(n+1)) * eps^((n+1-i)/(n+1))
  n: [1, 2, 3]
  discretization: [euler, taylor]
  eps: [1.0e-4, 1.0e-3]
