"""Benchmark of loop timing: :class:`FixedRateLoop` against a plain ``create_timer`` loop.

Each measurement runs in a fresh Python process (no state shared with the caller, the same
start-up a node has) with a realistic load: every tick publishes a ``Float64MultiArray`` command
that the same node subscribes to, so the executor has one message callback per period to service,
and a :class:`DiagnosticsReporter` publishes the loop statistics once a second.

Command line::

    python -m robust_control_ros.ros.loop_bench --kind fixed --rate 1000 --duration 10
    python -m robust_control_ros.ros.loop_bench --table --duration 10   # every kind, 100 Hz and 1 kHz

prints JSON (one object, or a list for ``--table``).  A third kind, ``'bare'``, runs
:class:`FixedRateLoop` with no ROS at all (no executor, no DDS threads): the floor this machine's
scheduler sets, against which the two ROS loops are read.  DDS stays on this host: the child process
gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless the caller set it.
"""
import argparse
import json
import os
import resource
import subprocess
import sys

from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.timing import monotonic_ns

__all__ = ['KINDS', 'WARMUP_S', 'measure_loop', 'format_table', 'main']

KINDS = ('fixed', 'timer', 'bare')
#: Start-up time excluded from the statistics (DDS discovery, first allocations), s.
WARMUP_S = 1.5


def measure_loop(kind, rate_hz, duration_s, *, domain_id=None, timeout_s=None):
    """Measure one loop in a fresh process.

    Parameters
    ----------
    kind : {'fixed', 'timer', 'bare'}
        ``'fixed'``: :class:`~robust_control_ros.ros.timing.FixedRateLoop`; ``'timer'``: a plain
        ``node.create_timer`` loop (:class:`~robust_control_ros.ros.timing.TimerLoop`);
        ``'bare'``: ``FixedRateLoop`` without ROS (the machine's own floor).
    rate_hz : float
        Nominal loop rate, Hz, in (0.1, 10000].
    duration_s : float
        Measured time, s (after a start-up of ``WARMUP_S`` that is not counted), > 0.
    domain_id : int, optional
        ``ROS_DOMAIN_ID`` of the child; default: inherited from this process.
    timeout_s : float, optional
        Kill the child after this long; default ``duration_s + 30``.

    Returns
    -------
    dict
        ``kind``, ``nominal_rate_hz``, ``duration_s``, ``rate_hz`` (achieved),
        ``period_error_{mean,p99,max}_us``, ``lateness_p99_us``, ``work_mean_us``,
        ``missed_deadlines``, ``overruns``, ``ticks``, ``cpu_percent`` (user + system time of
        the child over the measured interval, percent of one core), ``sched_fifo`` (1 if the
        real-time policy took) and ``messages_received``.

    Raises
    ------
    ConfigError
        For an unknown ``kind`` or a rate/duration out of range.
    RuntimeError
        If the child process fails.
    """
    _check_args(kind, rate_hz, duration_s)
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(domain_id))
    cmd = [sys.executable, '-m', 'robust_control_ros.ros.loop_bench', '--kind', kind,
           '--rate', repr(float(rate_hz)), '--duration', repr(float(duration_s)), '--in-process']
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True,
                          timeout=timeout_s if timeout_s is not None else duration_s + WARMUP_S + 30)
    if proc.returncode != 0:
        raise RuntimeError(f'loop benchmark ({kind}, {rate_hz} Hz) failed with status '
                           f'{proc.returncode}: {proc.stderr.strip()[-2000:]}')
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _check_args(kind, rate_hz, duration_s):
    if kind not in KINDS:
        raise ConfigError('kind', f"must be one of {', '.join(KINDS)}, got {kind!r}")
    if not 0.1 < float(rate_hz) <= 10_000:
        raise ConfigError('rate_hz', f'must be in (0.1, 10000] Hz, got {rate_hz!r}')
    if not 0.0 < float(duration_s) <= 3600:
        raise ConfigError('duration_s', f'must be in (0, 3600] s, got {duration_s!r}')


class _StopAt:
    """Stop token that becomes set at a given monotonic time (and on SIGINT through ``set``)."""

    def __init__(self, end_ns):
        self.end_ns = end_ns
        self._set = False

    def set(self, *_):
        self._set = True

    def is_set(self):
        return self._set or monotonic_ns() >= self.end_ns


