"""Figures of merit of the RA-PKM scenarios (docs/scenarios.md) from closed-loop logs.

Conventions (the package's rules, so that every run is measured the same way):

* the antagonistic ("null-space") torque is η̂ᵀc with η̂ at the **true plant** q, as |η̂ᵀc|; "in motion" is
  t ∈ [1, 6) s; the controller's own value at q̂ is ``*_est``;
* "rest" is t ≥ 7.5 s, the start window [0.8, 1.0) s;
* energies sum over all samples × Ts (exact for zero-order-held torques), including the rest phases;
  mechanical work sums c_i,k · (q^i_{k+1} − q^i_k), also exact for ZOH.
"""
import math

import numpy as np

from robust_control_ros.criteria import CriterionResult

__all__ = ['MOTION', 'REST', 'START', 'ALL', 'SWITCH_THRESHOLD', 'METRICS', 'COMPARISONS', 'VECTOR_METRICS',
           'metric_value', 'comparison_value', 'evaluate', 'summary']

#: Default windows [t0, t1) in s.
MOTION = (1.0, 6.0)
REST = (7.5, math.inf)
START = (0.8, 1.0)
ALL = (-math.inf, math.inf)
#: A sample-to-sample torque change above this counts as a switch (S9; one encoder count is 15 mN·m), N·m.
SWITCH_THRESHOLD = 1e-3

#: Metric name -> (unit, default window, description). Vector metrics return arrays (one entry per motor).
METRICS = {
    'max_ee_error': ('m', ALL, 'max |x - x^d|'),
    'rest_ee_error': ('m', REST, 'mean |x - x^d|'),
    'max_actuator_error': ('rad', ALL, 'max |wrap(q_a - q_a^d)| (true angles)'),
    'max_torque': ('N m', ALL, 'max |c_i|'),
    'max_torque_norm': ('N m', ALL, 'max |c|'),
    'max_demand_norm': ('N m', ALL, 'max |c| before the torque limit'),
    'time_of_max_torque': ('s', ALL, 'time of max |c_i|'),
    'rest_torque': ('N m', REST, 'mean c (vector)'),
    'rest_torque_norm': ('N m', REST, 'max |c|'),
    'rest_torque_prediction_error': ('-', REST, '|mean c - c0_linear| / |c0_linear| (PD, chapter (13)-(14) corrected)'),
    'max_null_torque': ('N m', MOTION, 'max |eta_hat(q)^T c| at the true q'),
    'null_torque_fraction': ('-', MOTION, 'max |eta_hat(q)^T c| / max |c|'),
    'max_null_torque_est': ('N m', ALL, 'max |eta_hat(q_hat)^T c| at the controller estimate'),
    'rest_null_torque': ('N m', REST, 'mean |eta_hat(q)^T c|'),
    'rest_null_fraction': ('-', REST, 'mean |eta_hat(q)^T c| / mean |c|'),
    'mean_null_torque': ('N m', REST, '|mean eta_hat(q)^T c| (signed mean)'),
    'null_ratio_start': ('-', ALL, '|eta_hat(q)^T c| / |c| at the first sample'),
    'null_ratio_start_est': ('-', ALL, '|eta_hat(q_hat)^T c| / |c| at the first sample'),
    'torque_norm_start': ('N m', ALL, '|c| at the first sample'),
    'max_torque_jump': ('N m', ALL, 'max |c_i(t_k) - c_i(t_k-1)|'),
    'torque_switches': ('-', REST, f'samples with max |dc_i| > {SWITCH_THRESHOLD:g} N m'),
    'pair_switches': ('-', ALL, 'changes of the pair of (27)'),
    'min_pair_det': ('-', ALL, 'min det(A1 A1^T) of the chosen pair'),
    'max_cond_J1': ('-', ALL, 'max cond(J_1) of the minimal coordinates'),
    'copper_energy': ('W s', ALL, 'sum R_a (c_i/k_t)^2 Ts (vector)'),
    'torque_squared_integral': ('N^2 m^2 s', ALL, 'sum c_i^2 Ts (vector)'),
    'mechanical_work': ('W s', ALL, 'sum c_i dq_i (vector)'),
    'mechanical_work_sum': ('W s', ALL, 'sum over motors of the mechanical work'),
}
#: Metrics comparing a run ("case") with another run ("against"), over their common samples.
COMPARISONS = {
    'ee_difference': ('m', 'max |x_a - x_b|'),
    'torque_difference': ('N m', 'max |c_a,i - c_b,i|'),
    'max_torque_ratio': ('-', 'max |c_a,i| / max |c_b,i|'),
    'copper_energy_ratio': ('-', 'max over motors of E_cu,a / E_cu,b (< 1: every motor saves energy)'),
    'work_sum_difference': ('W s', '|sum W_a - sum W_b|'),
}
VECTOR_METRICS = ('rest_torque', 'copper_energy', 'torque_squared_integral', 'mechanical_work')


