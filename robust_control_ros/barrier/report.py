"""Results of a boom-barrier opening: per-period arrays, the summary metrics, and the plots.

Works on plain arrays, whether they come from a bag of a ROS run or from batch simulation, so
both paths report the same figures (docs/evaluation.md).
"""
import textwrap
from dataclasses import dataclass

import numpy as np

from robust_control_ros.barrier.metrics import IMPACT_SPEED_LIMIT, opening_metrics
from robust_control_ros.barrier.plant import Impact
from robust_control_ros.barrier.topics import FAULT_CODES
from robust_control_ros.records import as_table, controller_faults, last_match, stamp_keys

__all__ = ['OpeningRecord', 'opening_record_from_rows', 'opening_summary', 'opening_criteria', 'plot_opening',
           'SUMMARY_ROWS', 'run_summary_table', 'summary_table']


@dataclass
class OpeningRecord:
    """One opening, one entry per period k (t_k = k T after the start of the manoeuvre).

    Attributes
    ----------
    t : ndarray
        s, period start times relative to the start of the opening.
    theta_bar, omega_m : ndarray
        True bar angle (rad) and motor speed (rad/s) at t_k.
    theta_m_ref, omega_ref : ndarray
        Reference motor angle (rad) and speed (rad/s) at t_k (NaN where no controller record).
    delta : ndarray
        Duty applied over period k.
    i_mean, i_max : ndarray
        Period-mean and maximum instantaneous armature current, A.
    e_a : ndarray
        Back-EMF at t_k, V.
    impact : Impact or None
        First contact with the open stop.
    """

    t: np.ndarray
    theta_bar: np.ndarray
    omega_m: np.ndarray
    theta_m_ref: np.ndarray
    omega_ref: np.ndarray
    delta: np.ndarray
    i_mean: np.ndarray
    i_max: np.ndarray
    e_a: np.ndarray
    impact: Impact = None


def opening_record_from_rows(plant_rows, controller_rows, duration, period):
    """Join plant ground truth and controller records of a ROS run into an :class:`OpeningRecord`.

    Parameters
    ----------
    plant_rows : SampleTable or list of dict
        ``plant_state`` samples, label -> value (see :mod:`robust_control_ros.barrier.topics`).
    controller_rows : SampleTable or list of dict
        ``controller_state`` samples, label -> value.
    duration, period : float
        Length of the manoeuvre and the period T, s.

    Returns
    -------
    OpeningRecord or None
        None if the controller never started an opening.

    Notes
    -----
    Both streams carry the stamp of the measurement of t_k, which is the join key: the
    controller's update answered that measurement and the plant's record describes the period
    that measurement opened (the last controller record of a stamp counts).
    """
    controller, plant = as_table(controller_rows), as_table(plant_rows)
    if not len(controller):
        return None
    active = np.flatnonzero(controller.column('active') > 0.5)
    if not active.size:
        return None
    stamps = controller.column('stamp')[active]
    start = stamps[0]
    n = int(round(duration / period))
    if not len(plant):
        return None
    rows = np.flatnonzero(plant.column('stamp') >= start - 0.5e-6)[:n]
    if not rows.size:
        return None
    t0 = plant.column('t')[rows[0]]

    def column(key):
        return plant.column(key)[rows]

    ref = last_match(stamp_keys(plant.column('stamp')[rows]), stamp_keys(stamps))
    found = ref >= 0
    refs = active[np.maximum(ref, 0)]

    def reference(key):
        if not found.any():
            return np.full(rows.size, np.nan)
        return np.where(found, controller.column(key)[refs], np.nan)

    impact = None
    hit = np.flatnonzero(np.isfinite(plant.column('impact_speed_bar')[rows]))
    if hit.size:
        row = rows[hit[0]]
        impact = Impact(t=float(plant.column('impact_t')[row]) - float(t0),
                        omega_bar=float(plant.column('impact_speed_bar')[row]), tip_speed=np.nan)
    return OpeningRecord(t=column('t') - t0, theta_bar=column('theta_bar'), omega_m=column('omega_m'),
                         theta_m_ref=reference('theta_m_ref'), omega_ref=reference('omega_ref'),
                         delta=column('delta'), i_mean=column('i_mean'), i_max=column('i_max'),
                         e_a=column('e_a'), impact=impact)


def opening_summary(record, params):
    """Metrics of an opening (:mod:`.metrics`), plus how many periods lacked a controller record."""
    impact = record.impact
    if impact is not None and not np.isfinite(impact.tip_speed):
        impact = Impact(t=impact.t, omega_bar=impact.omega_bar, tip_speed=params.l_a * impact.omega_bar)
    metrics = opening_metrics(record.t, record.omega_m, np.nan_to_num(record.omega_ref), record.theta_bar,
                              record.i_mean, record.i_max, record.delta, impact, params)
    metrics['periods'] = int(len(record.t))
    metrics['periods_without_controller_record'] = int(np.count_nonzero(~np.isfinite(record.omega_ref)))
    return metrics


