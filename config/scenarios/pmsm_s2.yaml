# PMSM scenario S2 (package scenario after chapter Sec. 2.2.1, parameter uncertainty).
# Schema: robust_control_ros/pmsm/scenarios.py (module docstring); read with load_pmsm_scenario('pmsm_s2').
# Scheme A, chapter gains, inductance and friction errors (dR, dLd, dLq, dB) = (0, ±0.25, ±0.25, ±0.2):
# four corners (+,+,+), (-,-,-), (+,-,+), (-,+,-). Reference value (independent re-run): worst emax 9.32e-3 rad (Euler).
system: pmsm
name: pmsm_s2
spec: "chapter Sec. 2.2.1 (scheme A), Fig. 2 under parameter errors, package scenario S2"
description: scheme A, chapter gains, L_d/L_q/B corners
expect: pass
duration: 4.0
tau: 1.25e-4
n_sub: 4
reference: {A: pi/2, omega: pi}
load: {kind: none}
controller: {scheme: A, gains: scheme_a_chapter, discretization: euler}
cases:
  - {name: "+++", delta: {Ld: 0.25, Lq: 0.25, B: 0.2}}
  - {name: "---", delta: {Ld: -0.25, Lq: -0.25, B: -0.2}}
  - {name: "+-+", delta: {Ld: 0.25, Lq: -0.25, B: 0.2}}
  - {name: "-+-", delta: {Ld: -0.25, Lq: 0.25, B: -0.2}}
ros: {tau: 1.0e-3, gains: scheme_a_1khz}   # over ROS 2: the 1 kHz time-scaled preset (docs/performance.md)
criteria:
  - {metric: emax, le: 2.0e-2}     # rad
