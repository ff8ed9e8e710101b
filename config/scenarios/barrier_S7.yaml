# Scenario S7 (docs/evaluation.md): the two conducting Graetz bridge diodes drop 2 V_D from v+ of (13).
# A plant-only change: the controller and its design keep the nominal model (n_br = 0).
extends: barrier_S0
name: barrier_S7
description: S7 bridge diode drops in the rectified supply (n_br = 2), otherwise S0.
plant:
  params_override: {n_br: 2}
