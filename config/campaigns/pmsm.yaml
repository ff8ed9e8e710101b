# Robustness campaign of the PMSM (docs/campaigns.md): scheme A with the robust gains of S4 over the whole
# +-50 % box of R, L_d, L_q and B (S4 checks 8 corners of a smaller box, S5 the R = +-50 % edges with the chapter
# gains).  Criteria: S4's own (emax <= 1e-2 rad, |i_q| <= 6 A).
system: pmsm
scenario: pmsm_s4
case: "++++"
description: scheme A robust gains, R/Ld/Lq/B uniform in +-50 %
seed: 0
n: 200
chunk: 4
worst: 5
parameters:
  case.delta.R: {dist: uniform, low: -0.5, high: 0.5}
  case.delta.Ld: {dist: uniform, low: -0.5, high: 0.5}
  case.delta.Lq: {dist: uniform, low: -0.5, high: 0.5}
  case.delta.B: {dist: uniform, low: -0.5, high: 0.5}
