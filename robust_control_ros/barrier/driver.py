"""Unidirectional phase-controlled driver: rectified supply, period-average voltage and its inverse.

One PWM period is one half-wave of the rectified mains; the MOSFET is off first and on for the last
δT of the half-wave (eq. 13, Sec. V-A). The paper averages the terminal voltage over a period (14),
finds the invertible range of that map (15)-(16), normalises it (17)-(18), writes the normalised map
in closed form (20)-(21) and inverts it (19); this module adds the clamps that make the inverse total,
and the bias of (14) with respect to a driver whose current cannot flow once v+ < e_a.

All functions accept scalars or arrays (broadcast) and return a float for scalar input.
"""
import numpy as np

from robust_control_ros.errors import CommandError

__all__ = ['E_CLAMP', 'rectified_voltage', 'averaged_voltage', 'duty_min', 'duty_max', 'voltage_min', 'voltage_max',
           'normalised_voltage', 'psi', 'driver_bias', 'ideal_average_voltage', 'fl_inverse']

#: Upper clamp of the back-EMF in the inverse, as a fraction of V̂ (package rule): keeps the range
#: ū_a,M − ū_a,m away from zero, where float64 cancellation destroys the inverse ((15) needs e ∈ [0, V̂)).
E_CLAMP = 1.0 - 1e-3


def _out(x):
    return float(x) if np.ndim(x) == 0 else x


def _ratio(e, V_hat):
    """e/V̂ restricted to [0, 1], the domain of the extreme points (15)."""
    return np.clip(np.asarray(e, dtype=float) / V_hat, 0.0, 1.0)


def rectified_voltage(params, tau):
    """Rectified mains voltage v+(τ) = max(0, V̂ |sin(πτ/T)| − n_br V_D), V (eq. 13).

    n_br = 0 is the paper's ideal bridge.

    Parameters
    ----------
    params : BarrierParams
    tau : float or array_like
        Time since the start of the period, s; the period is phase-locked so v+(0) = 0.
    """
    tau = np.asarray(tau, dtype=float)
    v = params.V_hat * np.abs(np.sin(np.pi * tau / params.T)) - params.n_br * params.V_D
    return _out(np.maximum(v, 0.0))


def averaged_voltage(delta, e, V_hat):
    """Period-average terminal voltage of the paper's driver model, ū_a(δ, e_a), V (14).

    ū_a = e_a (1 − δ) + (V̂/π)(1 − cos πδ): the terminal floats at e_a while off and follows v+
    over the whole on window (the assumption i_a > 0 throughout it, see :func:`driver_bias`).
    """
    delta = np.asarray(delta, dtype=float)
    e = np.asarray(e, dtype=float)
    return _out(e * (1.0 - delta) + V_hat / np.pi * (1.0 - np.cos(np.pi * delta)))


def duty_min(e, V_hat):
    """Duty cycle of the minimum of (14), δ_m(e) = arcsin(e/V̂)/π ∈ [0, ½] (15a).

    e is restricted to [0, V̂], where the extreme points exist.
    """
    return _out(np.arcsin(_ratio(e, V_hat)) / np.pi)


def duty_max(e, V_hat):
    """Duty cycle of the maximum of (14), δ_M(e) = 1 − δ_m(e) ∈ [½, 1] (15b)."""
    return _out(1.0 - np.asarray(duty_min(e, V_hat)))


def voltage_min(e, V_hat):
    """Smallest average voltage the driver can be asked for, ū_a,m(e) = ū_a(δ_m, e), V (16a).

    Below e_a for e_a > 0: (14) integrates v+ < e_a over the tail of a short on window.
    """
    return _out(_extreme_voltages(np.asarray(duty_min(e, V_hat)), V_hat)[0])


def voltage_max(e, V_hat):
    """Largest average voltage, ū_a,M(e) = ū_a(δ_M, e), V (16b)."""
    return _out(_extreme_voltages(np.asarray(duty_min(e, V_hat)), V_hat)[1])


def _extreme_voltages(dm, V_hat):
    """(ū_a,m, ū_a,M) of (16a, b) from δ_m."""
    s, c = np.sin(np.pi * dm), np.cos(np.pi * dm)
    return (V_hat * ((1.0 - dm) * s + (1.0 - c) / np.pi),
            V_hat * (dm * s + (1.0 + c) / np.pi))


def normalised_voltage(delta_tilde, e, V_hat, closed_form=True):
    """Normalised average voltage ũ(δ̃, e) ∈ [0, 1] on the invertible range (17c), (20).

    Parameters
    ----------
    delta_tilde : float or array_like
        Normalised duty δ̃ = (δ − δ_m)/(δ_M − δ_m) ∈ [0, 1] (17a).
    e : float or array_like
        Back-EMF e_a ∈ [0, V̂), V.
    V_hat : float
        Peak supply voltage, V.
    closed_form : bool
        True: the closed form (20) with σ = π(1 − 2δ_m), q = tan πδ_m. False: the definition (17c)
        through (14) and (16), which loses precision to cancellation as e → V̂.
    """
    dt = np.asarray(delta_tilde, dtype=float)
    dm = np.asarray(duty_min(e, V_hat))
    if not closed_form:
        u_m = np.asarray(voltage_min(e, V_hat))
        u_M = np.asarray(voltage_max(e, V_hat))
        delta = dm + (1.0 - 2.0 * dm) * dt                                          # (17b)
        return _out((np.asarray(averaged_voltage(delta, e, V_hat)) - u_m) / (u_M - u_m))
    sigma = np.pi * (1.0 - 2.0 * dm)
    q = np.tan(np.pi * dm)
    sd = sigma * dt
    return _out((q * (np.sin(sd) - sd) + 1.0 - np.cos(sd)) / (2.0 - sigma * q))


