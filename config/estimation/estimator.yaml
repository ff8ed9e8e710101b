# Parameter estimator (robust_control_ros/estimation/, the package's settings):
# defaults of every estimator setting, per plant model.  Read by
# robust_control_ros.estimation.config.estimator_config(plant_model, overrides); a scenario or a node
# gives only what differs.  SI units.  `null` means "not set / no limit".
#
# common: every plant model starts from these.
common:
  sample_time: null            # s, required (no default: it belongs to the data)
  sample_time_tolerance: 0.1   # relative; |dt - T_s| above it is JITTER, a gap above (1 + tol) T_s is GAP
  memory_time: 1.0             # s; lambda = 1 - T_s/T_mem; null = no forgetting (lambda = 1)
  p0: 0.1                      # initial covariance P0 = p0 I, in normalised units
  trace_max: 1.0e3             # trace(P) is scaled back to this (windup guard under forgetting)
  warmup_time: 0.2             # s of accepted samples before the outlier test (and RLS -> RIV in Mode B)
  outlier_sigma: 6.0           # a-priori error above this many sigma is OUTLIER (no update)
  status_period: 0.01          # s between refreshes of the published estimate, PE and status
  high_rejection_rate: 0.05    # rejected share of a PE window above which HIGH_REJECTION_RATE is raised
  pe: {window: 0.2, min_eig: 5.0e-4, max_cond: 1.0e4, max_rel_std_R: 0.2}
  convergence: {window: 0.2, rel_change: 0.01, rel_std: 0.10}
  noise: {current: null, voltage: null, speed: null}   # known sensor noise std (A, V, rad/s); null = unknown
  # delay_margin: the scan overrides the configured d only if its residual rms is lower by this fraction
  offline: {delay_scan: [0, 1, 2, 3], delay_margin: 0.02, estimator: null}

# limits.u_start (DC models, V): after a reset the recursive estimator updates from the first sample with |u|
# above it; the rest before an experiment carries only noise, and a warm-up spent on it starts the experiment
# from a wrong estimate whose outlier test then rejects good samples.  null: 5 % of scale.voltage; 0: at once.

# [BB] §IV-B electrical test, eq. (10)-(11): R_a, L_a (and the acquisition delay) under a locked rotor.
dc_locked_rotor:
  input_delay_samples: 0       # the acquisition measures the terminal voltage
  estimator: rls               # online; offline default below
  offline: {estimator: iv}     # IV removes the errors-in-variables bias of L_a
  p0: 1.0e3                    # the sparse Delta-u column needs a weak prior
  trace_max: 1.0e4             # above n p0, so that the bound does not bite at the start
  memory_time: null
  scale: {current: 5.0, voltage: 12.0}
  initial: {R0: 3.0, L0: 6.0e-3}
  limits: {u_sat: null, i_clip: null, i_min: null, u_start: null, omega_lock: 1.0}
  voltage_source: measured     # measured | commanded (the zero-current rule applies to commanded only)
  min_transitions: 2           # input steps |du| > 5 % U_n per PE window (estimation/persistency.py)

# [BB] §IV-B mechanical test, eq. (12): b_mg, J_mg of the free gear-motor from voltage to speed.
dc_mechanical:
  input_delay_samples: 0
  estimator: riv
  offline: {estimator: iv}
  p0: 1.0e3
  trace_max: 1.0e4
  memory_time: null
  pe: {window: 0.5}            # >= 2 dwells of the 0.25 s staircase
  scale: {voltage: 12.0, speed: 100.0}
  initial: {b0: 1.0e-3, J0: 1.0e-4}
  known: {k_t: null, k_t_std: 0.0, R_a: null, R_a_std: 0.0}
  coulomb: false               # extension: a sign(omega) regressor identifies the Coulomb torque tau_c
  limits: {u_sat: null, i_clip: null, i_min: null, u_start: null, omega_stick: 1.0}
  voltage_source: measured
  iv_iterations: 3
  b_share_min: 0.05            # warn when b R / (b R + k_t^2) is below this

# Extension of the DC-motor identification (dc_motor_inservice, experimental): R_a, L_a and k_t from a running motor.
dc_motor_inservice:
  input_delay_samples: 0
  estimator: rls
  offline: {estimator: iv}
  p0: 1.0e3
  trace_max: 1.0e4
  memory_time: null
  scale: {current: 5.0, voltage: 12.0, speed: 100.0}
  initial: {R0: 1.0, L0: 1.0e-3, k_t0: 0.05}
  limits: {u_sat: null, i_clip: null, i_min: null, u_start: null}
  voltage_source: measured
  iv_iterations: 3

# [M] decoupling estimator, Mode B (default) and Mode A.
pmsm_dq:
  input_delay_samples: 1       # the voltages are the controller's commands
  estimator: riv               # Mode B: RLS during the warm-up, then recursive IV
  scale: {current: 100.0, voltage: 100.0, coupling: 1.5e5}
  initial: {R0: 0.12, L0: 1.0e-3, Lq0: null, Phi0: 0.12}
  known: {pole_pairs: 1}
  limits: {u_sat: null, i_clip: null}
  pmsm:
    method: decoupling_iv      # decoupling_iv (Mode B) | mercorelli_faithful (Mode A)
    isotropic: true
    isotropy_tol: 0.10
    els: false                 # Mode A: extended-LS noise term (first-order noise model, [M] eq. 23)
    recover: zoh               # zoh | ie (Mode A in [M] uses ie)
    iv_lag: 2                  # 3 for a speed differenced from an encoder
    coupling_kc: 20.0          # coupling gate factor k_c
  flux:
    k_app: null                # H; null = from bandwidth_at_nominal_hz
    bandwidth_at_nominal_hz: 6.0
    omega_n: null              # rad/s electrical, required for the flux gate and the default k_app
    omega_min_ratio: 0.1
    enable_after: 0.0          # s of record time before the flux observer may run
