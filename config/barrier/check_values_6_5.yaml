# Boom barrier: the package's check values of the paper's evaluation (docs/evaluation.md), obtained with an
# independent prototype of the same model (the paper hides its parameters and reports hardware results).
# Read by robust_control_ros.barrier.evaluation.load_check_values(); the tests and
# `robust-control evaluate barrier` compare the reproduced metrics with these numbers.
#
# Metric names are those of robust_control_ros.barrier.metrics.opening_metrics:
#   nrmse_window   NRMSE (39) on {k: r_k > 0.01 max r}, normalised by ||r_I - mean(r_I)|| ((39) prints mean(r))
#   nrmse_literal  the same on {k: r_k != 0}
#   t_stop         s, first contact with the open stop
#   impact_speed_bar  rad/s, bar speed at that contact
#   speed_peaks    local maxima of omega_m with prominence >= 0.02 max r (1 = no oscillation)
#   final_angle_deg   bar angle at the end of the run, deg
# Controller keys: ff (FF only, K = 0), lmi_10_pi6, lmi_20_pi6, lmi_30_pi18 (LMI operating points of Fig. 10),
# baseline (production PD (0.16, 0.02), frozen whatever the protocol returns).

tolerance: 0.15       # relative: the scenario table is reproduced within ±15 % (docs/evaluation.md)

# scenario table (default OCP reference with theta <= theta_f)
table:
  S0:
    ff: {nrmse_window: 0.324, nrmse_literal: 0.203, t_stop: 1.81, impact_speed_bar: 0.399}
    lmi_10_pi6: {nrmse_window: 0.0115, nrmse_literal: 0.0076}
    lmi_20_pi6: {nrmse_window: 0.0092, nrmse_literal: 0.0062}
    lmi_30_pi18: {nrmse_window: 0.0086, nrmse_literal: 0.0058}
    baseline: {nrmse_window: 0.0439, nrmse_literal: 0.0276}
  S0avg:
    ff: {nrmse_window: 0.0074, nrmse_literal: 0.0049}
    lmi_10_pi6: {nrmse_window: 0.0013, nrmse_literal: 0.0012}
    lmi_20_pi6: {nrmse_window: 0.0010, nrmse_literal: 0.0008}
    lmi_30_pi18: {nrmse_window: 0.0008, nrmse_literal: 0.0007}
    baseline: {nrmse_window: 0.0495, nrmse_literal: 0.0310}
  S1:
    ff: {nrmse_window: 0.196, impact_speed_bar: 0.244}
    lmi_10_pi6: {nrmse_window: 0.0172}
    lmi_20_pi6: {nrmse_window: 0.0118}
    lmi_30_pi18: {nrmse_window: 0.0103}
    baseline: {nrmse_window: 0.0541}
  S2:
    ff: {nrmse_window: 0.461, impact_speed_bar: 0.540}
    lmi_10_pi6: {nrmse_window: 0.0137}
    lmi_20_pi6: {nrmse_window: 0.0110}
    lmi_30_pi18: {nrmse_window: 0.0103}
    baseline: {nrmse_window: 0.0377}
  S3:
    ff: {nrmse_window: 0.207, impact_speed_bar: 0.231}
    lmi_10_pi6: {nrmse_window: 0.0114}
    lmi_20_pi6: {nrmse_window: 0.0106}
    lmi_30_pi18: {nrmse_window: 0.0103}
    baseline: {nrmse_window: 0.0410}
  S4:
    ff: {nrmse_window: 0.442, impact_speed_bar: 0.597}
    lmi_10_pi6: {nrmse_window: 0.0227}
    lmi_20_pi6: {nrmse_window: 0.0178}
    lmi_30_pi18: {nrmse_window: 0.0165}
    baseline: {nrmse_window: 0.0641}
  S5:
    ff: {nrmse_window: 0.194, impact_speed_bar: 0.227}
    lmi_10_pi6: {nrmse_window: 0.0109}
    lmi_20_pi6: {nrmse_window: 0.0091}
    lmi_30_pi18: {nrmse_window: 0.0086}
    baseline: {nrmse_window: 0.0463}
  S6:
    ff: {nrmse_window: 0.429, impact_speed_bar: 0.589}
    lmi_10_pi6: {nrmse_window: 0.0121}
    lmi_20_pi6: {nrmse_window: 0.0093}
    lmi_30_pi18: {nrmse_window: 0.0086}
    baseline: {nrmse_window: 0.0480}
  S7:
    ff: {nrmse_window: 0.213, impact_speed_bar: 0.264}
    lmi_10_pi6: {nrmse_window: 0.0112}
    lmi_20_pi6: {nrmse_window: 0.0085}
    lmi_30_pi18: {nrmse_window: 0.0078}
    baseline: {nrmse_window: 0.0473}
  S8:
    ff: {nrmse_window: 0.320, impact_speed_bar: 0.392}
    lmi_10_pi6: {nrmse_window: 0.0206}
    lmi_20_pi6: {nrmse_window: 0.0238}
    lmi_30_pi18: {nrmse_window: 0.0342}
    baseline: {nrmse_window: 0.0458}
  S10:
    ff: {nrmse_window: 0.320, impact_speed_bar: 0.393}
    lmi_10_pi6: {nrmse_window: 0.0212}
    lmi_20_pi6: {nrmse_window: 0.0264}
    lmi_30_pi18: {nrmse_window: 0.0356}
    baseline: {nrmse_window: 0.0464}
  S9:
    ff: {nrmse_window: 0.564, impact_speed_bar: 0.719}
    lmi_10_pi6: {nrmse_window: 0.0304}
    lmi_20_pi6: {nrmse_window: 0.0436}
    lmi_30_pi18: {nrmse_window: 0.0552, speed_peaks: 9}   # "9 speed peaks: oscillates"
    baseline: {nrmse_window: 0.0467}

# S0 only: the bias-corrected inverse (FF 0.324 -> 0.034, K(10, pi/6) 0.0115 -> 0.0068;
# independent re-run: 0.0338 / 0.0068) and the wrong-sign feedback K = [-3.385, -0.2677] (b2 of (32) as
# printed: NRMSE 1.50 window / 0.94 literal, the bar stalls at 36 deg; independent re-run: 1.495 / 0.940, 36.3 deg).
s0_checks:
  S0:
    ff_bias: {nrmse_window: 0.034}
    lmi_10_pi6_bias: {nrmse_window: 0.0068}
    wrong_sign: {nrmse_window: 1.50, nrmse_literal: 0.94, final_angle_deg: 36.0}

# baseline tuning protocol on S0 (docs/evaluation.md; independent re-run: (0.16, 0.02) 0.04385, (0.08, 0.04) 0.04387;
# the grid's best pair (0.16, 0.04), NRMSE 0.0317, is rejected by criterion (iv) at 11.28 A > 11.0 A).
baseline_protocol:
  tried: 42
  accepted: 3
  winners: [[0.16, 0.02], [0.08, 0.04]]    # either is an acceptable outcome (package rule)
  winner_nrmse_window: 0.0439
