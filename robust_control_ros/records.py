"""Recorded messages as plain rows: labelled vectors, the last diagnostics of each node, periods missing from
the bag and the controller faults of a run (no rclpy).

A run's summary reads each recorded ``Float64MultiArray`` topic into one :class:`SampleTable`: a float64 array
of its samples (one row per sample, batches unpacked) with the labels of its layout, about the size of the data
itself.  A table is also a sequence of rows that read like the dicts of :func:`labelled_rows`, so code written
for rows runs on it unchanged.
"""
import math
from array import array as _typed_array
from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ['SAMPLES_LABEL', 'multiarray_rows', 'multiarray_samples', 'RowView', 'SampleTable', 'SampleTableBuilder',
           'sample_table', 'as_table', 'stamp_keys', 'last_match', 'stable_order', 'labelled_rows',
           'node_loop_statistics', 'realtime_block', 'plant_diagnostics', 'lockstep_figures', 'missing_periods',
           'controller_faults', 'foreign_publishers', 'latched_faults']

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


def multiarray_samples(dims, data):
    """The labels and the samples of a Float64MultiArray given as its layout and data, as one array.

    Parameters
    ----------
    dims : sequence of (str, int)
        ``(label, size)`` of each layout dimension.
    data : numpy.ndarray
        The message's numbers, float64.

    Returns
    -------
    (tuple of str, numpy.ndarray)
        The entry names and the samples, shape (n, m): the rows of :func:`multiarray_rows`.
    """
    if len(dims) >= 2 and dims[0][0] == SAMPLES_LABEL:
        labels = tuple(dims[1][0].split(',')) if dims[1][0] else ()
        width = int(dims[1][1]) or 1
        n = min(int(dims[0][1]), len(data) // width)
        return labels, data[:n * width].reshape(n, width)
    labels = tuple(dims[0][0].split(',')) if dims and dims[0][0] else ()
    return labels, data.reshape(1, -1)


class RowView(Mapping):
    """One sample of a :class:`SampleTable` as a read-only mapping label -> float (a :func:`labelled_rows` row)."""

    __slots__ = ('_table', '_i')

    def __init__(self, table, i):
        self._table, self._i = table, i

    def __getitem__(self, label):
        return float(self._table.data[self._i, self._table.index[label]])

    def __iter__(self):
        return iter(self._table.index)

    def __len__(self):
        return len(self._table.index)

    def __repr__(self):
        return repr(dict(self))


class SampleTable(Sequence):
    """The samples of one recorded Float64MultiArray topic: one float64 array and the labels of its columns.

    Parameters
    ----------
    labels : sequence of str
        Entry names of the columns (empty for an unlabelled topic).
    data : numpy.ndarray
        Samples, shape (n, m) with m ≥ len(labels), in recorded (log-time) order.
    message_stamps : numpy.ndarray of int64, optional
        Log time of each message, ns, in order.
    message_starts : numpy.ndarray of int64, optional
        Index of the first sample of each message (a batch carries several).

    Notes
    -----
    As a sequence its items are :class:`RowView`\\ s, which read like the dicts of :func:`labelled_rows`; a label
    that occurs twice in a layout reads as its last column there too.  The layout is the first message's: a
    message with other labels is mapped onto it by name (a missing entry reads NaN), an unlabelled one by
    position.
    """

    def __init__(self, labels, data, message_stamps=None, message_starts=None):
        self.labels = tuple(labels)
        data = np.asarray(data, dtype=float)
        self.data = data.reshape(len(data), -1) if data.ndim != 2 else data
        self.index = {}
        for j, label in enumerate(self.labels):
            self.index[label] = j
        n = len(self.data)
        self.message_stamps = (np.zeros(n, dtype=np.int64) if message_stamps is None
                               else np.asarray(message_stamps, dtype=np.int64))
        self.message_starts = (np.arange(n, dtype=np.int64) if message_starts is None
                               else np.asarray(message_starts, dtype=np.int64))

    @classmethod
    def empty(cls):
        """A table without samples (a topic that was not recorded)."""
        return cls((), np.empty((0, 0)))

    def __len__(self):
        return self.data.shape[0]

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [RowView(self, k) for k in range(*i.indices(len(self)))]
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f'sample {i} of {n}')
        return RowView(self, i % n)

    def __iter__(self):
        for i in range(len(self)):
            yield RowView(self, i)

    def has(self, label):
        """True if the topic's layout names ``label``."""
        return label in self.index

    def column(self, label, default=None):
        """The values of entry ``label`` over the samples, shape (n,) (a view, not a copy).

        Parameters
        ----------
        label : str
        default : float, optional
            The value of every sample when the layout lacks ``label``; None raises KeyError then.
        """
        j = self.index.get(label)
        if j is None:
            if default is None:
                raise KeyError(label)
            return np.full(len(self), float(default))
        return self.data[:, j]

    def columns(self, labels):
        """The values of several entries, shape (n, len(labels)) (a copy); KeyError names a missing one."""
        return self.data[:, [self.index[label] for label in labels]]

    @property
    def nbytes(self):
        """int: bytes held by the table's arrays."""
        return self.data.nbytes + self.message_stamps.nbytes + self.message_starts.nbytes


