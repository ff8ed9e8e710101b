# Robustness campaign of the boom barrier (docs/campaigns.md): the population of `robust-control sweep barrier`.
# S0's switched plant with J, friction, k_t and R_a each uniform within +-20 % of nominal and a constant wind
# torque uniform in +-10 N m at the bar; the controllers keep the nominal model and the frozen design, every change
# is plant-only.  The proposed LMI (20, pi/6) point judges the sample; the frozen baseline runs on the same plant
# for the comparison.
system: barrier
scenario: barrier_S0
description: J, friction, k_t, R_a +-20 %, wind +-10 N m; proposed LMI (20, pi/6) vs baseline
seed: 0
n: 200
chunk: 10
worst: 5
overrides:
  plant: {params_override: {k_t: 0.07, R_a: 0.8}}     # the nominal values, scaled per sample below
parameters:
  plant.mismatch.J_scale: {dist: uniform, low: 0.8, high: 1.2}
  plant.mismatch.fr_scale: {dist: uniform, low: 0.8, high: 1.2}
  plant.params_override.k_t: {dist: uniform, low: 0.8, high: 1.2, scale: true}
  plant.params_override.R_a: {dist: uniform, low: 0.8, high: 1.2, scale: true}
  plant.wind.tau_w0: {dist: uniform, low: -10.0, high: 10.0}          # N m at the bar, positive opposes opening
controllers: [lmi_20_pi6, baseline]
criteria:
  - {metric: impact_speed_bar, le: 0.05, note: "impact target (docs/evaluation.md), rad/s (no contact counts as 0)"}
metrics: [nrmse_window, max_current_mean]
