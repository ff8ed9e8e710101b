"""A PMSM run as the user looks at it: the log rebuilt from the recorded topics, the scenario's verdict, plots.

The plant's ground truth (``plant_state``) and the controller's record with its estimates (``controller_state``)
carry the stamp of the measurement they belong to; joined on it they give the same
:class:`~robust_control_ros.pmsm.simulate.PmsmLog` a batch run gives, with the trajectory time of the
controller as the time axis, so one set of metrics and plots serves both.
"""
from pathlib import Path

import numpy as np

from robust_control_ros.plots import FigureWriter
from robust_control_ros.pmsm import metrics
from robust_control_ros.pmsm.simulate import PmsmLog
from robust_control_ros.records import as_table, last_match, stable_order, stamp_keys

__all__ = ['PLOTS', 'log_from_rows', 'verdict', 'plot_run']

#: Plots of :func:`plot_run`, after the chapter's Figs. 2–12: file -> what it shows.
PLOTS = {
    'tracking.png': 'reference and position; tracking error',
    'voltages.png': 'u_d, u_q',
    'currents.png': 'i_d, i_q true and observed',
    'load_torque.png': 'load torque and its estimate',
}


def log_from_rows(plant_rows, controller_rows, duration=None):
    """Join the two record streams of a run into a :class:`PmsmLog` over the samples of the trajectory.

    Parameters
    ----------
    plant_rows, controller_rows : SampleTable or list of dict
        Labelled rows (``robust_control_ros.pmsm.topics``) of ``plant_state`` and ``controller_state``; the last
        plant row of a stamp joins.
    duration : float, optional
        Samples with t_ref ≥ duration (the hold after the trajectory) are left out, as in a batch run.

    Returns
    -------
    (PmsmLog, dict)
        The log (samples where the controller ran the trajectory and the plant recorded the period; the
        voltages are those the plant applied) and bookkeeping: samples joined, samples with a safe output,
        the plant's time at the first trajectory sample (the offset of the load profile's clock).
        None for the log if no trajectory sample was recorded.
    """
    controller, plant = as_table(controller_rows), as_table(plant_rows)
    active = controller.column('active', 0.0) == 1.0
    keep = active.copy()
    if duration is not None and keep.any():
        keep &= ~(controller.column('t_ref') >= duration - 1e-9)
    rows = np.flatnonzero(keep)
    match = (last_match(stamp_keys(controller.column('stamp')[rows]), stamp_keys(plant.column('stamp')))
             if rows.size and len(plant) else np.full(rows.size, -1))
    c, p = rows[match >= 0], match[match >= 0]
    info = {'samples': int(c.size), 'safe_output_samples': int(np.count_nonzero(controller.column('fault', 0.0)[c]
                                                                                 != 0.0)),
            'active_controller_samples': int(np.count_nonzero(active))}
    if not c.size:
        return None, info
    order = stable_order(controller.column('t_ref')[c])
    c, p = c[order], p[order]
    sources = ([(controller, 't_ref', c)] + [(plant, k, p) for k in ('theta', 'omega', 'i_d', 'i_q')]
               + [(controller, 'theta_ref', c)] + [(plant, k, p) for k in ('u_d', 'u_q', 'T_l')]
               + [(controller, k, c) for k in ('z0', 'z1', 'z2', 'z3', 'speed_est', 'i_d_est', 'i_q_est',
                                               'load_torque_est')]
               + [(plant, k, p) for k in ('diverged', 't')])
    a = np.empty((c.size, len(sources)))
    for j, (table, key, index) in enumerate(sources):   # one column at a time: no copy of the whole log
        a[:, j] = table.column(key)[index]
    diverged_at = np.flatnonzero(a[:, 17] > 0.5)
    stop = ''
    if diverged_at.size:
        stop = f'the plant diverged at t = {a[diverged_at[0], 0]:.4g} s'
        a = a[:diverged_at[0]]
    info['load_clock_offset_s'] = float(a[0, 18] - a[0, 0]) if len(a) else float('nan')
    z = a[:, 9:13]
    if np.all(np.isnan(z[:, 3])):
        z = z[:, :3]
    log = PmsmLog(t=a[:, 0], theta=a[:, 1], omega=a[:, 2], i_d=a[:, 3], i_q=a[:, 4], theta_ref=a[:, 5],
                  u_d=a[:, 6], u_q=a[:, 7], T_l=a[:, 8], z=z, x2_hat=a[:, 13], x3_hat=a[:, 14], x4_hat=a[:, 15],
                  tl_hat=a[:, 16], diverged=bool(stop), stop_reason=stop)
    return log, info


def verdict(log, scenario):
    """Headline metrics and the scenario's criteria on ``log``: a JSON-ready dict with ``passed``."""
    results = metrics.evaluate(log, scenario.criteria)
    return {'metrics': {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                        for k, v in metrics.summary(log).items()},
            'criteria': [{'criterion': str(r.criterion), 'value': None if not np.isfinite(r.value) else r.value,
                          'passed': r.passed} for r in results],
            'expect': scenario.expect,
            'passed': all(r.passed for r in results)}


def plot_run(log, out_dir, title=''):
    """Write the plots of :data:`PLOTS` (PNG) for ``log`` into ``out_dir``; return the paths written.

    The load-torque plot is written only when the run had a load or an estimate of it.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    t = log.t
    save = FigureWriter(out_dir, title)
    written = save.written

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.0, 5.4), dpi=110, sharex=True)
    ax1.plot(t, log.theta_ref, label='reference θ_ref', lw=1.6, color='0.6')
    ax1.plot(t, log.theta, label='position θ', lw=0.9)
    ax1.set_ylabel('angle [rad]')
    ax1.legend(loc='best', fontsize=8)
    ax2.plot(t, log.theta - log.theta_ref, lw=0.8)
    ax2.set_ylabel('error θ − θ_ref [rad]')
    ax2.set_xlabel('trajectory time [s]')
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    save(fig, 'tracking.png')

    fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=110)
    ax.plot(t, log.u_d, label='u_d', lw=0.8)
    ax.plot(t, log.u_q, label='u_q', lw=0.8)
    ax.set_ylabel('voltage [V]')
    ax.set_xlabel('trajectory time [s]')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    save(fig, 'voltages.png')

    fig, axes = plt.subplots(2, 1, figsize=(7.0, 5.4), dpi=110, sharex=True)
    for ax, true, observed, name in ((axes[0], log.i_d, log.x3_hat, 'i_d'), (axes[1], log.i_q, log.x4_hat, 'i_q')):
        ax.plot(t, true, label=f'{name} true', lw=0.9)
        if np.any(np.isfinite(observed)):
            ax.plot(t, observed, label=f'{name} observed', lw=0.8, ls='--')
        ax.set_ylabel(f'{name} [A]')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    axes[1].set_xlabel('trajectory time [s]')
    save(fig, 'currents.png')

    if np.any(log.T_l != 0.0) or np.any(np.isfinite(log.tl_hat)):
        fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=110)
        ax.plot(t, log.T_l, label='load torque T_l', lw=1.4, color='0.5')
        if np.any(np.isfinite(log.tl_hat)):
            ax.plot(t, log.tl_hat, label='estimate T̃_l', lw=0.8)
        ax.set_ylabel('torque [N m]')
        ax.set_xlabel('trajectory time [s]')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=8)
        save(fig, 'load_torque.png')
    return written
