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
