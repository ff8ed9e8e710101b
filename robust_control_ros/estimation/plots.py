"""Fit-vs-data figures of offline identifications (PNG, matplotlib with the Agg backend)."""
from pathlib import Path

__all__ = ['plot_fit']


def plot_fit(result, path, title=''):
    """Measured output, the model's simulated output and their difference over time, for one OfflineResult.

    Parameters
    ----------
    result : OfflineResult
        From :func:`~robust_control_ros.estimation.offline.fit_record`.
    path : str or Path
        PNG to write.
    title : str
        Shown before the estimates.

    Returns
    -------
    Path or None
        None when the fit has no rows to show.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    est = result.estimate
    rows = est.rows
    if not rows or rows.get('y') is None or rows['y'].size == 0:
        return None
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 1, figsize=(8.0, 5.5), dpi=100, sharex=True)
    t = rows['t']
    axes[0].plot(t, rows['y'], '.', ms=1.5, label='measured')
    axes[0].plot(t, rows['y_model'], lw=0.9, label='model (simulated)')
    unit = 'A' if rows['y_name'] in ('current', 'i_d') else 'rad/s'
    axes[0].set_ylabel(f'{rows["y_name"]} [{unit}]')
    axes[0].legend(fontsize=8)
    axes[1].plot(t, rows['y'] - rows['y_model'], lw=0.5)
    axes[1].set_ylabel('measured − model')
    axes[1].set_xlabel('t [s]')
    text = ', '.join(f'{n} = {v:.4g} ± {s:.2g}' for n, v, s in zip(est.names, est.values, est.std_dev) if n != 'delay')
    if result.flux:
        text += f', Phi = {result.flux["value"]:.4g}'
    fig.suptitle(f'{title} ({est.method}, d = {result.selected_delay}): {text}\n'
                 f'NRMSE {est.nrmse:.4f}, status {est.status}, warnings {", ".join(result.warnings) or "none"}',
                 fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
