# Scenario S0avg (docs/evaluation.md): S0 on the paper's averaged driver model (14) instead of the switched driver,
# a consistency check of the feedback linearisation on the model it inverts.  The averaged plant
# re-evaluates e_a at every sub-step (freezing it over the period changes the NRMSE by up to 38 %).
extends: barrier_S0
name: barrier_S0avg
description: S0avg plant = paper averaged driver model (14), otherwise S0.
plant:
  mode: paper_avg
