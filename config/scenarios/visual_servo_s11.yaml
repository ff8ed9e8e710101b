# Visual servo S11 (S1 variant): the real camera is rolled by 3 deg about its optical axis; the exact reconstruction
# assumes 0. Informational. Ref / re-run: phi~ at the end (0, -0.75, -0.56) deg; true offset (1.59, -2.09, -3.97) deg.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s11') (check_all for every case).
system: visual_servo
name: visual_servo_s11
spec: "chapter Sec. 4 regulation, package variant S11 (camera roll 3 deg)"
description: camera roll 3 deg in the plant, reconstruction assumes 0
expect: informational
duration: 15.0
frame_rate: 50
n_sub: 20
q0_deg: [10, -100, -110]
reference:
  kind: steps
  steps:
    - {t: 0, phi_d_deg: [-30, -30, -30]}
    - {t: 5, phi_d_deg: [30, 40, 40]}
plant: {camera_roll_deg: 3}
measurement: {mode: exact}
controller: {preset: chapter}
criteria:
  - {metric: err_end, window: [5, 15], near: [0, -0.75, -0.56], tol: 0.02, note: "prototype / re-run, deg"}
  - {metric: true_err_end, window: [5, 15], near: [1.59, -2.09, -3.97], tol: 0.02, note: "re-run, deg"}