def _mask(t, window):
    lo, hi = window
    return (t >= lo) & (t < hi)


def _max(x):
    return float(np.max(x)) if np.size(x) else math.nan


def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def metric_value(log, metric, window=None):
    """Value of one metric of :data:`METRICS` on a :class:`~robust_control_ros.ra_pkm.simulate.RaPkmLog`.

    Parameters
    ----------
    log : RaPkmLog
    metric : str
    window : (float, float), optional
        [t0, t1) in s; default: the metric's own window in :data:`METRICS`.

    Returns
    -------
    float or numpy.ndarray
        NaN (or NaN entries) when the window holds no sample or the signal does not exist in this run.
    """
    unit, default, _ = METRICS[metric]
    window = default if window is None else window
    t = log.t
    m = _mask(t, window)
    Ts = log.Ts
    c = log.c
    if metric == 'max_ee_error':
        return _max(np.hypot(*log.ee_error[m].T))
    if metric == 'rest_ee_error':
        e = np.hypot(*log.ee_error[m].T)
        return float(np.mean(e)) if e.size else math.nan
    if metric == 'max_actuator_error':
        return _max(np.abs(_wrap(log.q[m, :3] - log.q_des[m])))
    if metric == 'max_torque':
        return _max(np.abs(c[m]))
    if metric == 'max_torque_norm':
        return _max(np.linalg.norm(c[m], axis=1))
    if metric == 'max_demand_norm':
        return _max(np.linalg.norm(log.c_raw[m], axis=1))
    if metric == 'time_of_max_torque':
        if not np.any(m):
            return math.nan
        return float(t[m][np.argmax(np.max(np.abs(c[m]), axis=1))])
    if metric == 'rest_torque':
        return np.mean(c[m], axis=0) if np.any(m) else np.full(3, math.nan)
    if metric == 'rest_torque_norm':
        return _max(np.linalg.norm(c[m], axis=1))
    if metric == 'rest_torque_prediction_error':
        if log.prediction is None or not np.any(m):
            return math.nan
        pred = log.prediction
        return float(np.linalg.norm(np.mean(c[m], axis=0) - pred) / np.linalg.norm(pred))
    null = np.abs(log.null_torque)
    if metric == 'max_null_torque':
        return _max(null[m])
    if metric == 'null_torque_fraction':
        return _max(null[m]) / _max(np.linalg.norm(c[m], axis=1))
    if metric == 'max_null_torque_est':
        return _max(np.abs(log.null_torque_est[m]))
    if metric == 'rest_null_torque':
        return float(np.mean(null[m])) if np.any(m) else math.nan
    if metric == 'rest_null_fraction':
        return float(np.mean(null[m]) / np.mean(np.linalg.norm(c[m], axis=1))) if np.any(m) else math.nan
    if metric == 'mean_null_torque':
        return abs(float(np.mean(log.null_torque[m]))) if np.any(m) else math.nan
    if metric in ('null_ratio_start', 'null_ratio_start_est', 'torque_norm_start'):
        if not t.size:
            return math.nan
        norm = float(np.linalg.norm(c[0]))
        if metric == 'torque_norm_start':
            return norm
        value = log.null_torque[0] if metric == 'null_ratio_start' else log.null_torque_est[0]
        return abs(float(value)) / norm
    if metric in ('max_torque_jump', 'torque_switches'):
        jumps = np.max(np.abs(np.diff(c, axis=0)), axis=1) if len(c) > 1 else np.empty(0)
        jm = m[1:]
        if metric == 'max_torque_jump':
            return _max(jumps[jm])
        return float(np.count_nonzero(jumps[jm] > SWITCH_THRESHOLD))
    if metric == 'pair_switches':
        pair = log.pair[m]
        return float(np.count_nonzero(np.diff(pair) != 0)) if pair.size else math.nan
    if metric == 'min_pair_det':
        d = log.pair_det[m]
        return float(np.nanmin(d)) if np.any(np.isfinite(d)) else math.nan
    if metric == 'max_cond_J1':
        d = log.cond_J1[m]
        return float(np.nanmax(d)) if np.any(np.isfinite(d)) else math.nan
    if metric == 'copper_energy':
        return log.R_a * np.sum((c[m] / log.k_t) ** 2, axis=0) * Ts
    if metric == 'torque_squared_integral':
        return np.sum(c[m] ** 2, axis=0) * Ts
    if metric in ('mechanical_work', 'mechanical_work_sum'):
        work = np.sum(c[m] * log.dq_a[m], axis=0)
        return work if metric == 'mechanical_work' else float(np.sum(work))
    raise KeyError(metric)


