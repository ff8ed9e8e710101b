# Visual servo S4a (package variant S4a of S1): frame rate 30 Hz, RK4 with 20 equal sub-steps per frame, set-point
# switch by frame index. Pass criteria "as S1", plus the prototype's settle result.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s4a') (check_all for every case).
system: visual_servo
name: visual_servo_s4a
spec: "chapter Sec. 4 regulation, package variant S4a (30 frames/s)"
description: S1 at 30 frames/s
expect: pass
duration: 15.0
frame_rate: 30
n_sub: 20
q0_deg: [10, -100, -110]
reference:
  kind: steps
  steps:
    - {t: 0, phi_d_deg: [-30, -30, -30]}
    - {t: 5, phi_d_deg: [30, 40, 40]}
measurement: {mode: ideal}
controller: {preset: chapter}
criteria:
  - {metric: tau_at, at: 0.0, near: [-0.7750, 0.8394, 1.0281], tol: 0.001, note: "closed form from psi1 and g_hat"}
  - {metric: tau_at, at: 5.0, near: [1.1505, 0.8094, 0.9246], tol: 0.01}
  - {metric: tau_peak_ratio, window: [0, 5], le: 1.05, note: "max |tau_j| <= 1.05 |tau_j| at the window start"}
  - {metric: tau_peak_ratio, window: [5, 15], le: 1.05}
  - {metric: settle, threshold_deg: 1.0, window: [0, 5], le: 3.0}
  - {metric: settle, threshold_deg: 1.0, window: [5, 15], le: 3.0}
  - {metric: settle, threshold_deg: 0.1, window: [0, 5], le: 4.5}
  - {metric: settle, threshold_deg: 0.1, window: [5, 15], le: 4.5}
  - {metric: abs_err_end, window: [0, 5], le: 0.1, note: "phi~(4.98), deg"}
  - {metric: abs_err_end, window: [5, 15], le: 0.01, note: "phi~(14.98), deg"}
  - {metric: tau_end, window: [5, 15], near: [0, 0.01748, 0.01587], tol: 0.001, note: "= g_hat(phi_d), V"}
  - {metric: tau_end, window: [0, 5], near: [0, 0.04752, 0.04570], tol: 0.001, note: "W1 steady state, V"}
  - {metric: settle, threshold_deg: 1.0, window: [0, 5], le: 2.6, note: "ref settle(1 deg) <= 2.6 s (re-run 2.57)"}
  - {metric: settle, threshold_deg: 1.0, window: [5, 15], le: 2.6}
