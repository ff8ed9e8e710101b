# PMSM of the chapter's simulations, Leroy-Somer "DutyMax 95 DSC 060300" (chapter Sec. 2.2.1, 2.2.2).
# Single source of these values: robust_control_ros.pmsm.params.default_motor_params() reads this file.
# SI units; theta and Omega are MECHANICAL angle and speed.  Arithmetic strings ("1/300") are allowed.
# Torque convention: power-invariant dq, T_em = P (psi_d i_q - psi_q i_d), no 3/2 factor (chapter (27)).
# Derived with these values (J = 0.0037): k1..k10 = 19.135, 276.49, -0.91892, -122.22, 0.37778, 37.037,
# -300.88, -23.824, -970.59, 294.12 (chapter eq. (32)); K_t = P psi_f = 1.023 N m/A;
# L_d/R = 8.18 ms, L_q/R = 1.03 ms, J/B = 1.09 s; decoupling singularity at i_d = -14.45 A.

motor:
  P: 3               # -, pole pairs
  R: 3.3             # Ohm, stator resistance
  Ld: 0.027          # H, d-axis inductance
  Lq: 0.0034         # H, q-axis inductance (as printed; equals B's value, possible transcription error)
  B: 0.0034          # N m s/rad, viscous friction
  psi_f: 0.341       # Wb, permanent-magnet flux linkage
  J: 0.0037          # kg m^2, the chapter's Sec. 2.2.2 value: default of the reference scenarios (package rule)

# Overrides of the motor above, selected by default_motor_params(variant=...).
variants:
  # The chapter's Sec. 2.2.1 inertia (scheme A section); 10x smaller, k1..k3 scale by 10.
  # Informative runs only: the chapter's scheme-A gains cannot hold a 2 N m load with it
  # (B T_l/J^2 = 4.97e4 rad/s^3 >> alpha2 = 3300).
  J_small:
    J: 0.00037
  # Sensitivity variant (the printed L_q equals B's value): non-salient machine with L_q = L_d.
  equal_inductances:
    Lq: 0.027
