# Scenario S6 (docs/evaluation.md): tail wind at the bar, tau_w = -10 + 5 sin(pi t) N m (helps the opening).
extends: barrier_S0
name: barrier_S6
description: S6 tail wind tau_w = -10 + 5 sin(pi t) N m, otherwise S0.
plant:
  wind: {tau_w0: -10.0, tau_w1: 5.0, f_w: 0.5}  # N m, N m, Hz (2 pi f_w = pi rad/s)
