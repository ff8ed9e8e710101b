# Scenario S10 (docs/evaluation.md): S8 plus 256 counts/rev quantisation of the motor angle,
# floor(theta_m cpr / 2 pi) 2 pi / cpr (floor, not round).
extends: barrier_S8
name: barrier_S10
description: S10 = S8 (encoder speed, one-period delay) with a 256 counts/rev encoder.
plant:
  sensing: {cpr: 256}
