"""How a boom-barrier scenario runs over ROS 2 (read by the runner, robust_control_ros.ros.bringup)."""
from robust_control_ros.records import lockstep_figures

__all__ = ['START_SERVICES', 'RECORDED_TOPICS', 'START_SIGNAL', 'period', 'start_time', 'progress_text', 'summarise']

#: Trigger services under the namespace that start the experiment, called in order.
START_SERVICES = ('barrier_controller/open',)
#: Topics of the namespace that must be recorded from the first period on.
RECORDED_TOPICS = ('joint_states', 'commands', 'controller_state', 'plant_state')
#: The opening begins with the first controller_state row flagged active (the measurement after the request).
START_SIGNAL = ('controller_state', 'active')


def period(scenario):
    """The driver's period T = 1/(2 f_mains), s."""
    return 0.5 / scenario.sections['params']['f_mains']


def start_time(rows):
    """Plant time of the plant_state row of the opening's first measurement, s."""
    return rows[0][1] if rows else None


def progress_text(scenario, row):
    """What the progress line shows besides the time: the bar angle."""
    return f'bar at {row[2] * scenario.sections["params"]["N_g"] * 57.29578:5.1f} deg'


def summarise(scenario, out_dir, bag, summary):
    """Opening metrics (docs/scenarios.md), the verdict and plots of a recorded run, added to ``summary``.

    ``bag`` is the run's :class:`robust_control_ros.bags.RecordedBag`.  ``criteria`` are those of
    :func:`robust_control_ros.barrier.report.opening_criteria` (the opening completed, no controller fault, stop
    impact, current within the rating); ``passed`` is their conjunction.
    """
    from robust_control_ros.barrier.params import BarrierParams
    from robust_control_ros.barrier.report import (opening_criteria, opening_record_from_rows, opening_summary,
                                                   plot_opening)

    ns = scenario.namespace
    summary.update(lockstep_figures(summary))
    params = BarrierParams.from_mapping(scenario.sections['params'])
    controller_rows = bag.table(f'{ns}/controller_state')
    record = opening_record_from_rows(bag.table(f'{ns}/plant_state'), controller_rows, scenario.duration, params.T)
    if record is None:
        summary['error'] = 'no opening was recorded'
        return summary
    summary['metrics'] = opening_summary(record, params)
    summary['criteria'] = opening_criteria(summary['metrics'], controller_rows, params, scenario.duration)
    del controller_rows
    for topic in ('plant_state', 'controller_state'):   # the record holds what the plots need
        bag.drop(f'{ns}/{topic}')
    summary['passed'] = all(c['passed'] for c in summary['criteria'])
    summary['plots'] = [str(p.name) for p in plot_opening(record, params, out_dir,
                                                           title=f'{scenario.name}: {scenario.description}')]
    return summary
