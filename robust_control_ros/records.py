"""Recorded messages as plain rows: labelled vectors, the last diagnostics of each node, periods missing from
the bag and the controller faults of a run (no rclpy)."""
import math


#: Label of the outer layout dimension of a batch of samples (docs/interfaces.md, "Batched samples").
SAMPLES_LABEL = 'samples'


def multiarray_rows(msg):
    """The labels and the samples of a labelled Float64MultiArray: ``(labels, [row, ...])``.

    A message of one sample has one layout dimension, labelled with the comma-separated entry names; a batch
    (composed execution) has ``dim[0]`` labelled ``samples`` (n) and ``dim[1]`` with the entry names (m), and
    n·m numbers, sample after sample.  An unlabelled message is one row without labels.
    """
    dims = msg.layout.dim
    data = msg.data
    if len(dims) >= 2 and dims[0].label == SAMPLES_LABEL:
        labels = dims[1].label.split(',') if dims[1].label else []
        width = int(dims[1].size) or 1
        n = min(int(dims[0].size), len(data) // width)
        return labels, [data[i * width:(i + 1) * width] for i in range(n)]
    labels = dims[0].label.split(',') if dims and dims[0].label else []
    return labels, [data]


def labelled_rows(messages):
    """Float64MultiArray messages from a bag as dicts label -> value, one per sample (labels from the layout)."""
    rows = []
    for _, msg in messages:
        labels, samples = multiarray_rows(msg)
        for sample in samples:
            rows.append(dict(zip(labels, (float(v) for v in sample))))
    return rows


def node_loop_statistics(messages):
    """The last /diagnostics status of each node, as name -> {key: value} (numbers where they parse)."""
    latest = {}
    for _, array in messages:
        for status in array.status:
            values = {}
            for item in status.values:
                try:
                    values[item.key] = float(item.value)
                except ValueError:
                    values[item.key] = item.value
            values['level'] = int(status.level)
            values['message'] = status.message
            latest[status.name] = values
    return latest


def realtime_block(loop_statistics, execution):
    """The ``realtime`` object of a run's summary: the figures of the loop that paced it.

    Parameters
    ----------
    loop_statistics : dict
        The last /diagnostics status of each node (:func:`node_loop_statistics`).
    execution : str
        ``'composed'`` (the ``control_loop`` node's loop paced the run) or ``'separate'`` (the plant simulator's
        or the CAN bridge's).

    Returns
    -------
    dict
        ``execution``, ``rate_hz``, ``ticks``, ``missed_deadlines``, ``overruns``, ``realtime_factor`` (ticks over
        the periods that passed), ``wake_p99_us`` and ``work_p99_us`` over the whole run, the loop's
        ``wait_policy``, ``sched_fifo`` and ``cpu``, and ``source`` (the status they come from); only
        ``execution`` and ``source`` None when no such status was recorded.  A composed loop adds
        ``publish_share`` (the time the ``control_loop`` process spent publishing the loop's samples, over the
        periods the loop ran) and ``output_share`` (the loop's own time handing them to that process, per period,
        over the period).
    """
    prefixes = ('control_loop',) if execution == 'composed' else ('plant_simulator', 'can_bridge')
    names = [k for k in loop_statistics if k.split(':')[0].split('/')[-1].startswith(prefixes)]
    # the node's status that carries the loop (the CAN bridge's bus, not one of its devices)
    name = next((k for k in names if 'loop.period_us' in loop_statistics[k]), names[0] if names else None)
    out = {'execution': execution, 'source': name}
    if name is None:
        return out
    values = loop_statistics[name]

    def get(key, cast=float):
        value = values.get(f'loop.{key}')
        return cast(value) if isinstance(value, (int, float)) else value

    period_us = get('period_us')
    out.update({'rate_hz': round(1e6 / period_us, 3) if period_us else None,
                'ticks': get('ticks', int), 'missed_deadlines': get('missed_deadlines', int),
                'overruns': get('total_overruns', int), 'realtime_factor': get('run_realtime_factor'),
                'wake_p99_us': get('run_lateness_p99_us'), 'work_p99_us': get('run_work_p99_us'),
                'wait_policy': get('wait_policy', str), 'sched_fifo': bool(get('sched_fifo') or 0.0),
                'cpu': get('cpu', int)})
    for key in ('publish_share', 'output_share'):      # composed execution only
        if isinstance(values.get(f'loop.{key}'), (int, float)):
            out[key] = get(key)
    return out


def plant_diagnostics(summary):
    """The plant simulator's last /diagnostics values from a run summary's ``loop_statistics`` ({} if none)."""
    return next((v for k, v in summary.get('loop_statistics', {}).items() if k.startswith('plant_simulator')), {})


def lockstep_figures(summary):
    """The loop figures every run summary carries, from the plant's last /diagnostics values.

    Returns
    -------
    dict
        ``late_commands``: periods whose reply came after the plant's wait (each held the previous command for
        one more period; always 0 in composed execution); ``realtime_factor``: plant time over wall time, as the
        plant measured it (the plant simulator, or the CAN bridge with plant-time stamps), else the figure of the
        loop that paced the run (the ``realtime`` block), else None.
    """
    plant = plant_diagnostics(summary) or summary.get('loop_statistics', {}).get('can_bridge: bus', {})
    return {'late_commands': int(plant.get('late_commands', 0)),
            'realtime_factor': plant.get('realtime_factor', summary.get('realtime', {}).get('realtime_factor'))}


def missing_periods(messages, t_from=None):
    """Periods missing from a recorded ``plant_state`` stream: ``{'rows', 'period', 'missing'}``.

    The plant time ``t`` is entry 1 of every plant_state row; its typical step (the median) is the period, and
    each step of k periods counts k - 1 missing rows.  A step back (the plant's reset to t = 0) starts anew.
    With ``t_from`` (the plant time the experiment began, s) only the rows from the last one at or before it
    count: the rows before are the nodes' warm-up, whose first messages may be lost while DDS matches the
    recorder to the publisher.  A lost row means a metric computed from the bag may be wrong, so a run
    reports it.
    """
    import numpy as np
    t = np.array([float(row[1]) for _, msg in messages for row in multiarray_rows(msg)[1] if len(row) > 1],
                 dtype=float)
    t = t[np.isfinite(t)]
    if t_from is not None:
        before = np.flatnonzero(t <= t_from + 1e-9)
        if before.size:
            t = t[before[-1]:]
    steps = np.diff(t)
    forward = steps[steps > 0.0]
    if forward.size == 0:
        return {'rows': int(t.size), 'period': None, 'missing': 0}
    period = float(np.median(forward))
    missing = int(np.sum(np.maximum(np.round(forward / period) - 1.0, 0.0)))
    return {'rows': int(t.size), 'period': period, 'missing': missing}


def controller_faults(rows, codes, names=None):
    """Faults in ``controller_state`` rows from the experiment's start on, as ``{name: rows}``.

    Parameters
    ----------
    rows : list of dict
        Labelled ``controller_state`` rows in recorded order (:func:`labelled_rows`).
    codes : dict
        The system's ``FAULT_CODES``, fault name -> code of the ``fault`` entry (``ok`` is 0).
    names : iterable of str, optional
        Only these faults count (None: every non-zero code); a name the table lacks counts nothing.

    Returns
    -------
    dict
        Fault name -> number of rows with it, for the faults seen only; a code the table lacks is named
        ``code <n>``.

    Notes
    -----
    The experiment starts with the first row flagged ``active``: the rows before are the nodes' warm-up.  A row
    without a ``fault`` entry (a bag of an older layout) or with a non-finite one has no fault.
    """
    by_code = {round(float(code)): name for name, code in codes.items()}
    counted = None if names is None else {round(float(codes[n])) for n in names if n in codes}
    start = next((i for i, row in enumerate(rows) if row.get('active', 0.0) > 0.5), len(rows))
    seen = {}
    for row in rows[start:]:
        value = row.get('fault', 0.0)
        if not math.isfinite(value) or round(value) == 0 or (counted is not None and round(value) not in counted):
            continue
        name = by_code.get(round(value), f'code {round(value)}')
        seen[name] = seen.get(name, 0) + 1
    return seen


def foreign_publishers(loop_statistics):
    """Messages the nodes refused because a publisher other than their expected one sent them.

    Parameters
    ----------
    loop_statistics : dict
        :func:`node_loop_statistics` of a run: status name -> {key: value}; a node that refused messages on a
        stream reports ``<stream>.refused`` (count) and ``<stream>.refused_from`` (who, with counts).

    Returns
    -------
    dict
        ``{status: {stream: {'refused': n, 'from': text}}}`` for every stream with refusals; empty if none.
    """
    found = {}
    for status, values in (loop_statistics or {}).items():
        for key, value in values.items():
            if not key.endswith('.refused'):
                continue
            try:
                count = int(float(value))
            except (TypeError, ValueError):
                continue
            if count > 0:
                stream = key[:-len('.refused')]
                found.setdefault(status, {})[stream] = {'refused': count,
                                                        'from': str(values.get(f'{stream}.refused_from', '?'))}
    return found


def latched_faults(system, rows):
    """Latched supervisor faults of a run of ``system`` in its ``controller_state`` rows, as ``{name: rows}``.

    Parameters
    ----------
    system : str
        The scenario's system; its ``robust_control_ros.<system>.topics.FAULT_CODES`` gives the codes.
    rows : list of dict
        Labelled ``controller_state`` rows in recorded order.

    Returns
    -------
    dict
        Fault name -> rows with it from the experiment's start on (see :func:`controller_faults`).

    Notes
    -----
    Only the faults of :data:`robust_control_ros.supervision.LATCHED_FAULTS` that the system's table has count
    (measurement gap, stale measurement, following error: the controller aborted its manoeuvre).  Refusals the
    controller recovers from at the next sample (a rejected measurement, a lost image feature) do not.  A system
    without a fault table has none.
    """
    import importlib

    from robust_control_ros.supervision import LATCHED_FAULTS
    try:
        codes = importlib.import_module(f'robust_control_ros.{system}.topics').FAULT_CODES
    except (ImportError, AttributeError):
        return {}
    return controller_faults(rows, codes, LATCHED_FAULTS)
