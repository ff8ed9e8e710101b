# Scenario S4 (docs/evaluation.md): plant-only model mismatch, J_scale = 1.2, fr_scale = 0.8 (heavier, less friction).
# J_scale multiplies J_a and J_mg, fr_scale b_mg, b_s and tau_c; the controller keeps the nominal model.
extends: barrier_S0
name: barrier_S4
description: S4 mismatch J_scale = 1.2, fr_scale = 0.8 (heavier, less friction), otherwise S0.
plant:
  mismatch: {J_scale: 1.2, fr_scale: 0.8}
