"""How a PMSM scenario runs over ROS 2 (read by the runner, robust_control_ros.ros.bringup).

The plant goes back to its initial state with its load clock at 0, then the trajectory starts with the
next measurement (docs/interfaces.md).
"""
from robust_control_ros.lockstep import reset_start_time, ros_period
from robust_control_ros.records import lockstep_figures

__all__ = ['START_SERVICES', 'RECORDED_TOPICS', 'period', 'start_time', 'progress_text', 'summarise']

START_SERVICES = ('plant_simulator/reset', 'pmsm_hosm_controller/start')
RECORDED_TOPICS = ('joint_states', 'commands', 'controller_state', 'plant_state')


period = ros_period


start_time = reset_start_time


def progress_text(scenario, row):
    return f'rotor at {row[2]:6.3f} rad'


def summarise(scenario, out_dir, bag, summary):
    """The scenario's verdict on the recorded run (:func:`robust_control_ros.pmsm.report.verdict`) and plots.

    ``bag`` is the run's :class:`robust_control_ros.bags.RecordedBag`; its two record streams are read as arrays.
    """
    from robust_control_ros.pmsm.report import log_from_rows, plot_run, verdict

    ns = scenario.namespace
    log, info = log_from_rows(bag.table(f'{ns}/plant_state'), bag.table(f'{ns}/controller_state'),
                              duration=scenario.duration)
    for topic in ('plant_state', 'controller_state'):   # the log holds what the rest needs
        bag.drop(f'{ns}/{topic}')
    summary['case'] = scenario.case
    summary['rate_hz'] = round(1.0 / scenario.ros['tau'], 3)
    summary['execution'] = scenario.execution
    summary['gains'] = scenario.ros['gains']
    summary['samples'] = info
    summary.update(lockstep_figures(summary))
    if log is None:
        summary['error'] = 'no trajectory sample was recorded'
        return summary
    summary.update(verdict(log, scenario.detail))
    summary['plots'] = [p.name for p in plot_run(log, out_dir, title=f'{scenario.name} ({scenario.case}) over ROS 2 '
                                                              f'at {summary["rate_hz"]:g} Hz ({scenario.execution}): {scenario.description}')]
    return summary
