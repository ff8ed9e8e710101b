"""Figures of merit of one opening manoeuvre (NRMSE (39) of Sec. VII and the package's metrics,
docs/evaluation.md).

Everything is computed from per-period samples k = 0 … N−1 at t_k = kT and returned as plain Python
values (float, int, bool or None), so a result serialises to JSON as is.
"""
import math

import numpy as np
from scipy.signal import find_peaks

__all__ = ['OPEN_FRACTION', 'IMPACT_SPEED_LIMIT', 'WINDOW_FRACTION', 'LITERAL_FRACTION', 'PEAK_PROMINENCE', 'nrmse',
           'opening_metrics']

#: Fraction of the open angle π/2 that counts as "open" for t99.
OPEN_FRACTION = 0.99
#: PROPOSED safety target on the bar speed at the open stop, rad/s (≤ 0.2 m/s at a 4 m tip).
IMPACT_SPEED_LIMIT = 0.05
#: Motion window of the NRMSE: samples where r_k exceeds this fraction of max r (r_i ≠ 0 in (39) is ill-defined
#: when the reference creeps at 0.1 % of its peak).
WINDOW_FRACTION = 0.01
#: "Non-zero" threshold of the literal NRMSE index set, relative to max r.
LITERAL_FRACTION = 1e-12
#: Prominence of a counted speed peak, relative to max r (oscillation count).
PEAK_PROMINENCE = 0.02


def nrmse(r, y, index):
    """Normalised RMS tracking error ‖r_I − y_I‖₂ / ‖r_I − mean(r_I)‖₂ of (39) on the index set I.

    Returns None when I is empty or r is constant on it. The centring uses mean(r_I), not the
    mean over all samples as (39) writes (package rule: that would be ≈ 25 % lower).
    """
    r_i = np.asarray(r, dtype=float)[index]
    y_i = np.asarray(y, dtype=float)[index]
    if r_i.size == 0:
        return None
    spread = np.linalg.norm(r_i - r_i.mean())
    if spread == 0.0:
        return None
    return float(np.linalg.norm(r_i - y_i) / spread)


def _first_time(t, mask):
    hits = np.flatnonzero(mask)
    return float(t[hits[0]]) if hits.size else None


def _fraction(mask):
    return float(np.mean(mask)) if mask.size else None


def opening_metrics(t, omega_true, omega_ref, theta_bar, i_mean, i_max, delta, impact, params):
    """Metrics of one opening (docs/evaluation.md, docs/scenarios.md).

    Parameters
    ----------
    t : array_like
        Period start times t_k, s.
    omega_true : array_like
        True motor speed ω_m(t_k), rad/s.
    omega_ref : array_like
        Reference speed r_k = ω_m*(t_k), rad/s.
    theta_bar : array_like
        True bar angle θ(t_k), rad.
    i_mean, i_max : array_like
        Mean and largest instantaneous current of each period, A.
    delta : array_like
        Duty cycle of each period.
    impact : Impact or None
        First contact with the open stop.
    params : BarrierParams
        Plant parameters (k_t for the back-EMF, l_a for the tip speed).

    Returns
    -------
    dict
        ``nrmse_window`` (I = {r_k > 0.01 max r}), ``nrmse_literal`` (I = {|r_k| > 1e-12 max r});
        ``t99`` (first t_k with θ ≥ 0.99 π/2, s); ``t_stop`` (time of the first open-stop contact at
        sub-step resolution, s); ``impact_speed_bar`` (rad/s), ``impact_tip_speed`` (m/s),
        ``impact_ok`` (True when there was no impact or it was ≤ 0.05 rad/s); ``max_current_mean``,
        ``max_current_inst`` (A); ``speed_peaks`` (local maxima of ω_m with prominence ≥ 0.02 max r;
        1 = no oscillation); ``final_angle_deg``; ``max_e_a`` (V); ``frac_delta_0``,
        ``frac_delta_1``. A figure that is not defined (no impact, stroke never reached, no motion in
        the reference) is None.

    Raises
    ------
    ValueError
        If the sample arrays differ in length.
    """
    arrays = [np.asarray(a, dtype=float) for a in (t, omega_true, omega_ref, theta_bar, i_mean, i_max, delta)]
    n = arrays[0].size
    if any(a.ndim != 1 or a.size != n for a in arrays):
        raise ValueError('opening_metrics needs 1-D sample arrays of equal length')
    t, y, r, theta, i_mean, i_max, delta = arrays
    r_max = float(np.max(r)) if n else 0.0
    if r_max > 0.0:
        window = r > WINDOW_FRACTION * r_max
        literal = np.abs(r) > LITERAL_FRACTION * r_max
        peaks, _ = find_peaks(y, prominence=PEAK_PROMINENCE * r_max)
        nrmse_window, nrmse_literal, speed_peaks = nrmse(r, y, window), nrmse(r, y, literal), int(peaks.size)
    else:
        nrmse_window = nrmse_literal = speed_peaks = None
    if impact is not None:
        impact_speed, tip_speed, t_stop = float(impact.omega_bar), float(impact.tip_speed), float(impact.t)
    else:
        impact_speed = tip_speed = t_stop = None
    return {
        'nrmse_window': nrmse_window,
        'nrmse_literal': nrmse_literal,
        't99': _first_time(t, theta >= OPEN_FRACTION * 0.5 * math.pi),
        't_stop': t_stop,
        'impact_speed_bar': impact_speed,
        'impact_tip_speed': tip_speed,
        'impact_ok': bool(impact_speed is None or impact_speed <= IMPACT_SPEED_LIMIT),
        'max_current_mean': float(np.max(i_mean)) if n else None,
        'max_current_inst': float(np.max(i_max)) if n else None,
        'speed_peaks': speed_peaks,
        'final_angle_deg': float(np.degrees(theta[-1])) if n else None,
        'max_e_a': float(params.k_t * np.max(y)) if n else None,
        'frac_delta_0': _fraction(delta <= 0.0),
        'frac_delta_1': _fraction(delta >= 1.0),
    }
