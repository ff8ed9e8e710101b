"""Soak measurements: memory of every process of a run and its loop statistics over a long time (no rclpy).

A soak keeps one run's processes up for minutes to hours.  This module holds what it measures and judges:

- :class:`ProcessSampler` samples the resident set size (RSS) of named processes and of their descendants with
  psutil, by pid, into compact arrays (the soak's own memory stays flat however long it runs);
- :class:`LoopWindows` folds the ``/diagnostics`` values of every node into windows of fixed length (a minute by
  default): the median and maximum of the statistics each report carries over its own window (period error,
  lateness, latency percentiles) and the increase of the cumulative counters (missed deadlines, overruns, late
  commands, faults) per window;
- :func:`soak_report` fits the RSS growth per process by least squares after a warm-up and the drift of each
  windowed statistic, and gives the verdict against :data:`RSS_GOAL_MB_PER_H` and the drift limits;
- :func:`write_report` writes ``soak.json``, ``soak.txt`` (the table) and the plots ``rss.png`` and ``loop.png``.

The ROS side (starting the nodes, repeating the experiment, listening to ``/diagnostics``) is
:mod:`robust_control_ros.ros.soak_monitor`.
"""
import json
import math
import os
from array import array

import numpy as np

__all__ = ['RSS_GOAL_MB_PER_H', 'WARMUP_FRACTION', 'WARMUP_MIN_S', 'DRIFT_RELATIVE', 'DRIFT_FLOOR_US',
           'DRIFT_FLOOR_PER_MIN', 'ProcessSampler', 'LoopWindows', 'warmup_seconds', 'least_squares_slope',
           'soak_report', 'format_table', 'write_report', 'SOAK_OUTPUTS']

#: The memory goal: RSS growth of every process after the warm-up, MB (10^6 bytes) per hour.
RSS_GOAL_MB_PER_H = 1.0
#: The warm-up is the first WARMUP_FRACTION of the soak, at least WARMUP_MIN_S (but never more than half of it):
#: imports, JIT compilation, DDS discovery and the allocator's first arenas grow a process before it settles.
WARMUP_FRACTION = 0.10
WARMUP_MIN_S = 120.0
#: A windowed statistic drifts when its least-squares trend over the judged windows rises by more than
#: DRIFT_RELATIVE times its median level, and by more than the floor of its kind (times in us, counts per minute):
#: the floors keep a statistic near zero (no missed deadline at all, a 20 us latency) from failing on noise.
DRIFT_RELATIVE = 0.5
DRIFT_FLOOR_US = 100.0
DRIFT_FLOOR_PER_MIN = 1.0
#: Windows after the warm-up needed to judge a drift (a trend through two points is no trend).
MIN_DRIFT_WINDOWS = 3
#: RSS samples after the warm-up needed to fit a growth.
MIN_RSS_SAMPLES = 3

#: ``/diagnostics`` keys kept as gauges (each report's own window statistic): exact keys and key suffixes.
GAUGE_KEYS = ('loop.rate_hz', 'loop.period_error_p99_us', 'loop.period_error_max_us', 'loop.lateness_p99_us',
              'loop.lateness_max_us', 'loop.work_p99_us', 'realtime_factor')
GAUGE_SUFFIXES = ('_latency_p99_us', '_latency_max_us')
#: Cumulative counters, exact keys and prefixes / suffixes: their increase per window is kept.
COUNTER_KEYS = ('loop.ticks', 'loop.missed_deadlines', 'loop.total_overruns', 'late_commands')
COUNTER_PREFIXES = ('fault.',)
COUNTER_SUFFIXES = ('.trips',)
#: The statistics judged for drift (missed periods, period jitter, lateness, latency); the rest is reported.
JUDGED_GAUGES = ('loop.period_error_p99_us', 'loop.lateness_p99_us')
JUDGED_GAUGE_SUFFIXES = ('_latency_p99_us',)
JUDGED_COUNTERS = ('loop.missed_deadlines', 'loop.total_overruns', 'late_commands')

#: The files :func:`write_report` writes into the output directory.
SOAK_OUTPUTS = ('soak.json', 'soak.txt', 'rss.png', 'loop.png')

_MB = 1e6


