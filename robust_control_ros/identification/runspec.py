"""How an identification scenario runs over ROS 2 (read by the runner, robust_control_ros.ros.bringup).

The plant runs at rest (rest command) from the moment it starts; ``parameter_estimator/reset`` drops what the
online estimator learnt from the rest samples (noise only: a recursive estimator that warms up on them starts
the experiment from a wrong estimate and rejects the good samples as outliers; after the reset a DC estimator
updates from the first excited sample, ``limits.u_start``, so a start request that arrives late does not let it
warm up on the rest in between), then ``excitation_source/start`` begins the schedule at the next measurement
and the run lasts the schedule plus a short tail.  The plant is not reset,
so the online estimator sees one monotonic sample clock.  The summary holds the online estimator's final
values and the offline fit of the bag (``robust-control identify``'s path), each against the true machine.
"""
import math

from robust_control_ros.records import lockstep_figures

__all__ = ['START_SERVICES', 'RECORDED_TOPICS', 'START_SIGNAL', 'READY_SIGNALS', 'period', 'start_time',
           'progress_text', 'online_final', 'summarise', 'evaluate_criteria']

START_SERVICES = ('parameter_estimator/reset', 'excitation_source/start')
RECORDED_TOPICS = ('joint_states', 'commands', 'plant_state', 'excitation_state', 'estimates')
#: The schedule begins with the first excitation_state row flagged active (the measurement after the request).
START_SIGNAL = ('excitation_state', 'active')
#: The experiment starts only once the online estimator has taken a plant sample (its ``t`` turns finite): its
#: plant_state reader can match seconds after the runner's, and the estimator would miss the schedule's start.
READY_SIGNALS = (('estimates', 't'),)


def period(scenario):
    """The loop period: the rig's sample time, or the PMSM ``tau``, s."""
    return scenario.detail.sample_time


def start_time(rows):
    """Plant time of the sample that answered the schedule's first measurement (the plant is not reset)."""
    return rows[0][1] if rows else None


def progress_text(scenario, row):
    return f'motor at {row[2]:8.2f} rad'


def _truth(detail):
    """name -> true value of the parameters the experiment identifies (estimator names)."""
    p = detail.machine['params']
    if detail.barrier:
        return {'R_a': p['R_a'], 'L_a': p['L_a'], 'k_t': p['k_t'], 'b_mg': p['b_mg'], 'J_mg': p['J_mg'],
                'tau_c': p['tau_c']}
    return {'R_s': p['R'], 'L_d': p['Ld'], 'L_q': p['Lq'], 'Phi': p['psi_f']}


def online_final(bag, ns):
    """name -> (value, std) of the last message on ``estimates``, and its status code (``bag`` a RecordedBag)."""
    rows = bag.table(f'{ns}/estimates')
    if not rows:
        return {}, None
    last = rows[-1]
    names = [k for k in last if f'{k}_std' in last]
    return {n: (last[n], last[f'{n}_std']) for n in names}, last.get('status_code')


def summarise(scenario, out_dir, bag, summary):
    """Online final values and the offline fit of the recorded run, relative errors against the truth."""
    from robust_control_ros.estimation.identify_command import fit_experiment_bag
    detail = scenario.detail
    ns = scenario.namespace
    truth = _truth(detail)
    summary.update(lockstep_figures(summary))
    summary['experiment'] = detail.experiment
    summary['truth'] = truth
    online, status = online_final(bag, ns)
    summary['online'] = {'plant_model': detail.estimator['plant_model'], 'status_code': status,
                         'values': {n: v for n, (v, _) in online.items()},
                         'std': {n: s for n, (_, s) in online.items()},
                         'rel_error': {n: _rel(v, truth.get(n)) for n, (v, _) in online.items() if n in truth}}
    try:
        offline = fit_experiment_bag(_experiment_tables(bag, ns), detail, ns)
    except Exception as exc:  # a failed fit is reported, not hidden
        summary['error'] = f'offline fit failed: {exc}'
        summary['passed'] = False
        return summary
    summary['offline'] = {'values': offline['values'], 'std': offline['std'], 'samples': offline['samples'],
                          'status': offline['status'],
                          'rel_error': {n: _rel(v, truth.get(n)) for n, v in offline['values'].items()
                                        if n in truth}}
    summary['criteria'] = evaluate_criteria(detail.criteria, summary)
    summary['passed'] = bool(offline['values']) and all(c['passed'] for c in summary['criteria'])
    return summary


def _experiment_tables(bag, ns):
    """The topics the offline fit reads, as ``{topic: SampleTable}`` (their rows read as labelled rows)."""
    topics = (f'{ns}/plant_state', f'{ns}/excitation_state')
    return {topic: bag.table(topic) for topic in topics if topic in bag}


def evaluate_criteria(criteria, summary):
    """Each criterion of the scenario with its value (|relative error|) and result, for the verdict table."""
    out = []
    for c in criteria:
        err = summary.get(c['source'], {}).get('rel_error', {}).get(c['param'])
        value = abs(err) if err is not None else math.nan
        out.append({'criterion': f'{c["source"]} {c["param"]}: |relative error| <= {c["le"]:g}', 'value': value,
                    'passed': bool(err is not None and value <= c['le'])})
    return out


def _rel(value, true):
    if true is None or not true or value is None or not math.isfinite(value):
        return None
    return float(value / true - 1.0)
