# Visual servo S3 (package variant S3 of S1): one frame of latency. The controller gets phi_(k-1) (phi_0 at k = 0), the
# filter is fed the delayed phi and phi~ is reported from it. Ref: settle(1 deg) W1 (3.04, 3.08, 3.78), W2 (3.78,
# 2.76, 3.30) s; phi~(4.98) = (0.15, -0.14, 0.33) deg.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s3') (check_all for every case).
system: visual_servo
name: visual_servo_s3
spec: "chapter Sec. 4 regulation, package variant S3 (one frame latency)"
description: S1 with 1 frame latency
expect: pass
duration: 15.0
frame_rate: 50
n_sub: 20
q0_deg: [10, -100, -110]
reference:
  kind: steps
  steps:
    - {t: 0, phi_d_deg: [-30, -30, -30]}
    - {t: 5, phi_d_deg: [30, 40, 40]}
measurement: {mode: ideal, delay: 1}
controller: {preset: chapter}
criteria:
  - {metric: abs_err_end, window: [0, 5], le: 0.6, note: "phi~(4.98), deg"}
  - {metric: abs_err_end, window: [5, 15], le: 0.02, note: "phi~(14.98), deg"}
  - {metric: settle, threshold_deg: 1.0, window: [0, 5], near: [3.04, 3.08, 3.78], tol: 0.03, note: "prototype sim, s"}
  - {metric: settle, threshold_deg: 1.0, window: [5, 15], near: [3.78, 2.76, 3.30], tol: 0.03}
