"""Recorded messages as plain rows: labelled vectors, the last diagnostics of each node, periods missing from
the bag and the controller faults of a run (no rclpy)."""
import math


def labelled_rows(messages):
    """Float64MultiArray messages from a bag as dicts label -> value (labels from the layout)."""
    rows = []
    for _, msg in messages:
        labels = msg.layout.dim[0].label.split(',') if msg.layout.dim else []
        rows.append(dict(zip(labels, (float(v) for v in msg.data))))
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


def plant_diagnostics(summary):
    """The plant simulator's last /diagnostics values from a run summary's ``loop_statistics`` ({} if none)."""
    return next((v for k, v in summary.get('loop_statistics', {}).items() if k.startswith('plant_simulator')), {})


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
    t = np.array([float(msg.data[1]) for _, msg in messages if len(msg.data) > 1], dtype=float)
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