def warmup_seconds(duration_s, warmup_s=None):
    """The warm-up of a soak of ``duration_s`` seconds, s.

    Parameters
    ----------
    duration_s : float
        Length of the soak (or of what was measured of it), s.
    warmup_s : float, optional
        A warm-up chosen by the user, s (used as given, up to ``duration_s``).

    Returns
    -------
    float
        ``warmup_s`` if given, else ``max(WARMUP_FRACTION * duration_s, WARMUP_MIN_S)`` but at most half the
        soak, so that a short soak still has samples to fit.
    """
    duration_s = max(float(duration_s), 0.0)
    if warmup_s is not None:
        return min(max(float(warmup_s), 0.0), duration_s)
    return min(max(WARMUP_FRACTION * duration_s, WARMUP_MIN_S), 0.5 * duration_s)


def least_squares_slope(t, y):
    """Slope of the least-squares line through ``(t, y)`` (units of y per unit of t); None below two points."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = np.isfinite(t) & np.isfinite(y)
    t, y = t[keep], y[keep]
    if t.size < 2 or np.ptp(t) <= 0.0:
        return None
    tc = t - t.mean()
    return float(np.dot(tc, y - y.mean()) / np.dot(tc, tc))


class ProcessSampler:
    """RSS samples of named processes and of every process they start, by pid (psutil).

    Parameters
    ----------
    processes : dict
        ``{name: pid}``: the processes to follow (the soak runner itself, each node process).  A descendant found
        at a sample is followed from then on as ``<name>/<label>`` (``spawned`` for a multiprocessing child, the
        module of ``python -m``, else the executable's name; ``#<pid>`` added when two share a label).

    Notes
    -----
    Samples go into ``array('d')`` per process (time, RSS): 16 bytes a sample, so an hour at one sample per second
    of five processes is under 300 kB.  A process that exited is kept with its samples and marked ``exited``.
    """

    def __init__(self, processes):
        import psutil
        self._psutil = psutil
        self._handles = {}
        self.series = {}
        self.exited = {}
        self.pids = {}
        for name, pid in processes.items():
            self._follow(str(name), int(pid))

    def _follow(self, name, pid):
        try:
            self._handles[name] = self._psutil.Process(pid)
        except self._psutil.Error:
            self.exited[name] = True
            self._handles[name] = None
        self.series[name] = (array('d'), array('d'))
        self.exited.setdefault(name, False)
        self.pids[name] = pid

    def _owner(self, process, roots):
        """The name of the nearest followed ancestor of ``process`` among ``roots`` ``{pid: name}`` (None: none)."""
        parent = process.parent()
        while parent is not None:
            if parent.pid in roots:
                return roots[parent.pid]
            parent = parent.parent()
        return None

    def _discover_children(self):
        known = set(self.pids.values())
        roots = {pid: name for name, pid in self.pids.items() if '/' not in name}
        for name, handle in list(self._handles.items()):
            if handle is None or '/' in name:
                continue
            try:
                children = handle.children(recursive=True)
            except self._psutil.Error:
                continue
            for child in children:
                if child.pid in known:
                    continue
                try:
                    owner = self._owner(child, roots)      # a node's worker is the node's, not the runner's
                    label = f'{owner or name}/{_process_label(child)}'
                except self._psutil.Error:
                    continue
                if label in self.series:
                    label = f'{label}#{child.pid}'
                self._follow(label, child.pid)
                known.add(child.pid)

    def sample(self, t_s):
        """Take one RSS sample of every followed process at time ``t_s`` (s since the soak began)."""
        self._discover_children()
        for name, handle in self._handles.items():
            if handle is None or self.exited[name]:
                continue
            try:
                rss = handle.memory_info().rss
            except self._psutil.Error:
                self.exited[name] = True
                continue
            times, values = self.series[name]
            times.append(float(t_s))
            values.append(float(rss))

    def names(self):
        """The followed processes, in the order they were found."""
        return list(self.series)


def _process_label(process):
    """A short name for a descendant process: its ``-m`` module's last part, ``spawned`` for a multiprocessing
    child, ``resource_tracker`` for multiprocessing's tracker, else its executable name."""
    cmdline = process.cmdline()
    text = ' '.join(cmdline)
    if 'resource_tracker' in text:
        return 'resource_tracker'
    if 'multiprocessing' in text and 'spawn_main' in text:
        return 'spawned'
    if '-m' in cmdline[:-1]:
        return cmdline[cmdline.index('-m') + 1].split('.')[-1]
    return process.name()


def _kind(key):
    """``'gauge'``, ``'counter'`` or None for a ``/diagnostics`` key."""
    if key in GAUGE_KEYS or key.endswith(GAUGE_SUFFIXES):
        return 'gauge'
    if key in COUNTER_KEYS or key.startswith(COUNTER_PREFIXES) or key.endswith(COUNTER_SUFFIXES):
        return 'counter'
    return None


def _judged(key):
    return key in JUDGED_GAUGES or key.endswith(JUDGED_GAUGE_SUFFIXES) or key in JUDGED_COUNTERS


class LoopWindows:
    """The ``/diagnostics`` statistics of every node, folded into windows of ``window_s`` seconds.

    Parameters
    ----------
    window_s : float
        Window length, s (> 0).

    Notes
    -----
    Each report of a node is added with :meth:`add` at its arrival time ``t`` (s since the soak began), into
    window ``floor(t / window_s)``.  Per window and key only the report count, sum, maximum and the first and last
    value are kept: while the window is open in a small dict, once the node reports into a later window as six
    numbers appended to an ``array('d')`` of that key (48 bytes per key and window, about 0.1 MB an hour for three
    nodes), so the soak's own memory does not grow with the reports.  A gauge's window value is the mean of the
    window's reports, with their maximum beside it.  A counter's window value is its increase since the last report
    of the window before (within the window for the first one), per minute.
    """

    _FIELDS = 6                       # index, n, sum, max, first, last

    def __init__(self, window_s):
        window_s = float(window_s)
        if not math.isfinite(window_s) or window_s <= 0.0:
            raise ValueError(f'window_s must be a finite number of seconds > 0, got {window_s!r}')
        self.window_s = window_s
        self._closed = {}             # status -> {key: array('d') of _FIELDS per closed window}
        self._open = {}               # status -> (index, {key: [n, sum, max, first, last]})
        self.reports = {}             # status -> number of reports

    def add(self, t_s, status, values):
        """Add one ``/diagnostics`` status of node ``status``: ``values`` ``{key: value}`` (text or number)."""
        index = int(max(float(t_s), 0.0) // self.window_s)
        current = self._open.get(status)
        if current is None or current[0] != index:
            if current is not None:
                self._close(status, *current)
            current = self._open[status] = (index, {})
        window = current[1]
        self.reports[status] = self.reports.get(status, 0) + 1
        for key, raw in values.items():
            if _kind(key) is None:
                continue
            try:
                value = float(raw)
            except (TypeError, ValueError):
                continue
            if not math.isfinite(value):
                continue
            slot = window.get(key)
            if slot is None:
                window[key] = [1, value, value, value, value]
            else:
                slot[0] += 1
                slot[1] += value
                slot[2] = max(slot[2], value)
                slot[4] = value

    def _close(self, status, index, window):
        closed = self._closed.setdefault(status, {})
        for key, slot in window.items():
            closed.setdefault(key, array('d')).extend((float(index), *map(float, slot)))

    def statuses(self):
        """The nodes (``/diagnostics`` status names) heard, sorted."""
        return sorted(set(self._closed) | set(self._open))

    def _rows(self, status):
        """``{key: [(index, n, sum, max, first, last), ...]}`` of a node, closed windows and the open one."""
        rows = {}
        for key, flat in self._closed.get(status, {}).items():
            rows[key] = [tuple(flat[i:i + self._FIELDS]) for i in range(0, len(flat), self._FIELDS)]
        if status in self._open:
            index, window = self._open[status]
            for key, slot in window.items():
                rows.setdefault(key, []).append((float(index), *slot))
        return rows

    def series(self, status, until_s=None):
        """``{key: {'kind', 'unit', 't_s', 'value', 'max'}}`` of one node: window mid-times and values, as lists.

        Counters are their increase per window, scaled to a minute (``'per_min'`` unit); gauges the mean of the
        window's reports and their maximum.  With ``until_s`` (the end of the soak, s) a window that ends after it
        is left out: a part of a window would show too few counts.
        """
        out = {}
        for key, rows in sorted(self._rows(status).items()):
            if until_s is not None:
                rows = [row for row in rows if (row[0] + 1.0) * self.window_s <= until_s + 1e-6]
                if not rows:
                    continue
            kind = _kind(key)
            t, value, peak = [], [], []
            last = None
            for index, n, total, top, first, final in rows:
                t.append((index + 0.5) * self.window_s)
                if kind == 'counter':
                    rate = (final - (first if last is None else last)) * 60.0 / self.window_s
                    last = final
                    value.append(rate)
                    peak.append(rate)
                else:
                    value.append(total / n)
                    peak.append(top)
            out[key] = {'kind': kind, 'unit': 'per_min' if kind == 'counter' else _unit(key),
                        't_s': t, 'value': value, 'max': peak}
        return out


def _unit(key):
    if key.endswith('_us'):
        return 'us'
    if key.endswith('_hz'):
        return 'Hz'
    return '1'


def _drift(t_s, values, kind, key, warmup_s, window_s):
    """The trend of one windowed statistic after the warm-up and whether it drifts (None: too few windows)."""
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(values, dtype=float)
    keep = t - 0.5 * window_s >= warmup_s          # whole windows after the warm-up only
    t, y = t[keep], y[keep]
    entry = {'windows': int(t.size), 'median': float(np.median(y)) if y.size else None,
             'first': float(y[0]) if y.size else None, 'last': float(y[-1]) if y.size else None}
    slope = least_squares_slope(t, y) if t.size >= MIN_DRIFT_WINDOWS else None
    if slope is None:
        entry.update(slope_per_h=None, change=None, limit=None, drifts=None)
        return entry
    change = slope * float(np.ptp(t))
    floor = DRIFT_FLOOR_PER_MIN if kind == 'counter' else (DRIFT_FLOOR_US if key.endswith('_us') else 0.0)
    limit = max(DRIFT_RELATIVE * abs(entry['median']), floor)
    entry.update(slope_per_h=slope * 3600.0, change=change, limit=limit,
                 drifts=bool(_judged(key) and change > limit))
    return entry


def _rss_growth(times, values, warmup_s):
    t = np.frombuffer(times, dtype=float) if len(times) else np.zeros(0)
    rss = np.frombuffer(values, dtype=float) if len(values) else np.zeros(0)
    keep = t >= warmup_s
    slope = least_squares_slope(t[keep], rss[keep]) if np.count_nonzero(keep) >= MIN_RSS_SAMPLES else None
    return {'samples': int(t.size), 'samples_fitted': int(np.count_nonzero(keep)),
            'rss_first_mb': float(rss[0] / _MB) if rss.size else None,
            'rss_last_mb': float(rss[-1] / _MB) if rss.size else None,
            'rss_peak_mb': float(rss.max() / _MB) if rss.size else None,
            'growth_mb_per_h': None if slope is None else slope * 3600.0 / _MB}


def soak_report(sampler, windows, *, duration_s, warmup_s=None, meta=None):
    """Judge a soak: RSS growth per process and drift of the loop statistics after the warm-up.

    Parameters
    ----------
    sampler : ProcessSampler
        The RSS samples (time in s since the soak began).
    windows : LoopWindows
        The nodes' ``/diagnostics`` statistics.
    duration_s : float
        How long the soak ran, s (the warm-up is a share of it, :func:`warmup_seconds`).
    warmup_s : float, optional
        The warm-up, s (default :func:`warmup_seconds` of ``duration_s``).
    meta : dict, optional
        What the run adds (scenario, execution, experiments repeated, ...): copied into the report.

    Returns
    -------
    dict
        ``duration_s``, ``warmup_s``, ``window_s``, ``processes`` (per process: samples, first/last/peak RSS in MB,
        ``growth_mb_per_h`` fitted after the warm-up, ``exited``), ``loop`` (per node and key: the windowed
        ``series`` and its ``drift``), ``goals`` (one per judged figure: ``name``, ``value``, ``limit``, ``unit``,
        ``passed``), ``not_judged`` (figures with too few samples or windows), ``missed`` (names of the goals
        missed) and ``passed`` (every judged goal met, and at least one RSS growth judged).
    """
    warmup = warmup_seconds(duration_s, warmup_s)
    report = dict(meta or {})
    report.update({'duration_s': float(duration_s), 'warmup_s': warmup, 'window_s': windows.window_s,
                   'rss_goal_mb_per_h': RSS_GOAL_MB_PER_H, 'processes': {}, 'loop': {}})
    goals, not_judged = [], []
    for name in sampler.names():
        times, values = sampler.series[name]
        entry = _rss_growth(times, values, warmup)
        entry['pid'] = sampler.pids[name]
        entry['exited'] = bool(sampler.exited[name])
        entry['t_s'] = [round(v, 3) for v in times]
        entry['rss_mb'] = [round(v / _MB, 4) for v in values]
        report['processes'][name] = entry
        if entry['growth_mb_per_h'] is None:
            not_judged.append(f'rss growth of {name} ({entry["samples_fitted"]} samples after the warm-up)')
        else:
            goals.append({'name': f'rss growth of {name}', 'value': entry['growth_mb_per_h'],
                          'limit': RSS_GOAL_MB_PER_H, 'unit': 'MB/h',
                          'passed': entry['growth_mb_per_h'] <= RSS_GOAL_MB_PER_H})
    for status in windows.statuses():
        node = {'reports': windows.reports.get(status, 0), 'statistics': {}}
        for key, series in windows.series(status, until_s=duration_s).items():
            drift = _drift(series['t_s'], series['value'], series['kind'], key, warmup, windows.window_s)
            node['statistics'][key] = dict(series, drift=drift)
            if not _judged(key):
                continue
            label = f'drift of {status} {key}'
            if drift['drifts'] is None:
                not_judged.append(f'{label} ({drift["windows"]} windows after the warm-up)')
            else:
                goals.append({'name': label, 'value': drift['change'], 'limit': drift['limit'],
                              'unit': series['unit'], 'passed': not drift['drifts']})
        report['loop'][status] = node
    report['goals'] = goals
    report['not_judged'] = not_judged
    report['missed'] = [goal['name'] for goal in goals if not goal['passed']]
    rss_judged = any(goal['name'].startswith('rss growth') for goal in goals)
    report['passed'] = bool(rss_judged and not report['missed'])
    return report


def _fmt(value, digits=3):
    if value is None:
        return '-'
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return f'{value:.{digits}g}'


def format_table(report):
    """The soak's table as text: RSS per process, the judged loop statistics per node, the verdict."""
    lines = [f'soak of {report.get("scenario", "?")} ({report.get("execution", "?")}): '
             f'{report["duration_s"] / 60.0:.2f} min, warm-up {report["warmup_s"]:.0f} s, '
             f'windows of {report["window_s"]:.0f} s']
    if 'experiments' in report:
        lines.append(f'experiments repeated: {report["experiments"]} started, {report.get("completed", "?")} '
                     f'completed')
    lines.append('')
    width = max([len(n) for n in report['processes']] + [7])
    lines.append(f'{"process":<{width}}  {"samples":>7}  {"first MB":>9}  {"last MB":>9}  {"peak MB":>9}  '
                 f'{"growth MB/h":>11}')
    for name, p in report['processes'].items():
        lines.append(f'{name:<{width}}  {p["samples"]:>7}  {_fmt(p["rss_first_mb"], 5):>9}  '
                     f'{_fmt(p["rss_last_mb"], 5):>9}  {_fmt(p["rss_peak_mb"], 5):>9}  '
                     f'{_fmt(p["growth_mb_per_h"]):>11}' + ('  (exited)' if p['exited'] else ''))
    lines.append('')
    rows = []
    for status, node in report['loop'].items():
        for key, stat in node['statistics'].items():
            if not _judged(key):
                continue
            d = stat['drift']
            rows.append((f'{status} {key}', stat['unit'], d['windows'], d['median'], d['first'], d['last'],
                         d['slope_per_h'], d['drifts']))
    if rows:
        width = max(len(r[0]) for r in rows)
        lines.append(f'{"loop statistic":<{width}}  {"unit":>7}  {"windows":>7}  {"median":>9}  {"first":>9}  '
                     f'{"last":>9}  {"trend/h":>9}  drift')
        for name, unit, n, median, first, last, slope, drifts in rows:
            verdict = '-' if drifts is None else ('DRIFT' if drifts else 'flat')
            lines.append(f'{name:<{width}}  {unit:>7}  {n:>7}  {_fmt(median):>9}  {_fmt(first):>9}  '
                         f'{_fmt(last):>9}  {_fmt(slope):>9}  {verdict}')
        lines.append('')
    if report.get('error'):
        lines.append(f'error: {report["error"]}')
    if report['missed']:
        lines.append('goals missed: ' + '; '.join(report['missed']))
    if report['not_judged']:
        lines.append(f'not judged (too short): {len(report["not_judged"])} figures')
    lines.append(f'verdict: {"PASS" if report["passed"] else "FAIL"} (RSS growth <= {RSS_GOAL_MB_PER_H:g} MB/h '
                 f'per process after the warm-up, no drift of missed periods, jitter, lateness or latency)')
    return '\n'.join(lines)


def write_report(report, out_dir):
    """Write ``soak.json``, ``soak.txt`` and the plots ``rss.png`` (RSS vs time per process) and ``loop.png``
    (the judged loop statistics vs time, per node) into ``out_dir``; return the paths written."""
    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    path = os.path.join(out_dir, 'soak.json')
    with open(path, 'w') as f:
        json.dump(report, f, indent=1, allow_nan=True)
        f.write('\n')
    paths.append(path)
    path = os.path.join(out_dir, 'soak.txt')
    with open(path, 'w') as f:
        f.write(format_table(report) + '\n')
    paths.append(path)
    paths += _plots(report, out_dir)
    return paths


def _plots(report, out_dir):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    written = []
    fig, (ax, growth) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for name, p in report['processes'].items():
        if not p['t_s']:
            continue
        t = np.asarray(p['t_s']) / 60.0
        rss = np.asarray(p['rss_mb'])
        line, = ax.plot(t, rss, label=name)
        after = t >= report['warmup_s'] / 60.0
        if np.any(after):          # the growth the fit sees: RSS after the warm-up, from its first sample there
            growth.plot(t[after], rss[after] - rss[after][0], color=line.get_color(),
                        label=f'{name}: {_fmt(p["growth_mb_per_h"])} MB/h')
    for axis in (ax, growth):
        axis.axvline(report['warmup_s'] / 60.0, color='0.5', linestyle=':')
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize='small')
    ax.set_ylabel('RSS [MB]')
    growth.set_ylabel('RSS growth after\nthe warm-up [MB]')
    growth.set_xlabel('time since start of the soak [min] (dotted: end of the warm-up)')
    ax.set_title(f'soak {report.get("scenario", "")}: resident memory per process')
    path = os.path.join(out_dir, 'rss.png')
    fig.savefig(path, dpi=100, bbox_inches='tight')
    plt.close(fig)
    written.append(path)

    panels = {}
    for status, node in report['loop'].items():
        for key, stat in node['statistics'].items():
            if _judged(key) and stat['t_s']:
                panels.setdefault(key, []).append((status, stat))
    keys = sorted(panels)
    fig, axes = plt.subplots(max(len(keys), 1), 1, figsize=(9, 2.4 * max(len(keys), 1)), sharex=True,
                             squeeze=False)
    for ax, key in zip(axes[:, 0], keys):
        for status, stat in panels[key]:
            ax.plot(np.asarray(stat['t_s']) / 60.0, stat['value'], marker='.', label=status)
        ax.axvline(report['warmup_s'] / 60.0, color='0.5', linestyle=':')
        ax.set_ylabel(f'{key}\n[{stat["unit"]}]', fontsize='small')
        ax.legend(fontsize='x-small')
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel(f'time since start of the soak [min] (windows of {report["window_s"]:.0f} s)')
    path = os.path.join(out_dir, 'loop.png')
    fig.savefig(path, dpi=100, bbox_inches='tight')
    plt.close(fig)
    written.append(path)
    return written
