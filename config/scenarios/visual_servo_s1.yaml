# Visual servo S1 (chapter Sec. 4, Fig. 6): the main reference a faithful reproduction must pass.
# Chapter gains k1 = (7.65, 2.25, 1.75) V, k2 = (4.35, 1.98, 1.15) rad, alpha = 5, psi argument in rad, g_bar = 1;
# plant RP (b = 0.05 V s/rad), ideal measurement phi = q, 50 frames/s ZOH, RK4 1 ms, w0 = -phi0.
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring);
# run with robust_control_ros.visual_servo.simulate.check('visual_servo_s1').
# Ref (sim): settle(1 deg) W1 (1.82, 2.16, 1.68) s, W2 (2.16, 2.22, 1.72) s; settle(0.1 deg) W1 (3.40, 3.62,
# 2.70), W2 (3.48, 3.36, 2.76) s; phi~(4.98) = (0.006, -0.012, 0.000) deg. The tip leaves the bottom of the image in
# about 30 frames during the transients: counted (frames_outside), not a failure.
system: visual_servo
name: visual_servo_s1
spec: "chapter Sec. 4, Fig. 6 (regulation), package scenario S1"
description: chapter gains, plant RP, ideal phi, 50 Hz; set-points (-30,-30,-30) then (30,40,40) deg at 5 s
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
measurement: {mode: ideal}
controller: {preset: chapter}
# Over ROS 2 (robust-control run visual_servo_s1) the demo goes through the camera image: the plant renders 320x240
# mono8 frames, the feature_tracker finds the marker blobs (sub-pixel centroids) and reconstructs phi exactly; a frame
# without phi gets the controller's safe output g_hat(phi_d) (robust_control_ros/visual_servo/configure.py).
ros: {measurement: {mode: exact, image: true}}
criteria:
  - {metric: tau_at, at: 0.0, near: [-0.7750, 0.8394, 1.0281], tol: 0.001, note: "closed form from psi1 and g_hat"}
  - {metric: tau_at, at: 5.0, near: [1.1505, 0.8094, 0.9246], tol: 0.01}
  - {metric: tau_peak_ratio, window: [0, 5], le: 1.05, note: "max |tau_j| <= 1.05 |tau_j| at the window start"}
  - {metric: tau_peak_ratio, window: [5, 15], le: 1.05}
  - {metric: settle, threshold_deg: 1.0, window: [0, 5], le: 3.0}
  - {metric: settle, threshold_deg: 1.0, window: [5, 15], le: 3.0}
  - {metric: settle, threshold_deg: 0.1, window: [0, 5], le: 4.5}
  - {metric: settle, threshold_deg: 0.1, window: [5, 15], le: 4.5}
  - {metric: abs_err_end, window: [0, 5], le: 0.1, note: "phi~(4.98), deg"}
  - {metric: abs_err_end, window: [5, 15], le: 0.01, note: "phi~(14.98), deg"}
  - {metric: tau_end, window: [5, 15], near: [0, 0.01748, 0.01587], tol: 0.001, note: "= g_hat(phi_d), V"}
  - {metric: tau_end, window: [0, 5], near: [0, 0.04752, 0.04570], tol: 0.001, note: "W1 steady state, V"}
