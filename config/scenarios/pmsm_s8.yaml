# PMSM scenario S8 (package unit scenario; chapter (10), Sec. 2.1): Levant's nested r-sliding laws on pure chains
# s^(r) = u, u held over each step and the chain integrated exactly (its Taylor polynomial), 4 s at 8 kHz.
# Batch only; schema and runner: robust_control_ros/pmsm/unit_scenarios.py (`python -m robust_control_ros.pmsm.unit_scenarios pmsm_s8`).
# Prototype figures: r=1 6.3e-4; r=2 7.8e-8 (0.21 s); r=3 7.4e-9 (0.67 s); r=4 8.7e-14 (1.95 s); scaled 1.2e-9 (0.15 s).
system: pmsm_unit
name: pmsm_s8
kind: chain
spec: "chapter (10) nested r-sliding laws, package unit scenario S8"
description: final |s| <= 3 mu alpha tau^r and convergence times of the nested laws r = 1..4 and the time-scaled r = 4
tau: 1.25e-4            # s
duration: 4.0           # s; the final |s| is the max over the last quarter
cases:
  - {name: r1, r: 1, alpha: 5.0, s0: [0.01], mu: 1.0}
  - {name: r2, r: 2, alpha: 5.0, s0: [0.01, 0.0], mu: 1.0, converge_within: 0.3}
  - {name: r3, r: 3, alpha: 3300.0, s0: [0.01, 0.0, 0.0], mu: 1.0, converge_within: 1.0}
  - {name: r4, r: 4, alpha: 50.0, s0: [0.01, 0.0, 0.0, 0.0], mu: 10.0, converge_within: 2.5}
  # time-scaled law (after Levant & Michael 2005): total gain alpha_b * lam_c^r enters the bound
  - {name: r4_scaled, r: 4, alpha: 50.0, lam_c: 11.892, s0: [0.01, 0.0, 0.0, 0.0], mu: 10.0, converge_within: 0.3}
