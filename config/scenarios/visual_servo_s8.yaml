# Visual servo S8 (package variant S8 of S1): exact reconstruction of integer-pixel features (1 px quantisation, the
# principal point on a pixel centre). A quantisation limit cycle; the package widens the criteria to measured <= 3.5 deg
# and true <= 1.6 deg (they depend on the grid phase). Prototype with this convention: measured (1.24, 0.44, 2.29), true
# (0.60, 0.40, 0.84) deg for t > 12 s; max reconstruction error 5.6 deg near q1 = 0; 29 frames with a feature outside.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s8') (check_all for every case).
system: visual_servo
name: visual_servo_s8
spec: "chapter Sec. 4 regulation, package variant S8 (1 px quantisation)"
description: exact reconstruction, 1 px quantisation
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
measurement: {mode: exact, quant: 1.0}
controller: {preset: chapter}
criteria:
  - {metric: abs_err_max, window: [12, 15], le: 3.5, note: "measured, package tolerance, deg"}
  - {metric: abs_true_err_max, window: [12, 15], le: 1.6, note: "true q - phi_d, package tolerance, deg"}
