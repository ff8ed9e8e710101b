# Robustness campaign of the estimator (docs/campaigns.md): S1's locked-rotor identification (IV on eq. (11)) with
# a new noise seed per sample and true motor parameters drawn around the nominal ones; S1's own criteria.
system: estimation
scenario: estimation_s1
case: delay_0.15ms
description: S1 locked rotor, noise seed and true R_a, L_a, k_t drawn per sample
seed: 0
n: 100
chunk: 5
worst: 5
overrides:
  seeds: [0]
parameters:
  seeds.0: {dist: integer, low: 0, high: 1000000}
  experiment.motor.R_a: {dist: uniform, low: 1.5, high: 2.5}          # Ohm
  experiment.motor.L_a: {dist: loguniform, low: 2.0e-3, high: 8.0e-3} # H
  experiment.motor.k_t: {dist: normal, mean: 0.08, std: 0.005, low: 0.06, high: 0.1}
