# Visual servo N1 (chapter Theorem 1): the literal reading g = 9.81 in g_hat AND in the plant (pi7, pi8 x 9.81).
# The package's condition (a) for Theorem 1 (k1_j > 2 sup|g_phi_j|) fails (G3 = 1.793 > k1_3 = 1.75) and
# (30, 40, 40) deg is a saddle of P1: W2 converges to the
# spurious equilibrium phi = (30.00, -17.70, -5.22) deg. Reproduces the package's finding that the
# literal numbers fail Theorem 1.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_n1') (check_all for every case).
system: visual_servo
name: visual_servo_n1
spec: "chapter Theorem 1 with the literal g = 9.81, package scenario N1"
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
  - {metric: abs_err_end, window: [0, 5], le: 0.1, note: "W1 converges (prototype sim (0.004, -0.019, 0.002) deg)"}
  - {metric: phi_end, window: [5, 15], near: [30.0, -17.70, -5.22], tol: 0.2, note: "spurious equilibrium, deg"}
