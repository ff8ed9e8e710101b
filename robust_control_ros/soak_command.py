"""``robust-control soak``: keep a scenario's nodes up for minutes to hours and judge memory and loop timing.

    robust-control soak SCENARIO --minutes N [--out DIR] [--execution separate|composed] [--sample-every S]
                        [--window S] [--warmup S] [--bag] [--quiet]

The nodes run as in ``robust-control run``; the experiment is repeated for the whole soak (the barrier opens again
after each opening, the other systems reset the plant and start again).  Every ``--sample-every`` seconds the RSS
of the soak's own process and of every node process is sampled; the nodes' ``/diagnostics`` reports are folded
into windows of ``--window`` seconds.  ``DIR`` receives ``soak.json``, ``soak.txt`` (the table), ``rss.png``,
``loop.png``, ``params/`` and ``logs/`` (and ``bag/`` with ``--bag``).  The goals
(:mod:`robust_control_ros.soak`): RSS growth of every process after the warm-up at most 1 MB/h, and no drift of
missed deadlines, overruns, late commands, period error, lateness or latency.

Exit status: 0 the soak ran and met the goals, 1 it failed (a node died, the nodes never became ready, every start
was refused), 2 bad input, 3 a goal was missed (the verdict names it), 130 interrupted (the report is written).
"""
import argparse
import math
import signal
import sys
import threading
import time
from pathlib import Path

__all__ = ['add_soak_parser', 'main', 'EXIT_GOAL_MISSED', 'EXIT_BAD_INPUT', 'EXIT_INTERRUPTED', 'EXIT_FAILED']

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_GOAL_MISSED = 3
EXIT_INTERRUPTED = 130


def add_soak_parser(subparsers):
    """Add ``soak`` to the ``robust-control`` subparsers."""
    soak = subparsers.add_parser(
        'soak', help='keep a scenario running for N minutes; RSS growth and loop-statistics drift per process',
        description='Keep the nodes of a scenario up for N minutes, repeating its experiment, and sample the RSS '
                    'and the loop statistics of every process: RSS growth per hour after a warm-up (goal '
                    '<= 1 MB/h) and the drift of missed deadlines, jitter and latency.',
        epilog='Exit status: 0 goals met, 1 the soak failed, 2 bad input, 3 a goal missed, 130 interrupted. '
               'Ctrl-C ends the soak early and still writes the report.')
    soak.add_argument('scenario', help='scenario name (see `robust-control scenarios`) or path to a YAML file')
    soak.add_argument('--minutes', type=float, required=True, metavar='N', help='length of the soak, min')
    soak.add_argument('--out', type=Path, default=None, metavar='DIR',
                      help='new or empty output directory (default: results/soak-<scenario>-<date>-<time>)')
    soak.add_argument('--execution', choices=('separate', 'composed'), default=None,
                      help="separate: a process per node; composed: one process, one loop; default: the scenario's")
    soak.add_argument('--sample-every', type=float, default=5.0, metavar='S',
                      help='RSS sampling period, s (default 5)')
    soak.add_argument('--window', type=float, default=None, metavar='S',
                      help='window of the loop statistics, s (default 60, a tenth of a soak under 10 min)')
    soak.add_argument('--warmup', type=float, default=None, metavar='S',
                      help='warm-up left out of the fits, s (default: the first 10 %% of the soak, at least 2 min '
                           'but at most half of it)')
    soak.add_argument('--bag', action='store_true', help='record every topic into DIR/bag (default: no bag)')
    soak.add_argument('--quiet', action='store_true', help='no progress lines')
    return soak


def _options(args):
    """SoakOptions from the arguments; ConfigError naming the option for a bad value."""
    from robust_control_ros.errors import ConfigError
    from robust_control_ros.ros.soak_monitor import SoakOptions

    def positive(value, name, upper=None):
        if value is None:
            return None
        if not math.isfinite(value) or value <= 0.0 or (upper is not None and value > upper):
            bound = f' and <= {upper:g}' if upper is not None else ''
            raise ConfigError(name, f'must be a number > 0{bound}, got {value:g}')
        return value

    positive(args.minutes, '--minutes', upper=7 * 24 * 60.0)
    positive(args.sample_every, '--sample-every', upper=3600.0)
    positive(args.window, '--window', upper=24 * 3600.0)
    if args.warmup is not None and not (math.isfinite(args.warmup) and 0.0 <= args.warmup < 60.0 * args.minutes):
        raise ConfigError('--warmup', f'must be >= 0 s and shorter than the soak ({60.0 * args.minutes:g} s), '
                                      f'got {args.warmup:g}')
    return SoakOptions(args.minutes, sample_every_s=args.sample_every, window_s=args.window,
                       warmup_s=args.warmup, bag=args.bag)


def main(args):
    """Run ``robust-control soak`` (argparse namespace); return the exit status."""
    from robust_control_ros.errors import ConfigError
    try:
        from robust_control_ros.scenario import load_scenario
        options = _options(args)
        scenario = load_scenario(args.scenario)
        if args.execution is not None:
            scenario = scenario.with_execution(args.execution)
        out = args.out or Path('results') / f'soak-{scenario.name}-{time.strftime("%Y%m%d-%H%M%S")}'
        from robust_control_ros.ros.soak_monitor import check_soak_output, run_soak
        check_soak_output(out)
    except ConfigError as exc:
        print(f'robust-control soak: configuration error: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    interrupt = threading.Event()

    def on_signal(signum, frame):
        if interrupt.is_set():
            raise KeyboardInterrupt
        print('\n[soak] stopping: writing the report (Ctrl-C again to abort)', file=sys.stderr, flush=True)
        interrupt.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        report = run_soak(scenario, out, options, progress=not args.quiet, interrupt=interrupt)
    except ConfigError as exc:
        print(f'robust-control soak: configuration error: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    from robust_control_ros.soak import format_table
    print(format_table(report))
    print(f'\nsoak of {scenario.name}: report in {Path(out).resolve() / "soak.json"}')
    if report.get('error'):
        print(f'robust-control soak: {report["error"].splitlines()[0]}; details in {Path(out) / "logs"}',
              file=sys.stderr)
        return EXIT_FAILED
    if report['interrupted']:
        print('soak interrupted: the report covers the time until then', file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0 if report['passed'] else EXIT_GOAL_MISSED


if __name__ == '__main__':
    parser = argparse.ArgumentParser(prog='robust-control')
    add_soak_parser(parser.add_subparsers(dest='command', required=True))
    sys.exit(main(parser.parse_args()))
