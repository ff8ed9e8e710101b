# PMSM scenario S6 (package scenario after chapter Sec. 2.2.2, Fig. 7-9).
# Schema: robust_control_ros/pmsm/scenarios.py (module docstring); read with load_pmsm_scenario('pmsm_s6').
# Scheme B (dynamic extension, continuous voltages), recommended time-scaled set: alpha1 = 5; alpha2 = 1e6 TOTAL
# (alpha_b = 50, lam_c2 = 11.892); differentiators (56) 4.7434/11 (L = 10), (58) 112.82/251.98/2121.3/2.2e6.
# Nominal plant, no load (scheme B tolerates no load above ~0.04 N m). Case a: measured i_d for s1 and in A0', B0;
# case b: observer in the loop (position sensor only). Reference (re-run): a 2.4e-5 rad, 9.9e-5 rad/s, 6.3e-5 A,
# 1.16e-3 A; b 8.2e-5 rad, 1.2e-4 rad/s, 8.5e-5 A, 1.18e-3 A.
system: pmsm
name: pmsm_s6
spec: "chapter Sec. 2.2.2 (scheme B, observer), package scenario S6"
description: scheme B, recommended gains, nominal, (a) measured i_d, (b) observer in the loop
expect: pass
duration: 4.0
tau: 1.25e-4
n_sub: 4
reference: {A: pi/2, omega: pi}
load: {kind: none}
controller: {scheme: B, gains: scheme_b_recommended, observer_in_loop: true, discretization: euler}
cases:
  - {name: a_measured_currents, observer_in_loop: false}
  - {name: b_observer_in_loop, observer_in_loop: true}
criteria:
  - {metric: emax, le: 1.0e-3}        # rad
  - {metric: speed_err, le: 1.0e-3}   # rad/s, t >= 0.5 s
  - {metric: id_err, le: 5.0e-4}      # A, t >= 0.5 s
  - {metric: iq_err, le: 5.0e-3}      # A, t >= 0.5 s
