# PMSM scenario S1 (package scenario after chapter Sec. 2.2.1, Fig. 2): scheme A with the chapter's gains
# (alpha1 = 5, alpha2 = 3300, differentiator (49) 150/160/400), nominal plant, no load, 8 kHz.
# Schema: robust_control_ros/pmsm/scenarios.py (module docstring); read with load_pmsm_scenario('pmsm_s1').
# Reference values (re-run, Euler, pre-update, N_s = 4): emax 2.82e-3 rad, erms 9.36e-4 rad, max|i_d| 6.2e-4 A.
system: pmsm
name: pmsm_s1
spec: "chapter Sec. 2.2.1 (scheme A), Fig. 2, package scenario S1"
description: scheme A, chapter gains, nominal plant, no load
expect: pass
duration: 4.0
tau: 1.25e-4
n_sub: 4
reference: {A: pi/2, omega: pi}
load: {kind: none}
controller:
  scheme: A
  gains: scheme_a_chapter
  tl_comp: false
  torque_estimator: false
  discretization: euler
cases:
  - name: nominal
ros: {tau: 1.0e-3, gains: scheme_a_1khz}   # over ROS 2: the 1 kHz time-scaled preset (docs/performance.md)
criteria:
  - {metric: emax, le: 1.0e-2}       # rad
  - {metric: erms, le: 3.0e-3}       # rad, t >= 0.5 s
  - {metric: id_max, le: 5.0e-3}     # A
