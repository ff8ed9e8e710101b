# RA-PKM controller settings (chapter Sec. 4).  Read by robust_control_ros.ra_pkm.controller_config.
# The chapter gives no gains, sample time, limits or estimator (A-27): every value here is PROPOSED unless
# marked otherwise.  Gains may be one number (all three actuated coordinates) or a list of three.
controller:
  mode: pd                     # initial mode: pd | pd_af | apd | ctc | ctc_minimal (switchable at run time)
  Ts: 0.001                    # s, PROPOSED (the package's RA-PKM loop at 1 kHz), ZOH on c
  # N m, PROPOSED: |c_i| <= torque_limit is always enforced.  Above every torque of the reference scenarios
  # (largest: 3.47 N m at the start of the S8 setpoint step); S6/S6b raise it to show the unsaturated
  # breakdown of the minimal coordinates.  (A Maxon RE30 stalls at about 1 N m, from memory.)
  torque_limit: 5.0
  switch_time: 0.05            # s, PROPOSED: a mode switch fades the torque difference out linearly
  prestress: 0.0               # N m, desired prestress mu * eta_hat of the antagonism-free modes
  af_form: force               # force: c = R c_PD;  command: corrected (17)-(18) drive commands (same torque)
  pinv: explicit               # explicit: formula (27) with the max-det pair;  svd: rank-2 truncated SVD
  minimal_pair: [1, 2]         # q_2 = (q^1, q^2) of ctc_minimal (scenario ra_pkm_s6), 1-based actuators
  gains:
    pd:                        # PROPOSED: omega_n = 49 rad/s, zeta = 0.98 at the centre (chapter (12))
      k_p: 10.0                # N m/rad
      k_d: 0.4                 # N m s/rad
    apd:                       # PROPOSED (chapter (28))
      k_p: 10.0                # N m/rad
      k_d: 0.4                 # N m s/rad
    ctc:                       # PROPOSED: omega = 19.6 rad/s, zeta = 0.65 at the centre (chapter (32))
      k_p: 900.0               # 1/s^2
      k_d: 60.0                # 1/s
    ctc_minimal:               # PROPOSED: the same as ctc (scenario ra_pkm_s6)
      k_p: 900.0               # 1/s^2
      k_d: 60.0                # 1/s
  estimator:                   # least-squares direct kinematics, the package's (PROPOSED)
    iterations: 3              # Gauss-Newton steps per sample
    tolerance: 1.0e-12         # m, early stop on |dx|
    max_residual: 0.05         # rad, PROPOSED: above it the angles cannot be reconciled (mode flip, fault)
    min_limb_sine: 0.05        # PROPOSED: refuse within ~3 deg of a stretched/folded limb
