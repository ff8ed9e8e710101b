# Visual servo S5b (package variant S5b of S1): payload 0.1 kg at the tip in the plant, nominal controller
# (g_hat from Table 1 a4, a5). The loop settles at the shifted equilibrium psi1(phi~*) = g_hat(phi_d) - g_true(phi_d +
# phi~*) (computed by lyapunov.static_offset), within the package's guaranteed bound
# (lyapunov.static_offset). Prototype sim: phi~(4.98) = [0.004, -6.128, -1.072],
# phi~(14.98) = [0, -8.344, -2.530] deg.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s5b') (check_all for every case).
system: visual_servo
name: visual_servo_s5b
spec: "chapter Sec. 4 regulation, package variant S5b (payload 0.1 kg)"
description: payload 0.1 kg in the plant, nominal controller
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
plant: {payload: 0.1}
measurement: {mode: ideal}
controller: {preset: chapter}
criteria:
  - {metric: static_offset_dev, window: [0, 5], le: 0.15, note: "within +-0.15 deg of lyapunov.static_offset"}
  - {metric: static_offset_dev, window: [5, 15], le: 0.15}
  - {metric: offset_bound_ratio, window: [0, 5], le: 1.0, note: "||phi~|| below the static-offset bound"}
  - {metric: offset_bound_ratio, window: [5, 15], le: 1.0}
  - {metric: err_end, window: [0, 5], near: [0.004, -6.128, -1.072], tol: 0.02, note: "prototype sim, deg"}
  - {metric: err_end, window: [5, 15], near: [0, -8.344, -2.530], tol: 0.02}
