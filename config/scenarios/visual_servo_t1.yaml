# Visual servo T1 (package scenario T1): tracking stand-in for the chapter's unspecified Fig. 7 figure,
# phi_d(t) = (30, 10 + 20 sin(2 pi t/P), 30 + 20 cos(2 pi t/P)) deg, q(0) = phi_d(0), run length 4P, statistics over
# [P, 4P]. Informational only (no theory for tracking in the chapter). Ref: P = 8 s: max |phi~| (0, 4.83, 4.24) deg,
# rms (0, 3.30, 2.94) deg; P = 16 s: max (0, 2.48, 2.22) deg.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_t1') (check_all for every case).
system: visual_servo
name: visual_servo_t1
spec: "chapter Sec. 4, Fig. 7 (tracking), package scenario T1"
description: harmonic image-space trajectory, P = 8 s and 16 s
expect: informational
duration: 32.0
frame_rate: 50
n_sub: 20
q0_deg: [30, 10, 50]
reference: {kind: harmonic, center_deg: [30, 10, 30], sin_deg: [0, 20, 0], cos_deg: [0, 0, 20], period: 8}
measurement: {mode: ideal}
controller: {preset: chapter}
cases:
  - {name: P8}
  - {name: P16, duration: 64.0, reference: {period: 16}}
criteria:
  - {metric: abs_err_max, window: [8, 32], near: [0, 4.83, 4.24], tol: 0.05, cases: [P8], note: "prototype sim, deg"}
  - {metric: err_rms, window: [8, 32], near: [0, 3.30, 2.94], tol: 0.05, cases: [P8], note: "prototype sim, deg"}
  - {metric: abs_err_max, window: [16, 64], near: [0, 2.48, 2.22], tol: 0.05, cases: [P16], note: "prototype sim, deg"}
