# PMSM scenario S5 (package scenario after chapter Sec. 2.2.1: the resistance-error limit of scheme A).
# Schema: robust_control_ros/pmsm/scenarios.py (module docstring); read with load_pmsm_scenario('pmsm_s5').
# EXPECTED FAILURE: scheme A with the chapter gains cannot dominate a ±50 % resistance error on this reference
# (mismatch ≈ 1.3e5 |i_q| rad/s^3 >> alpha2 = 3300). The criterion documents the failure: it passes when the
# run fails (emax > 0.5 rad or divergence). Reference (independent re-run): +50 %: 6.02 rad; -50 %: diverges at 0.094 s.
system: pmsm
name: pmsm_s5
spec: "chapter Sec. 2.2.1 (scheme A), resistance error +-50 %, package scenario S5"
description: scheme A, chapter gains, ±50 % R (expected failure)
expect: failure
duration: 4.0
tau: 1.25e-4
n_sub: 4
reference: {A: pi/2, omega: pi}
load: {kind: none}
controller: {scheme: A, gains: scheme_a_chapter, discretization: euler}
cases:
  - {name: R+50, delta: {R: 0.5}}
  - {name: R-50, delta: {R: -0.5}}
criteria:
  - {metric: emax, gt: 0.5, or_diverged: true}     # rad
