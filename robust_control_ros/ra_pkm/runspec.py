"""How an RA-PKM scenario runs over ROS 2 (read by the runner, robust_control_ros.ros.bringup).

Each case runs on its own (plant reset to the initial EE position, then the reference starts); its record rows
are kept in ``records.npz`` so that, once every case has run, :func:`aggregate` evaluates the criteria that
compare cases (energy with and without the antagonism filter, ...) exactly as the batch check does.
"""
from pathlib import Path

import numpy as np

from robust_control_ros.lockstep import reset_start_time, ros_period
from robust_control_ros.records import lockstep_figures

__all__ = ['START_SERVICES', 'RECORDED_TOPICS', 'RECORDS', 'period', 'start_time', 'progress_text', 'summarise',
           'aggregate']

START_SERVICES = ('plant_simulator/reset', 'ra_pkm_controller/start')
RECORDED_TOPICS = ('joint_states', 'commands', 'controller_state', 'plant_state')
RECORDS = 'records.npz'


period = ros_period


start_time = reset_start_time


def progress_text(scenario, row):
    return f'case {scenario.case}'


def summarise(scenario, out_dir, bag, summary):
    """Headline metrics, this case's criteria and plots of a recorded run, added to ``summary``.

    ``bag`` is the run's :class:`robust_control_ros.bags.RecordedBag`; its two record streams are read as arrays.
    """
    from robust_control_ros.ra_pkm.report import headline, log_from_records, plot_run, records_from_rows, verdict

    ns = scenario.namespace
    detail = scenario.detail
    case = scenario.case
    a, q_end, info, parts = records_from_rows(detail, case, bag.table(f'{ns}/plant_state'),
                                              bag.table(f'{ns}/controller_state'), duration=scenario.duration)
    for topic in ('plant_state', 'controller_state'):   # the records hold what the rest needs
        bag.drop(f'{ns}/{topic}')
    summary['case'] = case
    summary['rate_hz'] = round(1.0 / scenario.ros['tau'], 3)
    summary['samples'] = info
    summary.update(lockstep_figures(summary))
    if not len(a):
        summary['error'] = 'no controlled sample was recorded'
        return summary
    stop = 'the plant left its workspace' if info['left_workspace'] else ''
    np.savez(Path(out_dir) / RECORDS, a=a, q_end=np.full(6, np.nan) if q_end is None else q_end,
             stop=np.array(stop))
    log = log_from_records(a, q_end, parts, stop)
    summary['metrics'] = headline(log)
    summary.update(verdict({case: log}, detail))
    summary['plots'] = [p.name for p in plot_run(log, parts['plant'].params, out_dir,
                                                 title=f'{scenario.name} ({case}) over ROS 2: {scenario.description}')]
    return summary


def aggregate(scenario, out_dir, case_dirs, summary):
    """All criteria of the scenario on the recorded cases (comparisons included) and a prestress overlay."""
    from robust_control_ros.ra_pkm.report import log_from_records, verdict
    from robust_control_ros.ra_pkm.simulate import build

    logs = {}
    for case, directory in case_dirs.items():
        path = Path(directory) / RECORDS
        if not path.is_file():
            continue
        data = np.load(path)
        q_end = None if np.isnan(data['q_end']).any() else data['q_end']
        logs[case] = log_from_records(data['a'], q_end, build(scenario.detail, case), str(data['stop']))
    if not logs:
        return summary
    summary.update(verdict(logs, scenario.detail))
    summary['passed'] = summary['passed'] and len(logs) == len(case_dirs)
    summary['copper_energy'] = {case: log.metrics()['copper_energy'] for case, log in logs.items()}
    summary['plots'] = [_plot_prestress(logs, out_dir, scenario)]
    return summary


def _plot_prestress(logs, out_dir, scenario):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=110)
    for case, log in logs.items():
        ax.plot(log.t, log.prestress, lw=0.9, label=case)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('prestress |η̂ᵀc| [N m]')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.suptitle(f'{scenario.name}: prestress of every case (over ROS 2)', fontsize=9)
    fig.tight_layout()
    path = Path(out_dir) / 'prestress_cases.png'
    fig.savefig(path)
    plt.close(fig)
    return path.name
