# Scenario S8 (docs/evaluation.md): speed from the encoder position difference over the last period (omega_0 = 0)
# and a one-period actuation delay (delta computed at kT applied in period k+1, delta = 0 in period 0).
extends: barrier_S0
name: barrier_S8
description: S8 encoder speed (position difference) and one-period actuation delay, otherwise S0.
plant:
  sensing: {speed_meas: enc, cpr: 0, delay: 1}
