"""Figures of merit of the visual-servo scenarios (docs/scenarios.md) and their pass criteria.

Conventions:

* Errors are those the controller saw, φ̃ = φ − φ_d (after latency); ``true_*`` metrics use
  q − φ_d. Angles are reported in degrees, times in s, torques in V.
* A window [t0, t1) holds the frames with t0 ≤ t_k < t1 (W1 = [0, 5), W2 = [5, 15) in S1); its "end" is its
  last frame (4.98 s and 14.98 s at 50 Hz) and its "start" its first.
* Settle(δ) = t_last − t0 with t_last the time of the **last** frame in the window with |φ̃_j| > δ, 0 if none;
  inf if even the window's last frame violates (not settled).
"""
import math

import numpy as np

from robust_control_ros.criteria import CriterionResult

__all__ = ['METRICS', 'OPS', 'metric_value', 'criterion_value', 'evaluate', 'summary']

_DEG = 180.0 / math.pi

#: Metric name -> (unit, per-joint (3 values) or scalar, required parameter or None).
METRICS = {
    'settle': ('s', 'joint', 'threshold_deg'),
    'err_end': ('deg', 'joint', None),            # φ̃ at the window's last frame (signed)
    'abs_err_end': ('deg', 'joint', None),
    'true_err_end': ('deg', 'joint', None),       # q − φ_d at the window's last frame (signed)
    'abs_err_max': ('deg', 'joint', None),
    'abs_true_err_max': ('deg', 'joint', None),
    'err_rms': ('deg', 'joint', None),
    'phi_end': ('deg', 'joint', None),            # measured φ at the window's last frame
    'tau_at': ('V', 'joint', 'at'),               # τ at the frame nearest ``at`` s
    'tau_end': ('V', 'joint', None),
    'tau_peak': ('V', 'joint', None),             # max |τ_j|
    'tau_peak_ratio': ('', 'joint', None),        # max |τ_j| / |τ_j(window start)|
    'tau_std': ('V', 'joint', None),
    'q_std': ('deg', 'joint', None),
    'recon_rms': ('deg', 'joint', None),          # φ_rec − q over frames with a reconstruction
    'recon_max': ('deg', 'joint', None),
    'static_offset_dev': ('deg', 'joint', None),  # |φ̃(end) − φ̃*|, φ̃* the static equilibrium of the true plant
    'offset_bound_ratio': ('', 'scalar', None),   # ‖φ̃(end)‖ / (guaranteed offset bound)
    'frames_outside': ('frames', 'scalar', None),  # a true feature outside the 320x240 image
    'frames_lost': ('frames', 'scalar', None),     # the tracker refused (image path)
    'v_max_increase': ('V rad', 'scalar', None),   # largest V_{k+1} − V_k within each constant-φ_d window
}
OPS = ('le', 'gt', 'near')


def _window_mask(log, window):
    t = log.t
    if window is None:
        return np.ones(t.shape, dtype=bool)
    lo, hi = window
    return (t >= lo - 1e-9) & (t < hi - 1e-9)


def _settle(t, err, t0, delta):
    out = np.zeros(3)
    for j in range(3):
        viol = np.flatnonzero(np.abs(err[:, j]) > delta)
        if viol.size == 0:
            out[j] = 0.0
        elif viol[-1] == err.shape[0] - 1:
            out[j] = math.inf
        else:
            out[j] = t[viol[-1]] - t0
    return out


def _lyapunov_increase(log, mask):
    from robust_control_ros.visual_servo.lyapunov import lyapunov_trajectory
    cfg = log.config
    worst = -math.inf
    for lo, hi in log.windows():
        sel = np.flatnonzero(mask & (log.t >= lo - 1e-9) & (log.t < hi - 1e-9))
        if sel.size < 2:
            continue
        v = lyapunov_trajectory(log.q[sel], log.qd[sel], log.z[sel], log.phi_d[sel], cfg.arm, cfg.gains)
        worst = max(worst, float(np.max(np.diff(v))))
    return worst


