# Scenario S9 (docs/evaluation.md): the worst case, J -20 %, friction -20 %, tail wind -10 + 5 sin(pi t) N m,
# encoder speed and a one-period actuation delay.
extends: barrier_S0
name: barrier_S9
description: S9 worst case, J and friction -20 %, tail wind, encoder speed, one-period delay.
plant:
  mismatch: {J_scale: 0.8, fr_scale: 0.8}
  wind: {tau_w0: -10.0, tau_w1: 5.0, f_w: 0.5}
  sensing: {speed_meas: enc, cpr: 0, delay: 1}
