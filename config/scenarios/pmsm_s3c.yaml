# PMSM scenario S3-c (package scenario after chapter Sec. 2.2.3, Fig. 6).
# Schema: robust_control_ros/pmsm/scenarios.py (module docstring); read with load_pmsm_scenario('pmsm_s3c').
# Scheme A, chapter gains, 0.5 N m load step at 1.0 s, removed at 3.0 s (t_r = 0). Chapter Fig. 6: < 0.1 rad.
# Reference value (independent re-run): emax 7.9e-2 rad (chapter Fig. 6: < 0.1 rad).
system: pmsm
name: pmsm_s3c
spec: "chapter Sec. 2.2.3 (load torque), Fig. 6, package scenario S3-c"
description: scheme A, chapter gains, 0.5 N m load step
expect: pass
duration: 4.0
tau: 1.25e-4
n_sub: 4
reference: {A: pi/2, omega: pi}
load: {kind: step, T_L: 0.5, t_on: 1.0, t_off: 3.0}
controller: {scheme: A, gains: scheme_a_chapter, torque_estimator: true, discretization: euler}
cases:
  - name: nominal
ros: {tau: 1.0e-3, gains: scheme_a_1khz}   # over ROS 2: the 1 kHz time-scaled preset (docs/performance.md)
criteria:
  - {metric: emax, le: 0.2}     # rad
