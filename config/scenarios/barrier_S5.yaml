# Scenario S5 (docs/evaluation.md): head wind at the bar, tau_w = +10 + 5 sin(pi t) N m (opposes the opening).
extends: barrier_S0
name: barrier_S5
description: S5 head wind tau_w = +10 + 5 sin(pi t) N m, otherwise S0.
plant:
  wind: {tau_w0: 10.0, tau_w1: 5.0, f_w: 0.5}   # N m, N m, Hz (2 pi f_w = pi rad/s)