def opening_criteria(metrics, controller_rows, params, duration):
    """The verdict of a recorded opening: four criteria, each ``{criterion, value, passed}``.

    Parameters
    ----------
    metrics : dict
        :func:`opening_summary` of the opening.
    controller_rows : SampleTable or list of dict
        ``controller_state`` rows as label -> value, in recorded order.
    params : BarrierParams
        The scenario's parameters (T, the current rating i_aM).
    duration : float
        Length of the manoeuvre, s.

    Returns
    -------
    list of dict
        * the opening completed: ``t_ref`` of the last active row (s) ≥ duration − 2 T (an opening the
          controller aborted ends early; −2 T allows the last row to be missing from the bag);
        * no controller fault from the opening's start on: the rows with a non-zero ``fault``, each fault
          named with its rows in ``faults`` and in the criterion (a bag without the column has none);
        * the open-stop impact speed ≤ 0.05 rad/s at the bar (no impact passes; value null then);
        * the max period-mean current ≤ the rating i_aM (A).
    """
    controller = as_table(controller_rows)
    active = np.flatnonzero(controller.column('active', 0.0) > 0.5)
    last = float(controller.column('t_ref')[active[-1]]) if active.size else None
    end = duration - 2.0 * params.T
    faults = controller_faults(controller, FAULT_CODES)
    named = ', '.join(f'{name} ({rows})' for name, rows in faults.items())
    current = metrics.get('max_current_mean')
    return [
        {'criterion': f'opening completed: last active t_ref >= {end:.2f} s', 'value': last,
         'passed': last is not None and last >= end - 1e-9},
        {'criterion': 'no controller fault' + (f': {named}' if named else ''), 'value': sum(faults.values()),
         'passed': not faults, 'faults': faults},
        {'criterion': f'stop impact speed <= {IMPACT_SPEED_LIMIT:g} rad/s (bar)',
         'value': metrics.get('impact_speed_bar'), 'passed': bool(metrics.get('impact_ok'))},
        {'criterion': f'max period-mean current <= i_aM = {params.i_aM:g} A', 'value': current,
         'passed': current is not None and current <= params.i_aM},
    ]


def plot_opening(record, params, out_dir, title=''):
    """Write angle, speed, current and duty-cycle plots (PNG) of an opening into ``out_dir``.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from pathlib import Path

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    deg = 180.0 / np.pi
    t = record.t
    panels = {
        'angle.png': ('bar angle [deg]', [(record.theta_bar * deg, 'bar angle θ'),
                                         (record.theta_m_ref * params.N_g * deg, 'reference θ*')]),
        'speed.png': ('motor speed [rad/s]', [(record.omega_m, 'motor speed ω_m'),
                                             (record.omega_ref, 'reference ω*')]),
        'current.png': ('armature current [A]', [(record.i_mean, 'period mean'),
                                                 (record.i_max, 'instantaneous max')]),
        'duty.png': ('duty cycle δ [-]', [(record.delta, 'δ')]),
    }
    written = []
    for name, (ylabel, curves) in panels.items():
        fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=110)
        for values, label in curves:
            ax.plot(t, values, label=label, drawstyle='steps-post' if name == 'duty.png' else 'default')
        if name == 'angle.png':
            ax.axhline(params.theta_f * deg, color='0.5', lw=0.8, ls='--', label='open stop')
            if record.impact is not None:
                ax.axvline(record.impact.t, color='r', lw=0.8, ls=':',
                           label=f'stop contact {record.impact.omega_bar:.3f} rad/s')
        ax.set_xlabel('time since open request [s]')
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=8)
        if title:
            ax.set_title(textwrap.fill(title, 90), fontsize=8)
        fig.tight_layout()
        path = out_dir / name
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    return written


SUMMARY_ROWS = (
    ('t99', 't99 (θ ≥ 0.99 θ_f)', 's', '{:.2f}'),
    ('t_stop', 'first contact, open stop', 's', '{:.2f}'),
    ('impact_speed_bar', 'impact speed (bar)', 'rad/s', '{:.4f}'),
    ('impact_ok', 'impact ≤ 0.05 rad/s', '', '{}'),
    ('nrmse_window', 'NRMSE (39), motion window', '', '{:.4f}'),
    ('nrmse_literal', 'NRMSE (39), r ≠ 0', '', '{:.4f}'),
    ('max_current_mean', 'max period-mean current', 'A', '{:.1f}'),
    ('max_current_inst', 'max instantaneous current', 'A', '{:.1f}'),
    ('final_angle_deg', 'final angle', 'deg', '{:.2f}'),
    ('speed_peaks', 'speed peaks (1 = no oscillation)', '', '{}'),
)


def run_summary_table(summary):
    """:func:`summary_table` of a run's ``summary.json`` content, or None when it has no figures (a run that
    stopped early)."""
    return summary_table(summary['metrics']) if 'metrics' in summary else None


def summary_table(metrics):
    """A short fixed-width table of the main figures of an opening, for the terminal."""
    lines = [f'{"metric":<36} {"value":>10}  unit', '-' * 54]
    for key, label, unit, fmt in SUMMARY_ROWS:
        value = metrics.get(key)
        text = '—' if value is None else fmt.format(value)
        lines.append(f'{label:<36} {text:>10}  {unit}')
    return '\n'.join(lines)
