"""Recorded messages as plain rows: labelled vectors and the last diagnostics of each node (no rclpy)."""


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
