"""An RA-PKM run as the user looks at it: the batch log rebuilt from the recorded topics, the verdict, plots.

The plant's ground truth (``plant_state``: true q, q̇, EE state) and the controller's record (``controller_state``:
the measurement and reference it used, its signal vector, the torque) carry the stamp of their sample; joined on it
they feed :func:`robust_control_ros.ra_pkm.simulate.record_row`, so a run over ROS 2 gives the same
:class:`~robust_control_ros.ra_pkm.simulate.RaPkmLog` — and the same metrics — as a batch run.
"""
from pathlib import Path

import numpy as np

from robust_control_ros.plots import FigureWriter
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm import metrics, topics
from robust_control_ros.ra_pkm.params import load_motor_constants
from robust_control_ros.ra_pkm.simulate import WIDTH, build, log_from_array, record_row
from robust_control_ros.records import as_table, last_match, stable_order, stamp_keys

__all__ = ['records_from_rows', 'log_from_records', 'verdict', 'headline', 'plot_run']

_SIG = topics.SIGNAL_LABELS


def records_from_rows(scenario, case, plant_rows, controller_rows, duration=None):
    """Record rows (N, WIDTH), the true q after the last sample, and bookkeeping, for one case of a run.

    Samples where the controller ran the reference and answered with its law (no safe output) are kept; a
    sample after ``duration`` is left out, as in a batch run.
    """
    parts = build(scenario, case)
    pp, pm = parts['plant'].params, parts['controller'].params
    controller, plant = as_table(controller_rows), as_table(plant_rows)
    keep = controller.column('active', 0.0) == 1.0
    if duration is not None and keep.any():
        keep &= ~(controller.column('t_ref') >= duration - 1e-9)
    rows = np.flatnonzero(keep)
    faulted = controller.column('fault')[rows] != 0.0 if rows.size else np.zeros(0, dtype=bool)
    safe = int(np.count_nonzero(faulted))
    rows = rows[~faulted]
    plant_keys = stamp_keys(plant.column('stamp')) if len(plant) else np.zeros(0, dtype=np.int64)
    keys = stamp_keys(controller.column('stamp')[rows]) if rows.size else np.zeros(0, dtype=np.int64)
    match = last_match(keys, plant_keys)
    joined = match >= 0
    joined[joined] = plant.column('left_workspace')[match[joined]] != 1.0
    c, p, keys = rows[joined], match[joined], keys[joined]
    a = np.empty((c.size, WIDTH)) if c.size else np.empty((0, 0))
    if c.size:
        t_ref = controller.column('t_ref')[c]
        q, qd = plant.columns([f'q_{i}' for i in range(6)])[p], plant.columns([f'qd_{i}' for i in range(6)])[p]
        s = plant.columns(['x', 'y', 'xd', 'yd'])[p]
        m, r = controller.columns([f'm_{i}' for i in range(6)])[c], controller.columns([f'r_{i}' for i in range(6)])[c]
        sig = controller.columns(list(_SIG))[c]
        torque = plant.columns(list(topics.COMMAND_LABELS))[p]   # what the plant applied
        for k in range(c.size):
            a[k] = record_row(pp, pm, t_ref[k], m[k], q[k], qd[k], s[k], r[k], sig[k], torque[k])
        a = a[stable_order(t_ref)]
    q_end = None
    if c.size:   # the true q of the plant's row after the last sample's (by stamp)
        unique = np.unique(plant_keys)
        after = np.searchsorted(unique, keys[-1], side='right')
        if after < unique.size:
            row = last_match(unique[after:after + 1], plant_keys)[0]
            q_end = np.array([plant.column(f'q_{i}')[row] for i in range(6)])
    left = bool(np.any(plant.column('left_workspace', 0.0) == 1.0)) if len(plant) else False
    info = {'samples': int(c.size), 'safe_output_samples': safe, 'left_workspace': left}
    return a, q_end, info, parts


