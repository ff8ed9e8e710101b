# Boom barrier: settings of the offline design tools (paper Sec. VI-A and VI-C).
# Single source of these values; every entry is required and unknown keys are refused.

# Reference / feed-forward OCP (27)-(30) of Sec. VI-A, with the package's additions noted below.
# Read by robust_control_ros.barrier.ocp.default_ocp_settings().
ocp:
  # transcription: multiple shooting over N intervals of Ts, M RK4 sub-steps each
  N: 500                        # shooting intervals (horizon N Ts = 5 s)
  Ts: 0.01                      # s, shooting interval = controller period T
  M: 10                         # RK4 sub-steps per interval (one 10 ms RK4 step is unstable for tau_e = 1 ms)

  # cost (eq. 27a, 28-29): weights on [i_a (A), theta - theta_f (bar rad), v = du/dt (V/s), eps (A)]
  W: [0.1, 100.0, 1.0e-3, 1.0e7]
  Wf: [0.1, 100.0]              # terminal weights on [i_a, theta - theta_f]
  stage_cost_times_Ts: false    # false: MATMPC-style sum without Ts, for which (29) was tuned; true: Ts * sum

  # constraints (eq. 26, 30; the speed and theta bounds are the package's)
  voltage_margin: 0.05          # mu = margin * (u_aM(e) - u_am(e)) on both sides of the band (16)
  current_max_fraction: 0.5     # i_a <= 0.5 i_aM at every node
  current_floor_fraction: 0.05  # soft floor i_a >= 0.05 i_aM - eps, from k = 1 (at k = 0, x1 = 0 would
                                # need eps_0 = 0.05 i_aM: a constant 1e7 in J, optimum unchanged)
  slack_max_fraction: 0.05      # 0 <= eps <= 0.05 i_aM
  speed_max_fraction: 0.95      # 0 <= omega_m <= 0.95 V_hat / k_t (keeps arcsin(e/V_hat) real)
  theta_ub: true                # true: N_g theta_m <= theta_f (default); false: the paper variant

  # conditioning: IPOPT works on z / scale, v / scale and on dynamics defects / scale (the optimum is
  # unchanged). Nominal magnitudes of [i_a (A), theta_m (rad), omega_m (rad/s), u (V)] and of v (V/s);
  # with them IPOPT needs ~35 instead of 42 / 65 iterations (default / paper variant).
  scaling:
    state: [10.0, 300.0, 300.0, 20.0]
    v: 100.0

  # initial guess: theta = theta_f (3 tau^2 - 2 tau^3), tau = min(t / ramp_time, 1),
  # omega from its derivative, i_a = current, u = k_t omega + R_a current + voltage_offset, v = eps = 0
  initial_guess:
    ramp_time: 2.5              # s
    current: 2.0                # A
    voltage_offset: 1.5         # V

  ipopt:
    tol: 1.0e-8
    mu_strategy: adaptive
    max_iter: 3000
    print_level: 0              # 0 = silent, 5 = IPOPT's iteration log
    # a warm start (previous solution, primal and dual) sits on the optimum of a nearby problem:
    # push it only slightly off its bounds and start with a small barrier parameter
    warm_start_bound_push: 1.0e-9
    warm_start_mu_init: 1.0e-9

  # The NLP functions compiled to a shared library with the system C compiler (≈ 3 s CPU once per
  # problem structure, cached on disk and reused for any parameter values): a solve takes ≈ 0.8 s CPU
  # instead of ≈ 5 s in CasADi's virtual machine, which is the fallback when no compiler is found or
  # compilation fails.
  codegen:
    enabled: true
    compiler: gcc
    flags: [-O1]                # -O2/-O3 compile slower and solve no faster here
    timeout: 300.0              # s, longest compilation waited for
    cache_dir: null             # null: $XDG_CACHE_HOME/robust_control_ros/ocp (~/.cache/...)

# LMI design of the PD gains (paper Sec. VI-B/C, eq. 31-38). The disk radius rho of the pole region is part
# of the parameter set (params.yaml, `rho`), not of this file.  Angles may be written "pi/6".
lmi:
  # Strict LMIs F < 0 are imposed as F <= -strictness_margin * I.
  strictness_margin: 1.0e-7

  # Robust variant: none | paper (eq. 38: vertex stability only) | full (every LMI of (36)
  # at every vertex, common W and X).  Polytope of Remark 2: a22 -> (1 +- a22) a22, b2 -> (1 +- b2) b2.
  robust: paper
  vertex_spread:
    a22: 0.2
    b2: 0.2

  # Conditioning: the LMIs are solved for e = S e~ with S = diag(state) and for the disturbance
  # input w~ = w / disturbance; K and gamma are mapped back.  Same gains, fewer inaccurate statuses.
  scaling:
    enabled: true
    state: [1.0, 10.0]
    disturbance: 1.0e-3

  # Proposition-3 check after every solve (package acceptance rule).
  prop3:
    accept_inaccurate: true      # accept CLARABEL's optimal_inaccurate if every check below passes
    lmi_residual: 1.0e-6         # max eig of each LMI block <= lmi_residual * max(1, ||block||_2)
    region: 1.0e-6               # slack of Re < -alpha, |lambda| < rho (rad/s) and zeta >= cos(theta)
    hinf: 1.0e-6                 # relative slack of the true H-infinity norm against gamma

  # Operating points (the paper's "coloured dots" of Fig. 10), rad/s and rad:
  # LMI (10, pi/6), LMI (20, pi/6), LMI (30, pi/18).
  operating_points:
    - {alpha_decay: 10.0, theta_sector: pi/6}
    - {alpha_decay: 20.0, theta_sector: pi/6}
    - {alpha_decay: 30.0, theta_sector: pi/18}

  # Trade-off curves gamma*(alpha) of Fig. 10 (right), on the alpha grids of the package's check tables.
  tradeoff:
    - theta_sector: pi/6
      alpha_decay: [0, 4, 8, 10, 12, 16, 20, 24, 28, 32, 36, 38]
    - theta_sector: pi/18
      alpha_decay: [0, 4, 8, 12, 16, 20, 24, 28, 30, 32, 36, 38]
