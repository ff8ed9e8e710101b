# Visual servo S7 (package variant S7 of S1): exact reconstruction of features quantised to 0.1 px (centroiding),
# y_q = 0.1 round(y / 0.1) from the principal point (a pixel centre), half to even. The package widens the criterion to
# 0.3 deg; an independent re-run puts joint 3 at about 0.2 deg. Prototype: reconstruction rms (0.03, 0.05, 0.10) deg.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s7') (check_all for every case).
system: visual_servo
name: visual_servo_s7
spec: "chapter Sec. 4 regulation, package variant S7 (0.1 px quantisation)"
description: exact reconstruction, 0.1 px quantisation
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
measurement: {mode: exact, quant: 0.1}
controller: {preset: chapter}
criteria:
  - {metric: abs_err_max, window: [12, 15], le: 0.3, note: "package tolerance (prototype 0.25), deg"}
  - {metric: recon_rms, le: [0.06, 0.1, 0.2], note: "[OURS] 2x the prototype's rms (0.03, 0.05, 0.10) deg"}
