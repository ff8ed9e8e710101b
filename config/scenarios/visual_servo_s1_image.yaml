# Visual servo S1 through the image path: render -> track -> exact reconstruction (the image-path check).
# The markers are 320x240 mono8 blobs (config/visual_servo/params.yaml markers); the tracker refuses frames where the
# tip leaves the bottom of the frame (~30 frames in S1) or touches the border, or the markers touch.
# On such a frame the reconstruction uses the elbow alone when it is seen (phi1, phi2 solved; phi3 extrapolated and
# kept where the unseen tip would indeed be hidden) or holds the last phi, and re-acquires with a multi-start solve
# ([OURS], see reconstruction.ExactReconstruction). Image path vs ideal S1: settle(1 deg) W1 (1.82, 2.20, 2.48) vs
# (1.82, 2.16, 1.68) s, W2 (2.18, 2.24, 1.72) vs (2.16, 2.22, 1.72) s; true |q - phi_d| at 14.98 s <= 0.009 deg.
# Criteria: those of S1, plus a regression bound on the lost frames ([OURS]; 47 measured).
# Schema: robust_control_ros/visual_servo/scenarios.py (module docstring); run with
# robust_control_ros.visual_servo.simulate.check('visual_servo_s1_image') (check_all for every case).
system: visual_servo
name: visual_servo_s1_image
spec: "chapter Sec. 4, Fig. 6 (regulation), package scenario S1 via the image path"
description: S1 measured through rendered images, blob tracking and the exact reconstruction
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
measurement: {mode: exact, image: true, on_lost: hold, use_elbow: true}
controller: {preset: chapter}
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
  - {metric: frames_lost, le: 60, note: "[OURS] regression bound; 47 measured"}
  - {metric: recon_max, le: 0.1, note: "[OURS] reconstruction error on frames with both markers, deg"}
