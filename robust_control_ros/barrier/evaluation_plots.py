"""Figures of the evaluation: one run in the style of the paper's Fig. 11, controllers compared as in Fig. 12,
and the distributions of the robustness sweep. PNG files, matplotlib's Agg backend (no display needed).
"""
import textwrap
from pathlib import Path

import numpy as np

from robust_control_ros.barrier.metrics import IMPACT_SPEED_LIMIT

__all__ = ['plot_run', 'plot_comparison', 'plot_sweep', 'evaluation_figures']


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _finish(fig, axes, path, title):
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc='best', fontsize=7)
    if title:
        fig.suptitle(textwrap.fill(title, 95), fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    _pyplot().close(fig)
    return path


def plot_run(log, path, title=''):
    """One opening in the style of the paper's Fig. 11: speed tracking, current, voltage split, duty cycle.

    Parameters
    ----------
    log : ClosedLoopLog
        A run of the feedback-linearising PD (for the production PD the voltage panel is empty: it
        has no voltage loop).
    path : str or Path
        PNG file to write.
    title : str
        Figure title.

    Returns
    -------
    pathlib.Path

    Notes
    -----
    Panels: reference r = ω_m* and true ω_m (rad/s, motor side); period-mean and peak instantaneous
    armature current (A) with the OCP bound 0.5 i_aM; requested voltage u = u_ff + u_fb split into
    feed-forward and feedback, and the saturated u_s the inverse (19) realises (V); duty cycle δ.
    """
    plt = _pyplot()
    p = log.params
    fig, axes = plt.subplots(4, 1, figsize=(7.5, 9.0), dpi=110, sharex=True)
    axes[0].plot(log.t, log.omega_ref, 'k--', lw=1.0, label='reference r = ω_m*')
    axes[0].plot(log.t, log.omega_m, lw=1.2, label='motor speed ω_m')
    if np.any(log.omega_m_meas != log.omega_m):
        axes[0].plot(log.t, log.omega_m_meas, lw=0.6, alpha=0.6, label='measured ω̂_m')
    axes[0].set_ylabel('speed [rad/s]')
    axes[1].plot(log.t, log.i_mean, lw=1.0, label='period mean')
    axes[1].plot(log.t, log.i_max, lw=0.6, alpha=0.7, label='instantaneous max')
    axes[1].axhline(0.5 * p.i_aM, color='r', ls=':', lw=0.8, label='0.5 i_aM')
    axes[1].set_ylabel('current i_a [A]')
    axes[2].plot(log.t, log.u_ff, lw=1.0, label='feed-forward u_ff')
    axes[2].plot(log.t, log.u_fb, lw=1.0, label='feedback u_fb')
    axes[2].plot(log.t, log.u_s, 'k', lw=0.6, alpha=0.7, label='saturated u_s')
    axes[2].set_ylabel('average voltage [V]')
    axes[3].step(log.t, log.delta_applied, where='post', lw=0.8, label='applied δ')
    axes[3].set_ylim(-0.05, 1.05)
    axes[3].set_ylabel('duty cycle δ [-]')
    axes[3].set_xlabel('time since the open request [s]')
    if log.impact is not None:
        for ax in axes:
            ax.axvline(log.impact.t, color='r', lw=0.7, ls='--')
        axes[0].plot([], [], 'r--', lw=0.7, label=f'open-stop contact, {log.impact.omega_bar:.3f} rad/s')
    return _finish(fig, axes, path, title)


def plot_comparison(runs, path, title=''):
    """Controllers on the same axes, in the style of the paper's Fig. 12.

    Parameters
    ----------
    runs : sequence of (str, ClosedLoopLog)
        Label and log of each controller, all on the same reference.
    path : str or Path
        PNG file to write.
    title : str
        Figure title.

    Returns
    -------
    pathlib.Path

    Notes
    -----
    Panels: speed ω_m with the reference r (rad/s); speed error r − ω_m (rad/s), the quantity the
    NRMSE (39) measures; bar angle (deg) with the open stop; period-mean current (A).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(7.5, 9.0), dpi=110, sharex=True)
    first = runs[0][1]
    deg = 180.0 / np.pi
    axes[0].plot(first.t, first.omega_ref, 'k--', lw=1.0, label='reference r')
    axes[2].plot(first.t, first.theta_m_ref * first.params.N_g * deg, 'k--', lw=1.0, label='reference θ*')
    axes[2].axhline(90.0, color='0.5', lw=0.8, ls=':', label='open stop')
    for label, log in runs:
        m = log.metrics()
        axes[0].plot(log.t, log.omega_m, lw=1.0, label=f'{label} (NRMSE {m["nrmse_window"]:.4f})')
        axes[1].plot(log.t, log.omega_ref - log.omega_m, lw=0.9, label=label)
        axes[2].plot(log.t, log.theta_bar * deg, lw=1.0, label=label)
        axes[3].plot(log.t, log.i_mean, lw=0.9, label=label)
    axes[0].set_ylabel('motor speed [rad/s]')
    axes[1].set_ylabel('speed error r − ω_m [rad/s]')
    axes[2].set_ylabel('bar angle [deg]')
    axes[3].set_ylabel('period-mean current [A]')
    axes[3].set_xlabel('time since the open request [s]')
    return _finish(fig, axes, path, title)


def _ecdf(ax, values, label):
    v = np.sort(np.asarray(values, dtype=float))
    ax.step(v, np.arange(1, v.size + 1) / v.size, where='post', lw=1.0, label=label)


def plot_sweep(result, path):
    """Empirical distribution functions of the sweep: window NRMSE, stop impact speed, max current.

    Parameters
    ----------
    result : SweepResult
    path : str or Path

    Returns
    -------
    pathlib.Path

    Notes
    -----
    A plant on which the bar never touches the open stop counts as impact speed 0. The impact panel
    marks the PROPOSED safety target 0.05 rad/s (docs/evaluation.md).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12.0, 3.8), dpi=110)
    for c in result.controllers:
        _ecdf(axes[0], result.values(c.key, 'nrmse_window'), c.title)
        _ecdf(axes[1], result.values(c.key, 'impact_speed_bar'), c.title)
        _ecdf(axes[2], result.values(c.key, 'max_current_mean'), c.title)
    axes[0].set_xlabel('NRMSE (39), motion window [-]')
    axes[0].set_xscale('log')
    axes[1].axvline(IMPACT_SPEED_LIMIT, color='r', ls=':', lw=0.8, label='target 0.05 rad/s')
    axes[1].set_xlabel('bar speed at the open stop [rad/s] (0 = no contact)')
    axes[2].set_xlabel('max period-mean current [A]')
    for ax in axes:
        ax.set_ylabel('fraction of plants')
    return _finish(fig, axes, path, f'{len(result.plants)} random plants (seed {result.seed}): J, friction, k_t, '
                                    f'R_a ±20 %, constant wind ±10 N·m')


