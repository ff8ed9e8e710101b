# PMSM scenario S3-b (package scenario after chapter Sec. 2.2.3, Fig. 12).
# Schema: robust_control_ros/pmsm/scenarios.py (module docstring); read with load_pmsm_scenario('pmsm_s3b').
# As S3-a with the load estimate fed forward (A20 - k3 T_l_hat / J, estimator (62)-(66)).
# Reference (independent re-run): emax 2.7e-2 rad, plateau bias 1.3e-4 N m, ripple 0.074 N m.
system: pmsm
name: pmsm_s3b
spec: "chapter Sec. 2.2.3 (load torque), Fig. 12, package scenario S3-b"
description: scheme A, chapter gains, 2 N m trapezoid load, feed-forward on
expect: pass
duration: 4.0
tau: 1.25e-4
n_sub: 4
reference: {A: pi/2, omega: pi}
load: {kind: trapezoid, T_L: 2.0, t_on: 1.0, t_off: 3.0, t_r: 0.5}
controller: {scheme: A, gains: scheme_a_chapter, tl_comp: true, torque_estimator: true, discretization: euler}
cases:
  - name: nominal
ros: {tau: 1.0e-3, gains: scheme_a_1khz}   # over ROS 2: the 1 kHz time-scaled preset (docs/performance.md)
criteria:
  - {metric: emax, le: 0.1}                                # rad
  - {metric: tl_bias, window: [1.75, 3.0], le: 0.02}       # N m, |mean(T_l_hat - T_l)| on the plateau
  - {metric: tl_err_max, window: [1.75, 3.0], le: 0.15}    # N m, max |T_l_hat - T_l| on the plateau
