# Boom barrier: settings of the LMI design of the PD gains (spec boom_barrier.md §5, paper eq. 31-38).
# Read by robust_control_ros.barrier.lmi.default_lmi_settings(); the loader of the section below is
# lmi_settings_from_mapping(mapping, where='lmi').  The disk radius rho of the pole region is part of
# the parameter set (params.yaml, `rho`), not of this file.  Angles may be written "pi/6".
lmi:
  # Strict LMIs F < 0 are imposed as F <= -strictness_margin * I (§5.2).
  strictness_margin: 1.0e-7

  # Robust variant (§5.3): none | paper (eq. 38: vertex stability only) | full (every LMI of (36)
  # at every vertex, common W and X).  Polytope of Remark 2: a22 -> (1 +- a22) a22, b2 -> (1 +- b2) b2.
  robust: paper
  vertex_spread:
    a22: 0.2
    b2: 0.2

  # Conditioning (§5.4): the LMIs are solved for e = S e~ with S = diag(state) and for the disturbance
  # input w~ = w / disturbance; K and gamma are mapped back.  Same gains, fewer inaccurate statuses.
  scaling:
    enabled: true
    state: [1.0, 10.0]
    disturbance: 1.0e-3

  # Proposition-3 check after every solve (§5.5 with review correction 5).
  prop3:
    accept_inaccurate: true      # accept CLARABEL's optimal_inaccurate if every check below passes
    lmi_residual: 1.0e-6         # max eig of each LMI block <= lmi_residual * max(1, ||block||_2)
    region: 1.0e-6               # slack of Re < -alpha, |lambda| < rho (rad/s) and zeta >= cos(theta)
    hinf: 1.0e-6                 # relative slack of the true H-infinity norm against gamma

  # Operating points of §6 (the paper's "coloured dots" of Fig. 10), rad/s and rad:
  # LMI (10, pi/6), LMI (20, pi/6), LMI (30, pi/18).
  operating_points:
    - {alpha_decay: 10.0, theta_sector: pi/6}
    - {alpha_decay: 20.0, theta_sector: pi/6}
    - {alpha_decay: 30.0, theta_sector: pi/18}

  # Trade-off curves gamma*(alpha) of Fig. 10 (right), on the alpha grids of the §5.6 tables.
  tradeoff:
    - theta_sector: pi/6
      alpha_decay: [0, 4, 8, 10, 12, 16, 20, 24, 28, 32, 36, 38]
    - theta_sector: pi/18
      alpha_decay: [0, 4, 8, 12, 16, 20, 24, 28, 30, 32, 36, 38]
