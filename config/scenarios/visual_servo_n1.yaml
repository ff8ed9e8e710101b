# Visual servo N1 (spec §9 N1, §7.3, A2): the literal reading g = 9.81 in g_hat AND in the plant (pi7, pi8 x 9.81).
# Condition (a) of §7.2 fails (G3 = 1.793 > k1_3 = 1.75) and (30, 40, 40) deg is a saddle of P1: W2 converges to the
# spurious equilibrium phi = (30.00, -17.70, -5.22) deg. Reproduces the §7.3 claim that the literal numbers fail.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_n1') (check_all for every case).
system: visual_servo
name: visual_servo_n1
spec: "§9 N1"
description: literal g_bar = 9.81 in plant and controller; W2 ends at the spurious equilibrium
expect: failure
duration: 15.0
frame_rate: 50
n_sub: 20
q0_deg: [10, -100, -110]
reference:
  kind: steps
  steps:
    - {t: 0, phi_d_deg: [-30, -30, -30]}
    - {t: 5, phi_d_deg: [30, 40, 40]}
plant: {gravity_scale: 9.81}
measurement: {mode: ideal}
controller: {preset: chapter, g_bar: 9.81}
criteria:
  - {metric: abs_err_end, window: [0, 5], le: 0.1, note: "W1 converges (spec (0.004, -0.019, 0.002) deg)"}
  - {metric: phi_end, window: [5, 15], near: [30.0, -17.70, -5.22], tol: 0.2, note: "spurious equilibrium, deg"}
