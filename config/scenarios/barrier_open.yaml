# Boom barrier: open the bar on the nominal switched-driver plant with the feedback-linearising PD.
#
# Every number of the experiment is here (the package's parameter set, disturbances and sensing, the
# controller of paper Sec. VI-B; docs/scenarios.md).  `robust-control run barrier_open` and
# `ros2 launch robust_control_ros barrier.launch.py` both read this file.  Expressions such as "pi/2" or
# "1/300" are allowed for numbers.
name: barrier_open
system: barrier
namespace: /barrier
description: Nominal opening, switched driver (eq. 13), FL-PD gains of the (alpha, theta) = (20, pi/6) LMI design.
duration: 5.0                 # s of plant time recorded after the open request (500 periods of 10 ms)

params:                       # nominal model: the controller's model, and the plant before mismatch
  V_ac: 24.0                  # V rms, transformer secondary
  f_mains: 50.0               # Hz; T = 1/(2 f_mains) = 10 ms = PWM and control period
  V_D: 0.7                    # V, diode drop
  n_br: 0                     # bridge diode drops in v+ (0 = ideal bridge, as in the paper)
  i_aM: 20.0                  # A, max period-mean driver current
  R_a: 0.8                    # Ohm
  L_a: 0.8e-3                 # H
  k_t: 0.07                   # N m / A = V s / rad
  N_g: 1/300                  # bar rad per motor rad
  eta: 0.70                   # gearbox efficiency
  J_mg: 1.2e-4                # kg m^2, rotor + worm (motor side)
  b_mg: 2.5e-4                # N m s / rad (motor side)
  tau_c: 0.075                # N m, Coulomb friction (motor side)
  l_a: 4.0                    # m, bar length
  m_a: 6.0                    # kg, bar mass
  k_s: 15000.0                # N/m, spring stiffness
  l_s0: 0.300                 # m, free length of the strut
  l_l: 0.10                   # m, lever
  d: 0.30                     # m, hinge-to-anchor distance
  phi: pi/2                   # rad, lever angle on the bar
  beta: 4*pi/3                # rad, anchor direction
  b_s: 3000.0                 # N s / m, strut damper
  g: 9.81                     # m/s^2
  theta_e: pi/4               # rad, balance angle (fixes the spring pre-compression s0)
  theta_f: pi/2               # rad, open position (end stop)
  omega_eps: 1.0              # rad/s, tanh smoothing of Coulomb friction in model-based design
  rho: 40.0                   # rad/s, LMI disk radius

plant:
  model: barrier
  mode: switched              # switched (eq. 13) | paper_avg (eq. 14) | ideal_avg (not in the paper)
  n_sub: 1000                 # sub-steps per period (10 us)
  mismatch: {J_scale: 1.0, fr_scale: 1.0}
  wind: {tau_w0: 0.0, tau_w1: 0.0, f_w: 0.5}   # N m at the bar (positive opposes opening), Hz
  restitution: 0.0            # end-stop restitution (0 = plastic)
  sensing: {speed_meas: ideal, cpr: 0, delay: 0}   # ideal | enc; counts/rev (0 = none); periods of delay
  command_wait: 0.006         # s the plant waits for the reply to its measurement (a later one is late)
  command_timeout: 0.05       # s without a valid command -> duty 0 (safe output)

controller:
  kind: fl_pd                 # fl_pd (Sec. VI-B, eq. 19/24/35) | production_pd (Sec. VII)
  k_p: 6.8059                 # V/rad (motor side)
  k_d: 0.3257                 # V s/rad
  bias_correction: false
  measurement_timeout: 0.05   # s without a measurement while opening -> duty 0, manoeuvre aborted

reference:
  kind: rest_to_rest          # quintic rest-to-rest bar motion (the OCP reference arrives with the design tools)
  t_move: 3.5                 # s
  theta_target: pi/2          # rad (bar)
  feedforward: inverse_model  # inverse_model | none
