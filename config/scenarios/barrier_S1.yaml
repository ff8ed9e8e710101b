# Scenario S1 (docs/evaluation.md): plant-only model mismatch, J_scale = 1.2, fr_scale = 1.2 (heavier, more friction).
# J_scale multiplies J_a and J_mg, fr_scale b_mg, b_s and tau_c; the controller keeps the nominal model.
extends: barrier_S0
name: barrier_S1
description: S1 mismatch J_scale = 1.2, fr_scale = 1.2 (heavier, more friction), otherwise S0.
plant:
  mismatch: {J_scale: 1.2, fr_scale: 1.2}