def comparison_value(log_a, log_b, metric):
    """Value of one metric of :data:`COMPARISONS` between two runs, over their common samples."""
    n = min(log_a.t.size, log_b.t.size)
    if n == 0:
        return math.nan
    if metric == 'ee_difference':
        return _max(np.hypot(*(log_a.x[:n] - log_b.x[:n]).T))
    if metric == 'torque_difference':
        return _max(np.abs(log_a.c[:n] - log_b.c[:n]))
    if metric == 'max_torque_ratio':
        return _max(np.abs(log_a.c[:n])) / _max(np.abs(log_b.c[:n]))
    if metric == 'copper_energy_ratio':
        return _max(metric_value(log_a, 'copper_energy') / metric_value(log_b, 'copper_energy'))
    if metric == 'work_sum_difference':
        return abs(metric_value(log_a, 'mechanical_work_sum') - metric_value(log_b, 'mechanical_work_sum'))
    raise KeyError(metric)


def evaluate(logs, criteria):
    """Check every criterion of a scenario on its runs.

    Parameters
    ----------
    logs : dict
        Case name -> RaPkmLog.
    criteria : sequence of robust_control_ros.criteria.Criterion
        From the scenario file (:func:`robust_control_ros.ra_pkm.scenarios.load_ra_pkm_scenario`); a
        criterion without ``cases`` is checked on every case, a comparison (argument ``against``) with the
        run of that other case.

    Returns
    -------
    list of robust_control_ros.criteria.CriterionResult
        One per criterion and case. A run that stopped early (controller refused, plant left its workspace)
        fails every criterion not marked ``or_failed`` in the file; a NaN metric fails.
    """
    results = []
    for cr in criteria:
        against = cr.arg('against')
        for case in (cr.cases or list(logs)):
            log = logs[case]
            if against:
                value = comparison_value(log, logs[against], cr.metric)
                failed = log.failed or logs[against].failed
            else:
                value = metric_value(log, cr.metric, cr.window)
                failed = log.failed
            results.append(CriterionResult(cr, value, cr.check(value, failed), case=case))
    return results


def summary(log):
    """Headline figures of a run as a dict (floats and per-motor lists)."""
    names = ('max_ee_error', 'rest_ee_error', 'max_actuator_error', 'max_torque', 'max_torque_norm',
             'max_null_torque', 'rest_torque', 'rest_torque_norm', 'max_torque_jump', 'copper_energy',
             'mechanical_work', 'pair_switches')
    out = {}
    for name in names:
        v = metric_value(log, name)
        out[name] = v.tolist() if np.ndim(v) else v
    out['failed'] = log.failed
    out['t_end'] = float(log.t[-1]) if log.t.size else 0.0
    return out
