# PMSM scenario S4 (package scenario after chapter Sec. 2.2.1; the package's re-tuned gains).
# Schema: robust_control_ros/pmsm/scenarios.py (module docstring); read with load_pmsm_scenario('pmsm_s4').
# Scheme A, robust time-scaled set: alpha2 = 1e6 TOTAL (alpha_b = 3300, lam_c = 6.7168), differentiator
# 251.98/2121.3/2.2e6 (L = 2e6). Nominal and the 8 sign patterns of (dR, dLd, dLq, dB) = (±0.5, ±0.25, ±0.25, ±0.2).
# Reference (independent re-run): worst emax 2.87e-3 rad, |i_q| <= 3.9 A.
system: pmsm
name: pmsm_s4
spec: "chapter Sec. 2.2.1 (scheme A) with the package's robust gains, package scenario S4"
description: scheme A, robust gains, nominal and 8 R/L/B corners
expect: pass
duration: 4.0
tau: 1.25e-4
n_sub: 4
reference: {A: pi/2, omega: pi}
load: {kind: none}
controller: {scheme: A, gains: scheme_a_robust, discretization: euler}
cases:
  - {name: nominal}
  - {name: "++++", delta: {R: 0.5, Ld: 0.25, Lq: 0.25, B: 0.2}}
  - {name: "----", delta: {R: -0.5, Ld: -0.25, Lq: -0.25, B: -0.2}}
  - {name: "+-+-", delta: {R: 0.5, Ld: -0.25, Lq: 0.25, B: -0.2}}
  - {name: "-+-+", delta: {R: -0.5, Ld: 0.25, Lq: -0.25, B: 0.2}}
  - {name: "++--", delta: {R: 0.5, Ld: 0.25, Lq: -0.25, B: -0.2}}
  - {name: "--++", delta: {R: -0.5, Ld: -0.25, Lq: 0.25, B: 0.2}}
  - {name: "+--+", delta: {R: 0.5, Ld: -0.25, Lq: -0.25, B: 0.2}}
  - {name: "-++-", delta: {R: -0.5, Ld: 0.25, Lq: 0.25, B: -0.2}}
criteria:
  - {metric: emax, le: 1.0e-2}     # rad
  - {metric: iq_max, le: 6.0}      # A, the motor's current limit
