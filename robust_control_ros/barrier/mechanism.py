"""Bar, lever and spring-damper strut: geometry, potential energy, load torque and damping.

Energy-consistent form of the paper's (4)-(8) (Sec. III-B, III-C): the load torque is the derivative of
the potential energy, which fixes the sign of the spring term printed in (4b) (the printed sign is a
negative-stiffness spring), and the strut damper acts through the moment arm squared (b(θ) printed in (4a)
has units N s and changes sign).

Every function is vectorised over the angle argument and takes the parameter set first (any object
with the fields of :class:`~robust_control_ros.barrier.params.BarrierParams`).
"""
import numpy as np

__all__ = ['enclosed_angle', 'strut_geometry', 'strut_length', 'moment_arm', 'spring_compression', 'potential_energy',
           'load_torque', 'load_stiffness', 'bar_damping', 'total_damping', 'motor_side_load_torque']


def _out(x):
    """Plain float for a scalar result, the array otherwise."""
    return float(x) if np.ndim(x) == 0 else x


def enclosed_angle(p, theta_bar):
    """Angle at the hinge between lever tip and strut anchor, γ(θ) = β − φ + π − θ, rad (Sec. III-B, Fig. 3)."""
    return p.beta - p.phi + np.pi - np.asarray(theta_bar, dtype=float)


def strut_geometry(p, theta_bar):
    """Strut length l_s(θ) (m) and signed moment arm h(θ) (m) of (4).

    Parameters
    ----------
    p : BarrierParams
    theta_bar : float or array_like
        Bar angle θ, rad (0 = closed, π/2 = open).

    Returns
    -------
    l_s, h : float or ndarray
        l_s = sqrt(d² + l_ℓ² − 2 d l_ℓ cos γ) and h = l_ℓ d sin γ / l_s; note dl_s/dθ = −h.

    Notes
    -----
    Needs only d, l_ℓ, β and φ, so it serves the computation of the pre-compression s0 itself.
    """
    gamma = enclosed_angle(p, theta_bar)
    l_s = np.sqrt(p.d ** 2 + p.l_l ** 2 - 2.0 * p.d * p.l_l * np.cos(gamma))
    h = p.l_l * p.d * np.sin(gamma) / l_s
    return _out(l_s), _out(h)


def strut_length(p, theta_bar):
    """Strut length l_s(θ), m (4)."""
    return strut_geometry(p, theta_bar)[0]


def moment_arm(p, theta_bar):
    """Signed moment arm h(θ) = l_ℓ d sin γ / l_s = ds/dθ, m (4).

    Negative on [0, π/2] for the PROPOSED geometry, so a compressed spring assists opening.
    """
    return strut_geometry(p, theta_bar)[1]


def spring_compression(p, theta_bar):
    """Spring compression s(θ) = l_s0 − l_s(θ) + s0, m; positive when compressed (4)."""
    return _out(p.l_s0 - np.asarray(strut_length(p, theta_bar)) + p.s0)


def potential_energy(p, theta_bar):
    """Potential energy V(θ) = ½ k_s s² + ½ g m_a l_a sin θ, J (its derivative is τ_r of (4b), corrected).

    The load torque :func:`load_torque` is its derivative; that identity is what fixes the sign of
    the spring term of (4b).
    """
    s = np.asarray(spring_compression(p, theta_bar))
    return _out(0.5 * p.k_s * s ** 2 + p.G * np.sin(np.asarray(theta_bar, dtype=float)))


def load_torque(p, theta_bar):
    """Load torque at the bar τ_r(θ) = k_s s h + ½ g m_a l_a cos θ = dV/dθ, N m (4b, corrected).

    Positive τ_r opposes opening: it is the torque the motor must supply at the bar to hold θ.
    """
    l_s, h = strut_geometry(p, theta_bar)
    s = p.l_s0 - np.asarray(l_s) + p.s0
    return _out(p.k_s * s * np.asarray(h) + p.G * np.cos(np.asarray(theta_bar, dtype=float)))


def load_stiffness(p, theta_bar):
    """Slope dτ_r/dθ, N m/rad (positive at θ_e means a stable balance).

    Notes
    -----
    dτ_r/dθ = k_s (h² + s dh/dθ) − G sin θ with dh/dθ = (h² − l_ℓ d cos γ)/l_s, obtained from
    dγ/dθ = −1 and dl_s/dθ = −h.
    """
    theta = np.asarray(theta_bar, dtype=float)
    l_s, h = (np.asarray(v) for v in strut_geometry(p, theta))
    s = p.l_s0 - l_s + p.s0
    dh = (h ** 2 - p.l_l * p.d * np.cos(enclosed_angle(p, theta))) / l_s
    return _out(p.k_s * (h ** 2 + s * dh) - p.G * np.sin(theta))


def bar_damping(p, theta_bar):
    """Strut damping seen at the bar b(θ) = b_s h(θ)², N m s/rad (4a, corrected)."""
    h = np.asarray(moment_arm(p, theta_bar))
    return _out(p.b_s * h ** 2)


def total_damping(p, theta_bar):
    """Motor-side viscous damping b_tot(θ) = b_mg + b(θ) N_g²/η, N m s/rad (8)."""
    return _out(p.b_mg + np.asarray(bar_damping(p, theta_bar)) * p.N_g ** 2 / p.eta)


def motor_side_load_torque(p, theta_m, omega_m, tau_w=0.0):
    """Smooth part of the motor-side load, N m: (τ_r(N_g θ_m) + τ_w) N_g/η + b_tot ω_m.

    Parameters
    ----------
    p : BarrierParams
    theta_m : float or array_like
        Motor angle, rad.
    omega_m : float or array_like
        Motor speed, rad/s.
    tau_w : float or array_like
        External (wind) torque at the bar, N m, positive opposing opening.

    Returns
    -------
    float or ndarray
        The torque the motor works against apart from Coulomb friction, i.e. eq. (6) without
        τ_c sgn ω_m plus the viscous term of (9); the net accelerating torque is k_t i_a minus this
        minus the Coulomb term.

    Notes
    -----
    The Coulomb term is left out because sgn ω_m is undefined at rest: the plant resolves it with
    Karnopp stick-slip logic, model-based design with tanh(ω_m/ω_ε).
    """
    theta_bar = p.N_g * np.asarray(theta_m, dtype=float)
    tau_bar = np.asarray(load_torque(p, theta_bar)) + np.asarray(tau_w, dtype=float)
    viscous = np.asarray(total_damping(p, theta_bar)) * np.asarray(omega_m, dtype=float)
    return _out(tau_bar * p.N_g / p.eta + viscous)
