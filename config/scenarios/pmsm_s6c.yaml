# PMSM scenario S6c (package scenario after chapter Sec. 2.2.2, the chapter's gains (55)-(58)).
# Schema: robust_control_ros/pmsm/scenarios.py (module docstring); read with load_pmsm_scenario('pmsm_s6c').
# EXPECTED FAILURE: scheme B with the chapter's gains (alpha2 = 50, lambda(56) = 2, 1.5, lambda(58) = 25, 25, 33, 500)
# cannot dominate the ~1e5 rad/s^4 sampling residual of A2' at 8 kHz. Passes when the run fails (emax > 0.5 rad or
# divergence). Reference (independent re-run): diverges at 0.06 s (0.04 s with the observer in the loop).
system: pmsm
name: pmsm_s6c
spec: "chapter Sec. 2.2.2 (scheme B, chapter gains), package scenario S6c"
description: scheme B, chapter gains, nominal (expected failure)
expect: failure
duration: 4.0
tau: 1.25e-4
n_sub: 4
reference: {A: pi/2, omega: pi}
load: {kind: none}
controller: {scheme: B, gains: scheme_b_chapter, observer_in_loop: true, discretization: euler}
cases:
  - {name: observer_in_loop}
criteria:
  - {metric: emax, gt: 0.5, or_diverged: true}     # rad