def log_from_records(a, q_end, parts, stop=''):
    """The :class:`RaPkmLog` of record rows (see :func:`records_from_rows`)."""
    return log_from_array(a, q_end, parts['Ts'], load_motor_constants(), parts['prediction'], stop)


def verdict(logs, scenario, cases=None):
    """The scenario's criteria on the logs of ``cases`` (default: all in ``logs``) as a JSON-ready dict.

    A criterion comparing with a case that did not run is left out.
    """
    chosen = [cr for cr in scenario.criteria
              if all(case in logs for case in (cr.cases or ()))
              and (cr.arg('against') is None or cr.arg('against') in logs)]
    results = metrics.evaluate(logs, chosen)
    return {'criteria': [{'case': r.case, 'criterion': str(r.criterion), 'value': _jsonable(r.value),
                          'passed': r.passed} for r in results],
            'expect': scenario.expect, 'passed': all(r.passed for r in results)}


def _jsonable(value):
    v = np.asarray(value, dtype=float)
    if v.ndim:
        return [None if not np.isfinite(x) else float(x) for x in v]
    return None if not np.isfinite(v) else float(v)


def headline(log):
    """The summary figures of a run (metrics.summary), JSON-ready."""
    return {k: _jsonable(v) if isinstance(v, (float, list, np.ndarray)) else v for k, v in metrics.summary(log).items()}


def plot_run(log, params, out_dir, title=''):
    """Actuator torques, EE error, prestress and the EE path over the workspace with the singular loci (PNG)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    save = FigureWriter(out_dir, title)
    written = save.written

    t = log.t
    fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=110)
    for i in range(3):
        ax.plot(t, log.c[:, i], lw=0.9, label=f'c_{i + 1}')
    ax.set_xlabel('time [s]')
    ax.set_ylabel('motor torque [N m]')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, 'torques.png')

    fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=110)
    ax.semilogy(t, np.maximum(np.hypot(log.ee_error[:, 0], log.ee_error[:, 1]), 1e-9) * 1e3, lw=0.9)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('EE error |x − x^d| [mm]')
    ax.grid(True, which='both', alpha=0.3)
    save(fig, 'ee_error.png')

    fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=110)
    ax.plot(t, log.prestress, lw=0.9)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('prestress |η̂ᵀc| [N m]')
    ax.grid(True, alpha=0.3)
    save(fig, 'prestress.png')

    fig, ax = plt.subplots(figsize=(5.6, 5.2), dpi=110)
    _workspace_loci(ax, params.vector())
    ax.plot(log.ref[:, 0], log.ref[:, 1], color='0.5', lw=1.6, label='reference')
    ax.plot(log.x[:, 0], log.x[:, 1], lw=0.9, label='end-effector')
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.legend(fontsize=7, loc='upper right')
    save(fig, 'ee_path.png')
    return written


def _workspace_loci(ax, p, n=161):
    """Shade the reachable workspace and draw the pair singularities (a 2-actuator model's, chapter Fig. 8)."""
    span = 0.25
    xs = np.linspace(-span, span, n)
    cross = np.full((3, n, n), np.nan)
    for i, y in enumerate(xs):
        for j, x in enumerate(xs):
            if kin.reachable(p, x, y):
                cross[:, i, j] = kin.pair_cross(p, kin.inverse_kinematics(p, np.array([x, y])))
    inside = np.isfinite(cross[0]).astype(float)
    ax.contourf(xs, xs, inside, levels=[0.5, 1.5], colors=['#eef3fb'])
    styles = ('--', ':', '-.')
    for k, (a, b) in enumerate(((1, 2), (1, 3), (2, 3))):
        ax.contour(xs, xs, cross[k], levels=[0.0], colors='C3', linestyles=styles[k], linewidths=0.8)
        ax.plot([], [], color='C3', ls=styles[k], lw=0.8, label=f'singular for actuators ({a}, {b}) alone')
