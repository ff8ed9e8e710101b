# Visual servo S0 (package scenario; chapter Theorem 1): the theorem check in continuous time. Plant RP with b = 0,
# phi = q, continuous law (15) and filter (18) integrated together (DOP853, rtol 1e-11), output on a 1 ms grid.
# Ref: phi~(4.99) = (-0.014, -0.219, 0.082) deg; settle(1 deg) (2.69, 3.74, 3.25) / (3.11, 2.97, 2.54) s (re-run:
# (2.70, 3.75, 3.26) / (3.12, 2.98, 2.55) on a 1e-4 s grid); V non-increasing in each window (re-run: max step -2e-12).
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s0') (check_all for every case).
system: visual_servo
name: visual_servo_s0
spec: "chapter Theorem 1 in continuous time, package scenario S0"
description: continuous time, b = 0, ideal phi, continuous controller; Lyapunov V non-increasing
expect: pass
time: continuous
duration: 15.0
frame_rate: 1000
q0_deg: [10, -100, -110]
reference:
  kind: steps
  steps:
    - {t: 0, phi_d_deg: [-30, -30, -30]}
    - {t: 5, phi_d_deg: [30, 40, 40]}
plant: {friction: 0}
measurement: {mode: ideal}
controller: {preset: chapter}
criteria:
  - {metric: abs_err_end, window: [0, 5], le: 0.5, note: "phi~(4.99), deg"}
  - {metric: abs_err_end, window: [5, 15], le: 0.01, note: "phi~(15), deg"}
  - {metric: settle, threshold_deg: 1.0, window: [0, 5], near: [2.70, 3.75, 3.26], tol: 0.03, note: "re-run values"}
  - {metric: settle, threshold_deg: 1.0, window: [5, 15], near: [3.12, 2.98, 2.55], tol: 0.03, note: "re-run values"}
  - {metric: v_max_increase, le: 1.0e-9, note: "V non-increasing within each window, V rad"}
