# Boom barrier: the package's PROPOSED parameter set (a 4 m, 24 V DC,
# spring-balanced commercial barrier; the paper publishes no numbers).  Single source of these
# values: robust_control_ros.barrier.params.default_barrier_params() reads this file.
# SI units; motor-side quantities unless noted.  Arithmetic strings ("1/300", "pi/2") are allowed.
# Derived (not listed): V_hat = sqrt(2) V_ac = 33.941 V, T = 1/(2 f_mains) = 10 ms,
# J_a = m_a l_a^2/3 = 32 kg m^2, J_tot = 6.2794e-4 kg m^2, G = g m_a l_a/2 = 117.72 N m,
# s0 = 0.046297 m (spring pre-compression balancing gravity at theta_e).

# supply and driver
V_ac: 24.0          # V rms, transformer secondary
f_mains: 50.0       # Hz; one PWM/control period = one half-wave
V_D: 0.7            # V, flyback (and bridge) diode drop
n_br: 0             # -, bridge diode drops in v+ (0 = ideal bridge as in the paper, 2 = realistic)
i_aM: 20.0          # A, max period-mean driver current (the OCP uses 0.5 i_aM)

# DC motor
R_a: 0.8            # Ohm, armature resistance
L_a: 0.8e-3         # H, armature inductance (tau_e = L_a/R_a = 1 ms)
k_t: 0.07           # N m/A = V s/rad, torque and back-EMF constant

# gearbox (worm + spur stage)
N_g: 1/300          # -, bar rad per motor rad
eta: 0.70           # -, efficiency
J_mg: 1.2e-4        # kg m^2, rotor + worm, motor side
b_mg: 2.5e-4        # N m s/rad, viscous friction, motor side
tau_c: 0.075        # N m, Coulomb friction, motor side

# bar (ideal rod)
l_a: 4.0            # m, length
m_a: 6.0            # kg, mass with accessories

# balancing spring-damper strut
k_s: 15000.0        # N/m, stiffness (15 N/mm)
l_s0: 0.300         # m, free length of the strut
l_l: 0.10           # m, lever length
d: 0.30             # m, hinge-to-anchor distance
phi: pi/2           # rad, lever angle on the bar (lever perpendicular to the bar)
beta: 4*pi/3        # rad, anchor direction (only beta - phi = 5 pi/6 matters)
b_s: 3000.0         # N s/m, strut damper

# misc
g: 9.81             # m/s^2
theta_e: pi/4       # rad (bar), balance angle; fixes s0
theta_f: pi/2       # rad (bar), open position = open end stop
omega_eps: 1.0      # rad/s (motor), tanh smoothing of Coulomb friction in model-based design
rho: 40.0           # rad/s, disk radius of the LMI pole region (package choice, 1/8 of pi/T)
