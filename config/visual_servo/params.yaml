# Visual-servo simulator: reference plant RP, arm geometry, camera, markers.
# Single source of these values: robust_control_ros.visual_servo.params reads this file.
# The chapter gives NO robot or camera-pose data. Every value marked PROPOSED is the package's own;
# only the gravity amplitudes (Table 1 a_phi4, a_phi5) and the camera intrinsics are the chapter's.
# Numbers may be arithmetic strings ("pi/2").

# Reference plant RP in V-units: torque tau in V (the chapter identifies its model with voltage input).
# This V-unit table is normative; the SI "physical story" reproduces it only to 0.6 %.
# Base parameters: M11 = pi1 + pi2 c2^2 + pi3 c23^2 + 2 pi4 c2 c23 + Jr1, M22 = pi5 + 2 pi4 c3 + Jr2,
# M23 = pi6 + pi4 c3, M33 = pi6 + Jr3, g = [0; pi7 c2 + pi8 c23; pi8 c23].
# Check values at q = (10, -100, -110) deg: M11 = 0.0334262, M22 = 0.0301923, M23 = 0.0005212, M33 = 0.0135,
# g = (0, -0.0795194, -0.0791547) V; eig M over all q in [0.01322, 0.04095] V s^2/rad.
arm:
  pi1: 0.00214     # V s^2/rad, I1 + I2a + I3a                         PROPOSED
  pi2: 0.00506     # V s^2/rad, I2t - I2a + m2 lc2^2 + m3 l2^2         PROPOSED
  pi3: 0.00095     # V s^2/rad, I3t - I3a + m3 lc3^2                   PROPOSED
  pi4: 0.00140     # V s^2/rad, m3 l2 lc3                              PROPOSED
  pi5: 0.00615     # V s^2/rad, I2n + I3n + m2 lc2^2 + m3 (l2^2+lc3^2) PROPOSED
  pi6: 0.00100     # V s^2/rad, I3n + m3 lc3^2                         PROPOSED
  pi7: 0.0021      # V, g0 (m2 lc2 + m3 l2) = Table 1 a_phi4 (chapter)
  pi8: 0.0914      # V, g0 m3 lc3           = Table 1 a_phi5 (chapter)
  Jr1: 0.030       # V s^2/rad, reflected rotor inertia                PROPOSED
  Jr2: 0.025       # V s^2/rad                                          PROPOSED
  Jr3: 0.0125      # V s^2/rad                                          PROPOSED
  b1: 0.05         # V s/rad, viscous friction (not in the chapter's model, A24; 0 allowed)  PROPOSED
  b2: 0.05         # V s/rad                                            PROPOSED
  b3: 0.05         # V s/rad                                            PROPOSED

# Geometry and the constants of the payload variant.
geometry:
  d1: 0.20         # m, shoulder height above the base point           PROPOSED
  l2: 0.15         # m, shoulder to elbow                               PROPOSED
  l3: 0.15         # m, elbow to tip                                    PROPOSED
  K_u: 2.0124      # N m/V, actuator gain (converts a payload in kg to V-units)  PROPOSED
  g0: 9.81         # m/s^2

# Fixed camera (eye-to-hand), eq. (8) read as: camera axes c1 = +Y, c2 = +Z, c3 = +X; lens centre at
# robot (D, Y0, Z0); (y, z) = alpha lambda/(lambda - X3) R2(theta) (X1, X2) px from the principal point;
# pixel column u = u0 + y, row v = v0 - z. The principal point sits on a pixel centre (the package's convention).
# Check values: base B = (0, -101.2) px, shoulder S = (0, -9.2) px; calibration pose (90, 0, 0) deg gives
# E = (69.0, -9.2), T = (138.0, -9.2) px.
camera:
  focal_length: 0.009091  # m, lambda = 0.9091 cm (chapter)
  kappa0: 460.0           # px/m, net scale of the robot plane: the chapter's 4.6 px/cm read as in A12 (FIX)
  D: 2.0                  # m, lens to robot plane along X                   PROPOSED
  Y0: 0.0                 # m                                                PROPOSED
  Z0: 0.22                # m, optical axis height                           PROPOSED
  theta: 0.0              # rad, roll about the optical axis (chapter: 0)
  width: 320              # px (chapter)
  height: 240             # px (chapter)
  u0: 160                 # px, principal-point column (a pixel centre)      PROPOSED
  v0: 120                 # px, principal-point row                          PROPOSED
  frame_rate: 50          # frames/s (chapter)

# Markers and the thresholding camera image (mono8, 320x240, row 0 at the top). Two discs of different size so
# that the tracker tells elbow from tip by area; sizes scale with depth like any imaged disc.  All PROPOSED.
markers:
  elbow_radius: 0.009     # m (about 4.1 px in the robot plane)
  tip_radius: 0.0045      # m (about 2.1 px)
  background: 16          # grey level of the plain background
  foreground: 240         # grey level of a marker
  threshold: 128          # grey level above which a pixel belongs to a blob (coverage > 0.5)
  supersample: 4          # sub-samples per pixel side used for anti-aliased edges
  min_area: 3             # px; smaller blobs are sensor specks and are ignored
  max_elongation: 1.3     # eigenvalue ratio of a blob's covariance; a disc gives 1, touching markers about 2.7
  min_area_ratio: 1.6     # elbow/tip area ratio below which the two blobs cannot be told apart (nominal 4)
