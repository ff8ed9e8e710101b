# Robustness campaign of the RA-PKM (docs/campaigns.md): decentralised PD of S1 on the triangle with encoder
# offsets of up to +-4 mrad per actuated joint, an end-effector payload and viscous joint friction in the plant
# (plant-only changes of config/ra_pkm/params.yaml: the controller keeps the nominal model).
system: ra_pkm
scenario: ra_pkm_s1
description: PD on the triangle; encoder offsets +-4 mrad, payload 0-0.2 kg, viscous friction 0-0.01 N m s/rad
seed: 0
n: 200
chunk: 10
worst: 5
overrides:
  plant: {offset: [0.0, 0.0, 0.0]}
parameters:
  plant.offset.0: {dist: uniform, low: -4.0e-3, high: 4.0e-3}       # rad
  plant.offset.1: {dist: uniform, low: -4.0e-3, high: 4.0e-3}
  plant.offset.2: {dist: uniform, low: -4.0e-3, high: 4.0e-3}
  mechanism.m_E: {dist: uniform, low: 0.0, high: 0.2}                # kg, point payload at the end effector
  mechanism.viscous.0: {dist: uniform, low: 0.0, high: 0.01}         # N m s / rad
  mechanism.viscous.1: {dist: uniform, low: 0.0, high: 0.01}
  mechanism.viscous.2: {dist: uniform, low: 0.0, high: 0.01}
criteria:
  - {metric: max_ee_error, le: 2.0e-3}          # m, 10x the error-free 0.205 mm of S1
  - {metric: max_torque, le: 0.1}               # N m
metrics: [max_ee_error, max_null_torque]
