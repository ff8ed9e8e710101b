# Gains of the image-space regulator, law (15) with the filter (18) of the chapter.
# Read by robust_control_ros.visual_servo.params.load_gains(name). Numbers may be arithmetic strings.
# psi_ij(x) = (2 k1_j / pi) atan(x / k2_j); slope at 0: (1.1196, 0.7234, 0.9688) V/rad for the chapter's gains.
# Torque bound |tau_j| < 2 k1_j + |g_hat_j| < (15.30, 4.59, 3.59) V.
presets:
  chapter:
    description: the chapter's experiment (Section 4), psi argument in rad, g_bar = 1
    k1: [7.65, 2.25, 1.75]    # V, psi_1 amplitude (chapter)
    k2: [4.35, 1.98, 1.15]    # rad, psi_1 shape (chapter)
    # k1_z, k2_z: psi_2 gains; the chapter gives one set for both (A4), so they default to k1, k2.
    alpha: 5.0                # 1/s, filter (18) (chapter)
    a4: 0.0021                # Table 1 a_phi4 (chapter)
    a5: 0.0914                # Table 1 a_phi5 (chapter)
    g_bar: 1.0                # multiplies a4, a5 in g_hat (A2: 1 = a4, a5 already in V; 9.81 = literal, N1)
    psi_unit: rad             # unit of the sigmoid argument (A3; deg only for N2)
    filter: zoh               # zoh: exact ZOH discretisation of (18); euler: forward Euler
