# Boom barrier: settings of the offline design tools (spec boom_barrier.md §4 and §5).
# Single source of these values; every entry is required and unknown keys are refused.

# Reference / feed-forward OCP (27)-(30), spec §4 and review corrections 9, 15.
# Read by robust_control_ros.barrier.ocp.default_ocp_settings().
ocp:
  # transcription (§4.2): multiple shooting over N intervals of Ts, M RK4 sub-steps each
  N: 500                        # shooting intervals (horizon N Ts = 5 s)
  Ts: 0.01                      # s, shooting interval = controller period T
  M: 10                         # RK4 sub-steps per interval (one 10 ms RK4 step is unstable, §7 C3)

  # cost (§4.4, eq. 28-29): weights on [i_a (A), theta - theta_f (bar rad), v = du/dt (V/s), eps (A)]
  W: [0.1, 100.0, 1.0e-3, 1.0e7]
  Wf: [0.1, 100.0]              # terminal weights on [i_a, theta - theta_f]
  stage_cost_times_Ts: false    # false: MATMPC-style sum without Ts (§7 C4); true: Ts * sum

  # constraints (§4.3, eq. 26, 30)
  voltage_margin: 0.05          # mu = margin * (u_aM(e) - u_am(e)) on both sides of the band (16)
  current_max_fraction: 0.5     # i_a <= 0.5 i_aM at every node
  current_floor_fraction: 0.05  # soft floor i_a >= 0.05 i_aM - eps, from k = 1 (review correction 9)
  slack_max_fraction: 0.05      # 0 <= eps <= 0.05 i_aM
  speed_max_fraction: 0.95      # 0 <= omega_m <= 0.95 V_hat / k_t (keeps arcsin(e/V_hat) real)
  theta_ub: true                # true: N_g theta_m <= theta_f (default); false: the paper variant

  # conditioning: IPOPT works on z / scale, v / scale and on dynamics defects / scale (the optimum is
  # unchanged). Nominal magnitudes of [i_a (A), theta_m (rad), omega_m (rad/s), u (V)] and of v (V/s);
  # with them IPOPT needs ~35 instead of 42 / 65 iterations (default / paper variant).
  scaling:
    state: [10.0, 300.0, 300.0, 20.0]
    v: 100.0

  # initial guess (§4.5): theta = theta_f (3 tau^2 - 2 tau^3), tau = min(t / ramp_time, 1),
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

  # The NLP functions compiled to a shared library with the system C compiler (≈ 3 s once, then
  # cached on disk): a solve takes ≈ 1.3 s instead of ≈ 5 s in CasADi's virtual machine, which is
  # the fallback when no compiler is found or compilation fails.
  codegen:
    enabled: true
    compiler: gcc
    flags: [-O1]                # -O2/-O3 compile slower and solve no faster here
    timeout: 300.0              # s, longest compilation waited for
    cache_dir: null             # null: $XDG_CACHE_HOME/robust_control_ros/ocp (~/.cache/...)
