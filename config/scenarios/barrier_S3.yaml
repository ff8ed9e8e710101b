# Scenario S3 (docs/evaluation.md): plant-only model mismatch, J_scale = 0.8, fr_scale = 1.2 (lighter, more friction).
# J_scale multiplies J_a and J_mg, fr_scale b_mg, b_s and tau_c; the controller keeps the nominal model.
extends: barrier_S0
name: barrier_S3
description: S3 mismatch J_scale = 0.8, fr_scale = 1.2 (lighter, more friction), otherwise S0.
plant:
  mismatch: {J_scale: 0.8, fr_scale: 1.2}
