# PMSM scenario S1b (package scenario after chapter Sec. 2.2.1, Fig. 5).
# Schema: robust_control_ros/pmsm/scenarios.py (module docstring); read with load_pmsm_scenario('pmsm_s1b').
# Scheme A, chapter gains, initial position offset theta(0) = 0.05 rad (differentiator z0(0) = s2(0) = 0.05):
# finite-time convergence. Reference value (independent re-run): |e| <= 2.4e-3 rad after 1 s, |e| < 5e-3 after 0.62 s.
system: pmsm
name: pmsm_s1b
spec: "chapter Sec. 2.2.1 (scheme A), Fig. 5 (finite-time convergence), package scenario S1b"
description: scheme A, chapter gains, nominal plant, theta(0) = 0.05 rad
expect: pass
duration: 4.0
tau: 1.25e-4
n_sub: 4
reference: {A: pi/2, omega: pi}
x0: [0.05, 0.0, 0.0, 0.0]
load: {kind: none}
controller: {scheme: A, gains: scheme_a_chapter, discretization: euler}
cases:
  - name: offset_0.05
ros: {tau: 1.0e-3, gains: scheme_a_1khz}   # over ROS 2: the 1 kHz time-scaled preset (docs/performance.md)
criteria:
  - {metric: emax, window: [1.0, 4.0], le: 1.0e-2}    # rad, max |e| over t >= 1 s
