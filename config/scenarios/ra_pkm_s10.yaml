# RA-PKM scenario S10 (package scenario, optional; chapter Sec. 3.3): decentralised PD, the
# plant's base joint B_3 is moved by (+0.5, -0.3) mm (the controller's model is not).  To first order this acts
# like an encoder offset delta = q_a^IK,plant(x^d) - q_a^IK,model(x^d): rest torque -k_p N delta.
# CHECKED values: rest torque (-0.00362, -0.00439, 0.00101) N m vs the linear (-0.00358, -0.00433, 0.00097),
# 1.4 % apart.
system: ra_pkm
name: ra_pkm_s10
spec: "chapter Sec. 3.3 (decentralised PD, base-geometry error), package scenario S10"
description: decentralised PD with a base-geometry error of the plant
expect: pass
duration: 8.0
reference: {kind: triangle}
plant: {base_offsets: [[0.0, 0.0], [0.0, 0.0], [0.5e-3, -0.3e-3]]}
controller: {mode: pd}
cases:
  - name: pd
criteria:
  - {metric: rest_torque, approx: [-0.00362, -0.00439, 0.00101], rtol: 0.03}   # N m
  - {metric: rest_torque_prediction_error, le: 0.03}                           # vs -k_p N delta
