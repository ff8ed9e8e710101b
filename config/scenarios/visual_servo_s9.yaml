# Visual servo S9 (package variant S9 of S1): exact reconstruction of features with Gaussian noise sigma = 0.3 px
# (numpy default_rng, seed 0). Ref: torque std (0.017, 0.007, 0.029) V and q std (0.16, 0.07, 0.42) deg for t > 12 s;
# the numbers vary about +-10 % with the seed, so the criteria are bounds ([OURS]: "bounded, no divergence").
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s9') (check_all for every case).
system: visual_servo
name: visual_servo_s9
spec: "chapter Sec. 4 regulation, package variant S9 (0.3 px noise)"
description: exact reconstruction, 0.3 px Gaussian feature noise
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
measurement: {mode: exact, noise: 0.3, seed: 0}
controller: {preset: chapter}
criteria:
  - {metric: abs_true_err_max, window: [12, 15], le: 2.0, note: "[OURS] bounded, deg"}
  - {metric: tau_std, window: [12, 15], le: 0.06, note: "[OURS] 2x the prototype's largest std, V"}
  - {metric: q_std, window: [12, 15], le: 1.0, note: "[OURS] bounded, deg"}
