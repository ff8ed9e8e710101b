# RA-PKM scenario S7 (package scenario after chapter Sec. 4.4.2): augmented PD in redundant coordinates (chapter (28),
# second line), K_P = 10 N m/rad, K_D = 0.4 N m s/rad on the actuated coordinates.  Its feedback part equals
# the AF-filtered decentralised PD (unit test in test/ra_pkm/test_laws.py), so APD = minimum-norm feedforward
# + PD with antagonism filter.
# CHECKED values: no errors, max EE error 0.0005 mm; offsets: rest torque -> 0, EE rest error 0.169 mm.
system: ra_pkm
name: ra_pkm_s7
spec: "chapter Sec. 4.4.2 (augmented PD), package scenario S7"
description: APD in redundant coordinates, without and with encoder offsets
expect: pass
duration: 8.0
reference: {kind: triangle}
controller: {mode: apd}
cases:
  - name: apd
  - name: apd_offset
    plant: {offset: [4.0e-3, 3.0e-3, -2.0e-3]}
criteria:
  - {metric: max_ee_error, case: apd, le: 2.0e-6}                          # m
  - {metric: rest_torque_norm, case: apd_offset, le: 1.0e-6}               # N m
  - {metric: rest_ee_error, case: apd_offset, approx: 0.169e-3, rtol: 0.03}  # m
