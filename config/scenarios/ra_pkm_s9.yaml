# RA-PKM scenario S9 (package scenario, optional; chapter Sec. 3.2): encoder quantisation 2 pi/4096, no offset.
# The null-space part of the quantised error jumps as counts change: torques keep switching at rest under
# PD and PD + AF alike (~200 switches in 1 s), PD holds a mean antagonistic torque |eta^T c| of ~6.5e-3 N m,
# the AF ~0.
# Note: the prototype's "AF std ~4e-3 N m" matches the std of the AF torques at rest (3.6, 2.9, 4.2 mN m here), not
# of their antagonistic part (3.5e-6 N m here).
system: ra_pkm
name: ra_pkm_s9
spec: "chapter Sec. 3.2 (AF under encoder quantisation), package scenario S9"
description: encoder quantisation, PD vs PD + antagonism filter
expect: pass
duration: 8.0
reference: {kind: triangle}
plant: {quantization: "2*pi/4096"}
controller: {mode: pd}
cases:
  - name: pd
  - name: af
    controller: {mode: pd_af}
criteria:
  - {metric: torque_switches, window: [7.0, 8.0], gt: 50}                        # both: persistent switching
  - {metric: rest_null_torque, case: pd, window: [7.0, 8.0], approx: 6.5e-3, rtol: 0.1}   # N m, mean |eta^T c|
  - {metric: rest_null_torque, case: af, window: [7.0, 8.0], le: 1.0e-4}         # N m, ~0