def _cpu_s():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _measure_in_process(kind, rate_hz, duration_s):
    """Run the loop here and return the result dict of :func:`measure_loop`."""
    if kind == 'bare':
        return _measure_bare(rate_hz, duration_s)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
    from std_msgs.msg import Float64MultiArray

    from robust_control_ros.ros.diagnostics import DiagnosticsReporter
    from robust_control_ros.ros.timing import FixedRateLoop, LoopStats, TimerLoop

    period_s = 1.0 / rate_hz
    rclpy.init(args=[])
    node = rclpy.create_node(f'loop_bench_{kind}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT)
    received = [0]
    publisher = node.create_publisher(Float64MultiArray, 'loop_bench/commands', qos)
    node.create_subscription(Float64MultiArray, 'loop_bench/commands',
                             lambda _msg: received.__setitem__(0, received[0] + 1), qos)
    n_ticks = int(duration_s * rate_hz) + 16
    stats = LoopStats(period_s, window=max(n_ticks, 2))
    diagnostics = DiagnosticsReporter(node, f'{kind} loop')
    diagnostics.add_loop('loop', stats)

    start = monotonic_ns()
    measure_from = start + int(WARMUP_S * 1e9)
    stop = _StopAt(measure_from + int(duration_s * 1e9))
    marks = {}
    msg = Float64MultiArray()
    msg.data = [0.0, 0.0]

    def on_tick(k, deadline_ns):
        if 'cpu0' not in marks and deadline_ns >= measure_from:
            stats.reset()
            received[0] = 0
            marks['cpu0'] = _cpu_s()
            marks['t0'] = monotonic_ns()
        msg.data = [float(k), deadline_ns * 1e-9]
        publisher.publish(msg)

    try:
        if kind == 'fixed':
            loop = FixedRateLoop(period_s, on_tick, executor=executor, stop=stop, stats=stats)
        else:
            loop = TimerLoop(period_s, on_tick, node=node, executor=executor, stop=stop, stats=stats)
        loop.run()
        result = _result(kind, rate_hz, duration_s, stats.snapshot(), marks, start, received[0])
    finally:
        diagnostics.destroy()
        node.destroy_node()
        rclpy.try_shutdown()
    return result


def _measure_bare(rate_hz, duration_s):
    """:class:`FixedRateLoop` with no executor and no DDS: what the scheduler alone delivers."""
    from robust_control_ros.ros.timing import FixedRateLoop, LoopStats

    period_s = 1.0 / rate_hz
    stats = LoopStats(period_s, window=int(duration_s * rate_hz) + 16)
    start = monotonic_ns()
    measure_from = start + int(WARMUP_S * 1e9)
    stop = _StopAt(measure_from + int(duration_s * 1e9))
    marks = {}
    data = [0.0, 0.0]

    def on_tick(k, deadline_ns):
        if 'cpu0' not in marks and deadline_ns >= measure_from:
            stats.reset()
            marks['cpu0'] = _cpu_s()
            marks['t0'] = monotonic_ns()
        data[0], data[1] = float(k), deadline_ns * 1e-9

    FixedRateLoop(period_s, on_tick, executor=None, stop=stop, stats=stats).run()
    return _result('bare', rate_hz, duration_s, stats.snapshot(), marks, start, 0)


def _result(kind, rate_hz, duration_s, snap, marks, start, received):
    cpu = _cpu_s() - marks.get('cpu0', 0.0)
    wall = (monotonic_ns() - marks.get('t0', start)) / 1e9
    return {
        'kind': kind,
        'nominal_rate_hz': rate_hz,
        'duration_s': duration_s,
        'rate_hz': snap['rate_hz'],
        'period_error_mean_us': snap['period_error_mean_us'],
        'period_error_p99_us': snap['period_error_p99_us'],
        'period_error_max_us': snap['period_error_max_us'],
        'lateness_p99_us': snap['lateness_p99_us'],
        'work_mean_us': snap['work_mean_us'],
        'missed_deadlines': int(snap['missed_deadlines']),
        'overruns': int(snap['total_overruns']),
        'ticks': int(snap['ticks']),
        'cpu_percent': 100.0 * cpu / wall if wall > 0 else 0.0,
        'sched_fifo': int(snap.get('sched_fifo', 0.0)),
        'messages_received': received,
    }


def format_table(results):
    """Return a Markdown table of :func:`measure_loop` results."""
    lines = ['| loop | rate (Hz) | achieved (Hz) | period err mean / p99 / max (us) '
             '| missed | overruns | CPU % |',
             '|---|---|---|---|---|---|---|']
    for r in results:
        lines.append(f"| {r['kind']} | {r['nominal_rate_hz']:g} | {r['rate_hz']:.2f} | "
                     f"{r['period_error_mean_us']:.1f} / {r['period_error_p99_us']:.1f} / "
                     f"{r['period_error_max_us']:.1f} | {r['missed_deadlines']} | {r['overruns']} | "
                     f"{r['cpu_percent']:.1f} |")
    return '\n'.join(lines)


def main(argv=None):
    """Command-line entry: print the JSON of one measurement, or of the whole table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--kind', choices=KINDS, default='fixed')
    parser.add_argument('--rate', type=float, default=1000.0, help='loop rate, Hz')
    parser.add_argument('--duration', type=float, default=10.0, help='measured time, s')
    parser.add_argument('--table', action='store_true',
                        help='measure every kind at 100 Hz and 1 kHz (one process each)')
    parser.add_argument('--markdown', action='store_true', help='with --table: print a Markdown table')
    parser.add_argument('--in-process', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    try:
        if args.table:
            results = [measure_loop(kind, rate, args.duration)
                       for rate in (100.0, 1000.0) for kind in ('timer', 'fixed', 'bare')]
            print(format_table(results) if args.markdown else json.dumps(results))
        elif args.in_process:
            _check_args(args.kind, args.rate, args.duration)
            print(json.dumps(_measure_in_process(args.kind, args.rate, args.duration)))
        else:
            print(json.dumps(measure_loop(args.kind, args.rate, args.duration)))
    except ConfigError as exc:
        print(f'loop_bench: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
