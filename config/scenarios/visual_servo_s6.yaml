# Visual servo S6 (S1 variant): plant inertia (pi1..pi6 and Jr) x 0.5 and x 2; the controller uses no inertia.
# Ref / re-run: settle(1 deg) <= 1.9 s (x 0.5; re-run 1.82) and <= 3.3 s (x 2; re-run 3.28); |phi~(4.98)| <= 0.034 deg.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s6') (check_all for every case).
system: visual_servo
name: visual_servo_s6
spec: "chapter Sec. 4 regulation, package variant S6 (inertia x 0.5, x 2)"
description: plant inertia x 0.5 and x 2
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
measurement: {mode: ideal}
controller: {preset: chapter}
cases:
  - {name: inertia_x0.5, plant: {inertia_scale: 0.5}}
  - {name: inertia_x2, plant: {inertia_scale: 2.0}}
criteria:
  - {metric: abs_err_end, window: [0, 5], le: 0.1, note: "phi~(4.98), deg"}
  - {metric: abs_err_end, window: [5, 15], le: 0.01, note: "converges"}
  - {metric: abs_err_end, window: [0, 5], le: 0.034, note: "prototype result, deg"}
  - {metric: settle, threshold_deg: 1.0, window: [0, 5], le: 1.9, cases: [inertia_x0.5], note: "prototype result, s"}
  - {metric: settle, threshold_deg: 1.0, window: [5, 15], le: 1.9, cases: [inertia_x0.5]}
  - {metric: settle, threshold_deg: 1.0, window: [0, 5], le: 3.3, cases: [inertia_x2]}
  - {metric: settle, threshold_deg: 1.0, window: [5, 15], le: 3.3, cases: [inertia_x2]}
