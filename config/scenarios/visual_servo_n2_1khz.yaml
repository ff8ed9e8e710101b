# Visual servo N2 at 1 kHz (package scenario N2 at T_s = 1 ms): psi argument in degrees with T_s = 1 ms converges.
# Independent re-run: settle(1 deg) <= 2.1 s, torque peaks (7.29, 2.26, 1.78) V.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_n2_1khz') (check_all for every case).
system: visual_servo
name: visual_servo_n2_1khz
spec: "chapter law (15) with psi in degrees, package scenario N2 (T_s = 1 ms)"
description: psi argument in degrees at 1000 frames/s
expect: pass
duration: 15.0
frame_rate: 1000
n_sub: 1
q0_deg: [10, -100, -110]
reference:
  kind: steps
  steps:
    - {t: 0, phi_d_deg: [-30, -30, -30]}
    - {t: 5, phi_d_deg: [30, 40, 40]}
measurement: {mode: ideal}
controller: {preset: chapter, psi_unit: deg}
criteria:
  - {metric: settle, threshold_deg: 1.0, window: [0, 5], le: 2.15, note: "ref <= 2.1 s; W2 joint 1 is 2.104 s on the 1 ms grid"}
  - {metric: settle, threshold_deg: 1.0, window: [5, 15], le: 2.15}
  - {metric: tau_peak, le: [7.31, 2.28, 1.80], note: "re-run peaks (7.29, 2.26, 1.78) V + 0.02"}