class SampleTableBuilder:
    """Collects the samples of one topic, message after message, into a :class:`SampleTable`.

    The samples go into one array that grows in place by half its size when full (``ndarray.resize``: a large
    array is moved by the kernel, not copied) and is cut to its rows at the end, so the peak stays within about
    1.5 times the samples' size, whatever the number of messages.  Messages out of log-time order are put in
    order (stably) at the end.
    """

    #: Rows of the first allocation.
    FIRST_ROWS = 1024

    def __init__(self):
        self.labels = None
        self.width = 0
        self._data = None
        self._stamps, self._starts = _typed_array('q'), _typed_array('q')
        self._rows = 0
        self._maps = {}

    def add(self, stamp, labels, samples):
        """Add one message: its log time (ns), entry names and samples (n, m) float64."""
        if self.labels is None:
            self.labels = tuple(labels)
            self.width = max(len(self.labels), samples.shape[1] if samples.ndim == 2 else 0)
            self._data = np.empty((self.FIRST_ROWS, self.width))
        self._stamps.append(int(stamp))
        self._starts.append(self._rows)
        n = samples.shape[0]
        if n == 0:
            return
        if tuple(labels) != self.labels or samples.shape[1] != self.width:
            samples = self._mapped(tuple(labels), samples)
        if self._rows + n > len(self._data):
            self._data.resize((max(self._rows + n, len(self._data) * 3 // 2), self.width), refcheck=False)
        self._data[self._rows:self._rows + n] = samples
        self._rows += n

    def _mapped(self, labels, samples):
        """``samples`` of another layout on this table's columns: by name, else by position; NaN where absent."""
        out = np.full((samples.shape[0], self.width), np.nan)
        key = (labels, samples.shape[1])
        if key not in self._maps:
            given = {}
            for j, label in enumerate(labels):
                given[label] = j
            if labels and self.labels:
                pairs = [(j, given[label]) for j, label in enumerate(self.labels) if label in given
                         and given[label] < samples.shape[1]]
            else:
                pairs = [(j, j) for j in range(min(self.width, samples.shape[1]))]
            self._maps[key] = (np.array([p[0] for p in pairs], dtype=int), np.array([p[1] for p in pairs], dtype=int))
        dst, src = self._maps[key]
        out[:, dst] = samples[:, src]
        return out

    def table(self):
        """The :class:`SampleTable` of the messages added (the builder is emptied)."""
        data, self._data = self._data, None
        if data is None:
            data = np.empty((0, self.width))
        else:
            data.resize((self._rows, self.width), refcheck=False)
        stamps = np.array(self._stamps, dtype=np.int64)
        starts = np.array(self._starts, dtype=np.int64)
        self._stamps, self._starts = _typed_array('q'), _typed_array('q')
        if stamps.size > 1 and np.any(np.diff(stamps) < 0):
            order = np.argsort(stamps, kind='stable')
            ends = np.append(starts[1:], len(data))
            counts = (ends - starts)[order]
            rows = np.concatenate([np.arange(starts[k], ends[k]) for k in order]) if len(data) else np.empty(0, int)
            data = data[rows]
            stamps = stamps[order]
            starts = np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.int64)
        return SampleTable(self.labels or (), data, stamps, starts)


def sample_table(messages):
    """The :class:`SampleTable` of Float64MultiArray messages ``[(log_time_ns, msg), ...]`` (e.g. of ``read_bag``)."""
    builder = SampleTableBuilder()
    for stamp, msg in messages:
        dims = [(d.label, int(d.size)) for d in msg.layout.dim]
        labels, samples = multiarray_samples(dims, np.asarray(msg.data, dtype=float))
        builder.add(stamp, labels, samples)
    return builder.table()


def as_table(rows):
    """``rows`` as a :class:`SampleTable`: a table as it is, or labelled rows (dicts) with the union of their
    labels (NaN where a row lacks one)."""
    if isinstance(rows, SampleTable):
        return rows
    rows = list(rows)
    labels = {}
    for row in rows:
        for label in row:
            labels.setdefault(label, None)
    labels = tuple(labels)
    data = np.array([[row.get(label, math.nan) for label in labels] for row in rows], dtype=float)
    return SampleTable(labels, data.reshape(len(rows), len(labels)))


def stamp_keys(stamps):
    """Stamps (float s) as integer microseconds, the join key of the recorded streams (round half to even).

    Parameters
    ----------
    stamps : numpy.ndarray
        Stamps of the measurement each row belongs to, s.

    Returns
    -------
    numpy.ndarray of int64
        ``round(stamp * 1e6)``, as ``int(round(float(stamp) * 1e6))`` gives it for each.
    """
    return np.round(np.asarray(stamps, dtype=float) * 1e6).astype(np.int64)


def last_match(keys, table_keys):
    """For each of ``keys``, the index of the last row of ``table_keys`` with that key, else -1.

    The lookup of ``{key: row for row in table}`` (a later row with the same key replaces an earlier one),
    without building the dict.

    Parameters
    ----------
    keys, table_keys : numpy.ndarray of int64
        The keys to look up, and the keys of the table's rows in row order.

    Returns
    -------
    numpy.ndarray of int64
        Row indices into the table, -1 where no row has the key.
    """
    keys = np.asarray(keys, dtype=np.int64)
    if len(table_keys) == 0:
        return np.full(keys.shape, -1, dtype=np.int64)
    order = np.argsort(table_keys, kind='stable')
    ordered = table_keys[order]
    pos = np.searchsorted(ordered, keys, side='right') - 1
    safe = np.maximum(pos, 0)
    return np.where((pos >= 0) & (ordered[safe] == keys), order[safe], -1).astype(np.int64)


def stable_order(values):
    """Indices that sort ``values`` stably, as ``sorted(range(n), key=values.__getitem__)`` orders them.

    NaN compares as Python's sort compares it (never less than anything), so a stream with NaN keeps the order
    ``list.sort`` gives it.
    """
    values = np.asarray(values, dtype=float)
    if np.isnan(values).any():
        plain = values.tolist()
        return np.array(sorted(range(len(plain)), key=plain.__getitem__), dtype=np.int64)
    return np.argsort(values, kind='stable')


def labelled_rows(messages):
    """Float64MultiArray messages from a bag as dicts label -> value, one per sample (labels from the layout).

    A :class:`SampleTable` is returned as it is: its rows read as these dicts.
    """
    if isinstance(messages, SampleTable):
        return messages
    rows = []
    for _, msg in messages:
        labels, samples = multiarray_rows(msg)
        for sample in samples:
            rows.append(dict(zip(labels, (float(v) for v in sample))))
    return rows


def node_loop_statistics(messages, namespace=None):
    """The last /diagnostics status of each node, as name -> {key: value} (numbers where they parse).

    With ``namespace`` (``'/barrier'``), a status whose ``node`` value names a node outside it (another run on
    the same DDS domain, whose nodes have the same names) is left out.
    """
    inside = None if namespace is None else '/' + str(namespace).strip('/') + '/'
    latest = {}
    for _, array in messages:
        for status in array.status:
            values = {}
            for item in status.values:
                try:
                    values[item.key] = float(item.value)
                except ValueError:
                    values[item.key] = item.value
            node = values.get('node')
            if inside is not None and isinstance(node, str) and not node.startswith(inside):
                continue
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

    ``messages`` is the stream's :class:`SampleTable`, or its messages ``[(log_time_ns, msg), ...]``.  The plant
    time ``t`` is entry 1 of every plant_state row; its typical step (the median) is the period, and
    each step of k periods counts k - 1 missing rows.  A step back (the plant's reset to t = 0) starts anew.
    With ``t_from`` (the plant time the experiment began, s) only the rows from the last one at or before it
    count: the rows before are the nodes' warm-up, whose first messages may be lost while DDS matches the
    recorder to the publisher.  A lost row means a metric computed from the bag may be wrong, so a run
    reports it.
    """
    table = messages if isinstance(messages, SampleTable) else sample_table(messages)
    t = table.data[:, 1] if table.data.shape[1] > 1 else np.empty(0)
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
    rows : SampleTable or list of dict
        ``controller_state`` rows in recorded order (:func:`labelled_rows`).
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
    table = as_table(rows)
    active = np.flatnonzero(table.column('active', 0.0) > 0.5)
    start = int(active[0]) if active.size else len(table)
    value = table.column('fault', 0.0)[start:]
    code = np.round(value[np.isfinite(value)])
    code = code[code != 0.0]
    if counted is not None:
        code = code[np.isin(code, sorted(counted))]
    seen = {}
    found, first, count = np.unique(code, return_index=True, return_counts=True)
    for k in np.argsort(first, kind='stable'):    # in the order the faults first occur
        c = int(found[k])
        seen[by_code.get(c, f'code {c}')] = int(count[k])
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
    rows : SampleTable or list of dict
        ``controller_state`` rows in recorded order.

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
