# Visual servo N2 (chapter (15)): psi argument in degrees at 50 Hz: the loop gain is 57x too high for the frame rate:
# sustained large oscillation with torques near 2 k1 (re-run peaks (14.80, 4.38, 3.46) V). EXPECTED FAILURE: the
# criteria document the non-convergence. The same at 1 kHz converges: visual_servo_n2_1khz.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_n2') (check_all for every case).
system: visual_servo
name: visual_servo_n2
spec: "chapter law (15) with psi in degrees, package scenario N2"
description: psi argument in degrees at 50 Hz (expected failure)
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
measurement: {mode: ideal}
controller: {preset: chapter, psi_unit: deg}
criteria:
  - {metric: abs_err_max, window: [10, 15], reduce: max, gt: 5.0, or_diverged: true, note: "no convergence, deg"}
  - {metric: tau_peak, near: [14.80, 4.38, 3.46], tol: 0.15, or_diverged: true, note: "re-run peaks near 2 k1, V"}
