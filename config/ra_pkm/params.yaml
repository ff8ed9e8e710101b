# Planar 3-RRR RA-PKM with a point end-effector (chapter Sec. 2).  SI units; angles in rad.
# Single source of these values: robust_control_ros.ra_pkm.params.load_mechanism_params() reads this file.
# Arithmetic strings ("0.4/sqrt(3)", "210*pi/180") are allowed.  Values marked PROPOSED are the package's own
# choices, not the chapter's (the chapter prints no mechanism data).
# Check values with these numbers: at x = 0, q = (-0.43171784, 1.66267726, -2.52611294, 1.91063324 x3) rad,
# M_x = 0.175875 I_2 kg, limb block of G = [[3.57333e-3, 4.4667e-4], [4.4667e-4, 8.9333e-4]] kg m^2.

mechanism:
  base_side: 0.400                  # m, side L_B of the equilateral base triangle (chapter Sec. 3.3)
  # PROPOSED placement and numbering: B_i = (L_B/sqrt(3)) e(angle_i), centroid at the origin:
  # B_1 = (-0.2, -0.11547), B_2 = (0.2, -0.11547), B_3 = (0, 0.23094) m
  base_angles: ["210*pi/180", "330*pi/180", "90*pi/180"]
  l1: 0.200                         # m, proximal link ("arm segment", chapter)
  l2: 0.200                         # m, distal link (chapter)
  m1: 0.067                         # kg, PROPOSED: one arm of 0.134 kg = two segments (A-13)
  m2: 0.067                         # kg, PROPOSED
  lc1: 0.100                        # m, PROPOSED: centre of mass mid-link (uniform bar)
  lc2: 0.100                        # m, PROPOSED
  I1: "0.067*0.2**2/12"             # kg m^2 = 2.2333e-4, PROPOSED: uniform bar about its centre
  I2: "0.067*0.2**2/12"             # kg m^2, PROPOSED
  m_E: 0.0                          # kg, PROPOSED: no end-effector body (option: point mass on limb 2)
  J_m: 0.0                          # kg m^2, PROPOSED: rotor inertia neglected (variant rotor_inertia)
  working_mode: [1, 1, 1]           # PROPOSED elbow branch: q^(i+3) in (0, pi), elbow right of B_i -> x
  viscous: [0.0, 0.0, 0.0]          # N m s/rad, PROPOSED: frictionless by default
  coulomb: [0.0, 0.0, 0.0]          # N m, PROPOSED: frictionless by default
  coulomb_velocity: 0.05            # rad/s, PROPOSED scale of the smooth Coulomb law f_c tanh(qdot/v_c)
  gravity: [0.0, 0.0]               # m/s^2, PROPOSED: gravity normal to the plane (no generalized gravity)

# Energy proxy (the package's, docs/scenarios.md): i = c/k_t, copper loss R_a i^2 (direct drive, gear ratio 1 PROPOSED).
motor:
  R_a: 0.611                        # Ohm, PROPOSED: Maxon RE30 24 V winding (catalogue value, from memory)
  k_t: 25.9e-3                      # N m/A, PROPOSED: same source

# Overrides of mechanism:, selected by load_mechanism_params(variant=...).
variants:
  rotor_inertia:                    # PROPOSED option: RE30 rotor inertia on every base joint
    J_m: 3.35e-6
  segment_mass_0134:                # the other reading of "weight of one arm (134 g)" (A-13): doubles inertias
    m1: 0.134
    m2: 0.134
    I1: "0.134*0.2**2/12"
    I2: "0.134*0.2**2/12"
