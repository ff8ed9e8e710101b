# Named gain presets of the PMSM HOSM controllers: the chapter's gains (47)-(58), (65) and the package's re-tuned sets.
# Read by robust_control_ros.pmsm.params.load_gain_preset(name).
#
# alpha*_total is the TOTAL relay gain of the nested law, alpha_total = alpha_base * lam_c**r (package rule):
# passing the base gain where the total is meant turns S4 into 6.6 rad errors.  lam_c* is the time-scaling
# factor (after Levant & Michael 2009; 1 = plain law of chapter (10)).
# Channel 1 acts on s1 = i_d - i_dref, channel 2 on s2 = theta - theta_ref.
# Orders: scheme A r1 = 1, r2 = 3 (differentiator on s2 of order 2: 3 lambdas);
#         scheme B r1 = 2, r2 = 4 (differentiator on s1 of order 1: 2 lambdas; on s2 of order 3: 4 lambdas).
# Differentiator lambdas are absolute gains lambda_0 ... lambda_n in the chapter's indexing ((20)):
# lambda_i = c_(n-i) L**(1/(n-i+1)) with the Levant-2003 c = (1.1, 1.5, 2, 3) where an L is quoted.
# All differentiators use the PRE-update state in the control law (package rule).

presets:
  scheme_a_chapter:
    scheme: A
    description: chapter gains, eqs. (47)-(50) and (65); scenarios S1-S3, S5 (S5 is an expected failure)
    alpha1_total: 5.0
    lam_c1: 1.0
    alpha2_total: 3300.0
    lam_c2: 1.0
    diff_s2_lambdas: [150.0, 160.0, 400.0]          # eq. (49); implied L = 364
    estimator_lambdas: [130.0, 150.0, 500.0]        # eq. (65), torque estimator on s2

  scheme_a_robust:
    scheme: A
    description: re-tuned time-scaled set, alpha_base = 3300, lam_c = (1e6/3300)**(1/3); scenario S4
    alpha1_total: 5.0
    lam_c1: 1.0
    alpha2_total: 1.0e6                             # = 3300 * 6.7168**3
    lam_c2: 6.7168
    diff_s2_lambdas: [251.98, 2121.3, 2.2e6]        # Levant 2003, n = 2, L = 2e6
    estimator_lambdas: [130.0, 150.0, 500.0]

  scheme_b_recommended:
    scheme: B
    description: re-tuned time-scaled dynamic-extension set, alpha_base = 50, lam_c = (1e6/50)**(1/4); S6
    alpha1_total: 5.0
    lam_c1: 1.0
    alpha2_total: 1.0e6                             # = 50 * 11.892**4
    lam_c2: 11.892
    diff_s1_lambdas: [4.7434, 11.0]                 # Levant 2003, n = 1, L = 10 (differentiator (56))
    diff_s2_lambdas: [112.82, 251.98, 2121.3, 2.2e6]  # Levant 2003, n = 3, L = 2e6 (differentiator (58))

  scheme_b_chapter:
    scheme: B
    description: >-
      chapter gains of Sec. 2.2.2, eqs. (55)-(58); scenario S6c, an expected failure at 8 kHz
      (alpha2 = 50 is below the sampling residual of A2', about 1e5 rad/s^4)
    alpha1_total: 5.0
    lam_c1: 1.0
    alpha2_total: 50.0
    lam_c2: 1.0
    diff_s1_lambdas: [2.0, 1.5]                     # eq. (56); implied L = 1.36
    diff_s2_lambdas: [25.0, 25.0, 33.0, 500.0]      # eq. (58); implied L = 455

  scheme_a_1khz:
    scheme: A
    description: >-
      chapter law time-scaled for a 1 kHz loop (tau = 1 ms, the rate a ROS 2 topic loop sustains):
      alpha_base = 3300, lam_c = 1.5 (time-scaled), chapter differentiator; at 1 ms the chapter set misses S1
      (emax 1.4e-2 rad) while this one passes S1 and S3-a. lam_c = 2 loses S1 again; scaling the
      differentiator with the law is worse.
    alpha1_total: 5.0
    lam_c1: 1.0
    alpha2_total: 11137.5                           # = 3300 * 1.5**3
    lam_c2: 1.5
    diff_s2_lambdas: [150.0, 160.0, 400.0]          # eq. (49), unchanged
    estimator_lambdas: [130.0, 150.0, 500.0]        # eq. (65)