def evaluation_figures(table, out_dir):
    """The evaluation's standard figures from the logs of ``table`` (cells without a log are skipped).

    Written: ``fig11_S0_lmi_20_pi6.png`` (proposed, nominal), ``fig11_S0_ff.png`` (feed-forward only
    running ahead into the stop), ``fig12_S0.png`` (proposed vs production on S0) and
    ``fig12_S9.png`` (the three LMI points vs production in the worst case).

    Returns
    -------
    list of pathlib.Path
    """
    out_dir = Path(out_dir)
    logs = table.logs
    written = []
    for scenario, key in (('S0', 'lmi_20_pi6'), ('S0', 'ff')):
        if (scenario, key) in logs:
            title = f'{scenario}: {table.controller(key).title}'
            written.append(plot_run(logs[(scenario, key)], out_dir / f'fig11_{scenario}_{key}.png', title))
    for scenario, keys in (('S0', ('lmi_20_pi6', 'baseline')),
                           ('S9', ('lmi_10_pi6', 'lmi_20_pi6', 'lmi_30_pi18', 'baseline'))):
        runs = [(table.controller(k).title, logs[(scenario, k)]) for k in keys if (scenario, k) in logs]
        if len(runs) > 1:
            title = f'{scenario}: proposed (LMI) vs production PD. {table.descriptions.get(scenario, "")}'
            written.append(plot_comparison(runs, out_dir / f'fig12_{scenario}.png', title))
    return written
