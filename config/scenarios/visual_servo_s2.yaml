# Visual servo S2 (package scenario S2, S1 variant): frictionless plant (b = 0) at 50 Hz: lightly damped but converging.
# 15 s per set-point (switch at 15 s). Prototype sim and re-run: phi~(4.98) = (0.161, -1.067, 3.858) deg; settle(1 deg)
# (3.5, 5.08, 8.42) / (4.26, 3.92, 6.28) s; residual p-p 0.29 deg at t > 25 s, still decaying.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s2') (check_all for every case).
system: visual_servo
name: visual_servo_s2
spec: "chapter Sec. 4 regulation, package variant S2 (b = 0)"
description: b = 0, 50 Hz, 15 s per set-point
expect: pass
duration: 30.0
frame_rate: 50
n_sub: 20
q0_deg: [10, -100, -110]
reference:
  kind: steps
  steps:
    - {t: 0, phi_d_deg: [-30, -30, -30]}
    - {t: 15, phi_d_deg: [30, 40, 40]}
plant: {friction: 0}
measurement: {mode: ideal}
controller: {preset: chapter}
criteria:
  - {metric: abs_err_end, window: [0, 15], le: 0.1, note: "converges within the 15 s window, deg"}
  - {metric: abs_err_end, window: [15, 30], le: 0.1}
  - {metric: err_end, window: [0, 5], near: [0.161, -1.067, 3.858], tol: 0.02, note: "prototype phi~(4.98), deg"}
  - {metric: settle, threshold_deg: 1.0, window: [0, 15], near: [3.5, 5.08, 8.42], tol: 0.05, note: "ref / re-run, s"}
  - {metric: settle, threshold_deg: 1.0, window: [15, 30], near: [4.26, 3.92, 6.28], tol: 0.05}
