# Visual servo S10 (S1 variant): the chapter-like affine (weak-perspective) reconstruction. Informational:
# perspective biases phi, so the arm settles away from phi_d. Prototype: phi~ at the end (0, -2.35, -1.75) deg; true
# q - phi_d = (-5.3, -4.2, -15.6) deg.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s10') (check_all for every case).
system: visual_servo
name: visual_servo_s10
spec: "chapter Sec. 2.3-2.4 affine camera reading, package variant S10"
description: affine (chapter-like) reconstruction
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
measurement: {mode: affine}
controller: {preset: chapter}
criteria:
  - {metric: err_end, window: [5, 15], near: [0, -2.35, -1.75], tol: 0.05, note: "prototype sim, deg"}
  - {metric: true_err_end, window: [5, 15], near: [-5.3, -4.2, -15.6], tol: 0.1, note: "prototype sim, deg"}
