# RA-PKM scenario S1 (after chapter Sec. 3.3; re-run independently): decentralised PD, no measurement errors.
# Schema: robust_control_ros/ra_pkm/scenarios.py (module docstring); run with
# robust_control_ros.ra_pkm.simulate.check('ra_pkm_s1').
# CHECKED values (prototype and independent re-run): max|e_a| 1.157 mrad, max EE error 0.2049 mm, max|c_i| 0.0117 N m,
# max |c| 0.0149 N m, max null torque in motion 7.32e-4 N m at the true q (first order, from the
# D term), rest torques 0.
system: ra_pkm
name: ra_pkm_s1
spec: "chapter Sec. 3.3 (decentralised PD), package scenario S1"
description: decentralised PD (12) on the triangle, no errors
expect: pass
duration: 8.0
reference: {kind: triangle}
controller: {mode: pd}
cases:
  - name: pd
criteria:
  - {metric: max_actuator_error, approx: 1.157e-3, rtol: 0.03}    # rad
  - {metric: max_ee_error, approx: 0.205e-3, rtol: 0.03}          # m
  - {metric: max_torque, approx: 0.0117, rtol: 0.03}              # N m
  - {metric: max_torque_norm, approx: 0.0149, rtol: 0.03}         # N m
  - {metric: rest_torque_norm, le: 1.0e-9}                        # N m: rest torques 0
  - {metric: max_null_torque, approx: 7.3e-4, rtol: 0.03}         # N m, nonzero antagonism without errors
  - {metric: null_torque_fraction, le: 0.10}                      # <= 10 % of max |c|