def metric_value(log, metric, window=None, threshold_deg=None, at=None):
    """Value of one metric of :data:`METRICS` on a :class:`~robust_control_ros.visual_servo.simulate.VisualServoLog`.

    Parameters
    ----------
    log : VisualServoLog
    metric : str
    window : (float, float), optional
        [t0, t1) in s; default the whole run.
    threshold_deg : float
        δ of ``settle``, deg.
    at : float
        Time of ``tau_at``, s.

    Returns
    -------
    numpy.ndarray shape (3,) or float
        NaN where the window holds no frame.
    """
    kind = METRICS[metric][1]
    nan = np.full(3, math.nan) if kind == 'joint' else math.nan
    if metric == 'tau_at':
        if not log.t.size:
            return nan
        k = int(np.argmin(np.abs(log.t - at)))
        return log.tau[k].copy() if abs(log.t[k] - at) <= 0.5 / log.config.frame_rate + 1e-9 else nan
    mask = _window_mask(log, window)
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return nan
    first, last = idx[0], idx[-1]
    e = log.error
    if metric == 'settle':
        t0 = window[0] if window is not None else 0.0
        return _settle(log.t[idx], e[idx], t0, math.radians(threshold_deg))
    if metric == 'err_end':
        return _DEG * e[last]
    if metric == 'abs_err_end':
        return _DEG * np.abs(e[last])
    if metric == 'true_err_end':
        return _DEG * log.true_error[last]
    if metric == 'abs_err_max':
        return _DEG * np.max(np.abs(e[idx]), axis=0)
    if metric == 'abs_true_err_max':
        return _DEG * np.max(np.abs(log.true_error[idx]), axis=0)
    if metric == 'err_rms':
        return _DEG * np.sqrt(np.mean(e[idx] ** 2, axis=0))
    if metric == 'phi_end':
        return _DEG * log.phi[last]
    if metric == 'tau_end':
        return log.tau[last].copy()
    if metric == 'tau_peak':
        return np.max(np.abs(log.tau[idx]), axis=0)
    if metric == 'tau_peak_ratio':
        with np.errstate(divide='ignore', invalid='ignore'):
            return np.max(np.abs(log.tau[idx]), axis=0) / np.abs(log.tau[first])
    if metric == 'tau_std':
        return np.std(log.tau[idx], axis=0)
    if metric == 'q_std':
        return _DEG * np.std(log.q[idx], axis=0)
    if metric in ('recon_rms', 'recon_max'):
        r = log.phi_rec[idx] - log.q[idx]
        r = r[np.all(np.isfinite(r), axis=1)]
        if not r.size:
            return nan
        return _DEG * (np.sqrt(np.mean(r ** 2, axis=0)) if metric == 'recon_rms' else np.max(np.abs(r), axis=0))
    if metric in ('static_offset_dev', 'offset_bound_ratio'):
        from robust_control_ros.visual_servo.lyapunov import offset_bound, static_offset
        cfg = log.config
        if metric == 'static_offset_dev':
            return _DEG * np.abs(e[last] - static_offset(log.phi_d[last], cfg.gains, cfg.arm))
        return float(np.linalg.norm(e[last]) / offset_bound(log.phi_d[last], cfg.gains, cfg.arm))
    if metric == 'frames_outside':
        return float(np.count_nonzero(log.outside[idx]))
    if metric == 'frames_lost':
        return float(np.count_nonzero(log.lost[idx]))
    if metric == 'v_max_increase':
        return _lyapunov_increase(log, mask)
    raise KeyError(metric)


def criterion_value(log, criterion):
    """The metric of ``criterion`` on ``log``, reduced over the joints if its ``reduce`` argument asks."""
    v = metric_value(log, criterion.metric, criterion.window, criterion.arg('threshold_deg'), criterion.arg('at'))
    if criterion.arg('reduce') == 'max':
        v = float(np.max(v))
    return v


def evaluate(log, criteria):
    """Check every criterion on a log; a diverged run fails each criterion not marked ``or_diverged``.

    Parameters
    ----------
    log : VisualServoLog
    criteria : sequence of robust_control_ros.criteria.Criterion
        From the scenario file (:func:`robust_control_ros.visual_servo.scenarios.load_visual_servo_scenario`).

    Returns
    -------
    list of robust_control_ros.criteria.CriterionResult
    """
    out = []
    for c in criteria:
        value = criterion_value(log, c) if log.t.size else math.nan
        out.append(CriterionResult(c, value, c.check(value, log.diverged)))
    return out


def summary(log):
    """Headline figures of a run: per window settle(1°), settle(0.1°), φ̃ at the end, q − φ_d at the end,
    torque peaks; the counts of frames with a feature outside the image and with a lost feature."""
    out = {'windows': [], 'frames_outside': metric_value(log, 'frames_outside'),
           'frames_lost': metric_value(log, 'frames_lost'), 'lost_reasons': dict(log.lost_reasons),
           'diverged': log.diverged, 't_end': float(log.t[-1]) if log.t.size else 0.0}
    for w in log.windows():
        out['windows'].append({
            'window': w,
            'settle_1deg': metric_value(log, 'settle', w, threshold_deg=1.0).tolist(),
            'settle_0.1deg': metric_value(log, 'settle', w, threshold_deg=0.1).tolist(),
            'err_end_deg': metric_value(log, 'err_end', w).tolist(),
            'true_err_end_deg': metric_value(log, 'true_err_end', w).tolist(),
            'tau_peak': metric_value(log, 'tau_peak', w).tolist(),
        })
    return out