def psi(delta_tilde, e, V_hat):
    """Mismatch Ψ(δ̃, e) = ũ(δ̃, e) − sin²(πδ̃/2) between (17c) and its inverse model, closed form (21).

    Lemma 1 bounds |Ψ| < 0.01001, which is the accuracy of the feedback linearisation (Prop. 1).
    """
    dt = np.asarray(delta_tilde, dtype=float)
    dm = np.asarray(duty_min(e, V_hat))
    sigma = np.pi * (1.0 - 2.0 * dm)
    q = np.tan(np.pi * dm)
    sd = sigma * dt
    num = q * (np.sin(sd) + sigma * np.sin(0.5 * np.pi * dt) ** 2 - sd) + np.cos(np.pi * dt) - np.cos(sd)
    return _out(num / (2.0 - sigma * q))


def driver_bias(e, V_hat):
    """Bias of (14) against a driver whose current stops once v+ < e_a, c(e) = e − ū_a,m(e), V (not in the paper).

    c(e) = (V̂/π)(p sin p + cos p − 1) with p = πδ_m(e) = arcsin(e/V̂): a δ-independent upward shift
    of the true average on [δ_m, δ_M] in the limit L_a → 0, V_D → 0 ((14) integrates v+ also where v+ < e_a).
    """
    p = np.pi * np.asarray(duty_min(e, V_hat))
    return _out(V_hat / np.pi * (p * np.sin(p) + np.cos(p) - 1.0))


def ideal_average_voltage(delta, e, V_hat):
    """Period-average terminal voltage of the ideal-diode driver, ū_id(δ, e), V (not in the paper).

    ū_id = ū_a(clip(δ, δ_m, δ_M), e) + c(e): below δ_m no current flows and the terminal sits at
    e_a; above δ_M the extra on time falls where v+ < e_a and adds nothing.

    Notes
    -----
    δ_m, δ_M and c use e restricted to [0, V̂]; for e < 0 (motor driven backwards) this reduces to
    (14), for e ≥ V̂ to a value below e (no current). Both cases are outside the derivation and only
    occur in transients.
    """
    dm = np.asarray(duty_min(e, V_hat))
    dc = np.clip(np.asarray(delta, dtype=float), dm, 1.0 - dm)
    return _out(np.asarray(averaged_voltage(dc, e, V_hat)) + np.asarray(driver_bias(e, V_hat)))


def fl_inverse(u, e_meas, V_hat):
    """Duty cycle that makes the driver deliver the average voltage u: inverse (19) with saturation (Sec. V-B).

    Parameters
    ----------
    u : float or array_like
        Requested average terminal voltage (virtual input), V.
    e_meas : float or array_like
        Back-EMF from the measured speed, k_t ω̂_m, V.
    V_hat : float
        Peak supply voltage, V.

    Returns
    -------
    delta : float or ndarray
        Duty cycle in [δ_m(e_c), δ_M(e_c)] ⊂ [0, 1].
    u_s : float or ndarray
        The saturated request clip(u, ū_a,m(e_c), ū_a,M(e_c)), V; (14) then gives
        ū_a(δ, e_c) = u_s + ψ with |ψ| ≤ 0.01001 (ū_a,M − ū_a,m) (Prop. 1).

    Raises
    ------
    CommandError
        If u or e_meas is not finite.

    Notes
    -----
    e_c = clip(e_meas, 0, (1 − 1e-3) V̂): a reverse-rotating motor is treated as e = 0, and near
    e → V̂ the invertible range vanishes ((15) needs e ∈ [0, V̂)). The arccos argument is clipped to
    [−1, 1] against rounding.
    """
    u = np.asarray(u, dtype=float)
    e_meas = np.asarray(e_meas, dtype=float)
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(e_meas))):
        raise CommandError(f'fl_inverse needs finite inputs, got u={u}, e={e_meas}')
    e_c = np.minimum(np.maximum(e_meas, 0.0), E_CLAMP * V_hat)
    dm = np.arcsin(e_c / V_hat) / np.pi
    u_m, u_M = _extreme_voltages(dm, V_hat)
    u_s = np.minimum(np.maximum(u, u_m), u_M)
    arg = np.minimum(np.maximum(1.0 - 2.0 * (u_s - u_m) / (u_M - u_m), -1.0), 1.0)
    delta = dm + (1.0 - 2.0 * dm) * np.arccos(arg) / np.pi
    return _out(delta), _out(u_s)
