"""Figures of merit of the PMSM scenarios (docs/scenarios.md) computed from a closed-loop log.

Tracking error e_k = θ(t_k) − θ_ref(t_k) at the controller samples; emax over all samples, erms over
t ≥ 0.5 s; observer errors over t ≥ 0.5 s; torque-estimate error on the load plateau t ∈ (1.75, 3.0) s.
"""
import math

import numpy as np

from robust_control_ros.criteria import CriterionResult

__all__ = ['T_STEADY', 'PLATEAU', 'METRICS', 'WINDOWED_METRICS', 'metric_value', 'evaluate', 'summary']

#: Start of the window of erms and of the observer errors (from 0.5 s, the package's rule), s.
T_STEADY = 0.5
#: Default plateau window of the torque-estimate errors (scenario S3), s.
PLATEAU = (1.75, 3.0)

#: Metric names usable in scenario criteria, with their units.
METRICS = {
    'emax': 'rad',          # max |e| over the run (or the window)
    'erms': 'rad',          # rms e over t >= 0.5 s (or the window)
    'id_max': 'A',          # max |i_d|
    'iq_max': 'A',          # max |i_q|
    'ud_max': 'V',          # max |u_d|
    'uq_max': 'V',          # max |u_q|
    'speed_err': 'rad/s',   # max |x̃2 − Ω| over t >= 0.5 s
    'id_err': 'A',          # max |x̃3 − i_d| over t >= 0.5 s
    'iq_err': 'A',          # max |x̃4 − i_q| over t >= 0.5 s
    'tl_bias': 'N m',       # |mean(T̃_l − T_l)| on the plateau
    'tl_err_max': 'N m',    # max |T̃_l − T_l| on the plateau
}
#: Metrics whose time window a criterion may set.
WINDOWED_METRICS = ('emax', 'erms', 'speed_err', 'id_err', 'iq_err', 'tl_bias', 'tl_err_max')


def _mask(t, window, default):
    lo, hi = default if window is None else window
    m = t >= lo
    if hi is not None:
        m &= t < hi
    return m


def _max_abs(x):
    x = np.asarray(x, dtype=float)
    return float(np.max(np.abs(x))) if x.size else math.nan


def metric_value(log, metric, window=None):
    """Value of one metric of :data:`METRICS` on a :class:`~robust_control_ros.pmsm.simulate.PmsmLog`.

    Parameters
    ----------
    log : PmsmLog
        Closed-loop record (possibly cut at divergence).
    metric : str
        A key of :data:`METRICS`.
    window : (float, float), optional
        Time window [t0, t1) in s for the metrics of :data:`WINDOWED_METRICS`; defaults: emax the whole
        run, erms and observer errors t ≥ 0.5 s, torque errors the plateau (1.75, 3.0) s.

    Returns
    -------
    float
        NaN when the log holds no sample in the window or lacks the signal (e.g. no observer).
    """
    t = log.t
    if metric in ('emax', 'erms'):
        e = log.theta - log.theta_ref
        if metric == 'emax':
            return _max_abs(e[_mask(t, window, (0.0, None))])
        sel = e[_mask(t, window, (T_STEADY, None))]
        return float(np.sqrt(np.mean(sel ** 2))) if sel.size else math.nan
    if metric in ('id_max', 'iq_max', 'ud_max', 'uq_max'):
        return _max_abs(getattr(log, {'id_max': 'i_d', 'iq_max': 'i_q', 'ud_max': 'u_d', 'uq_max': 'u_q'}[metric]))
    if metric in ('speed_err', 'id_err', 'iq_err'):
        est, true = {'speed_err': (log.x2_hat, log.omega), 'id_err': (log.x3_hat, log.i_d),
                     'iq_err': (log.x4_hat, log.i_q)}[metric]
        m = _mask(t, window, (T_STEADY, None))
        return _max_abs((est - true)[m])
    if metric in ('tl_bias', 'tl_err_max'):
        lo, hi = PLATEAU if window is None else window
        m = (t > lo) & (t < hi)
        err = (log.tl_hat - log.T_l)[m]
        if not err.size:
            return math.nan
        return abs(float(np.mean(err))) if metric == 'tl_bias' else _max_abs(err)
    raise KeyError(metric)


def evaluate(log, criteria):
    """Check every criterion on a log.

    Parameters
    ----------
    log : PmsmLog
    criteria : sequence of robust_control_ros.criteria.Criterion
        From the scenario file (:func:`robust_control_ros.pmsm.scenarios.load_pmsm_scenario`).

    Returns
    -------
    list of robust_control_ros.criteria.CriterionResult
        A diverged run fails each criterion not marked ``or_diverged`` (docs/scenarios.md, "expected failure").
        A metric that is NaN on a finished run fails.
    """
    results = []
    for c in criteria:
        value = metric_value(log, c.metric, c.window)
        results.append(CriterionResult(c, value, c.check(value, log.diverged)))
    return results


def summary(log):
    """The headline figures of a run as a dict (emax, erms, peaks; observer/torque errors where logged)."""
    out = {name: metric_value(log, name) for name in ('emax', 'erms', 'id_max', 'iq_max', 'ud_max', 'uq_max')}
    if np.any(np.isfinite(log.x3_hat)):
        out.update({name: metric_value(log, name) for name in ('speed_err', 'id_err', 'iq_err')})
    if np.any(np.isfinite(log.tl_hat)):
        out.update({name: metric_value(log, name) for name in ('tl_bias', 'tl_err_max')})
    out['diverged'] = log.diverged
    out['t_end'] = float(log.t[-1]) if log.t.size else 0.0
    return out
