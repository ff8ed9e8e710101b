"""The rate each topic actually holds, per system and execution mode (docs/interfaces.md, "Measured rates").

Each representative scenario runs as the user runs it (``robust-control run <scenario> --execution MODE``,
:func:`robust_control_ros.ros.bringup.run_scenario`), in each mode it supports, and its bag is measured by
:func:`robust_control_ros.topic_rates.topic_rates`: messages/s and samples/s by the recorder's receive times, the
sample rate by the samples' own stamps, and the largest gap between two messages.

    python -m robust_control_ros.rates_bench [DURATION_S] [--json]

No rclpy at import: the runner is imported when a run starts.
"""
import json
import sys
import tempfile
from pathlib import Path

from robust_control_ros.topic_rates import topic_rates as bag_topic_rates

__all__ = ['RATE_RUNS', 'topic_rates', 'run_rates', 'format_topic_rates', 'main']

#: The runs measured: (scenario, the execution modes it runs in, whether its duration is the benchmark's).  The
#: PMSM trajectory repeats, so its runs take the benchmark's duration; the barrier's opening (5 s), the RA-PKM's
#: triangle (8 s) and the visual servo's two set-points (15 s) have their own length.  The PMSM at 8 kHz and
#: the CAN bridge at 1 kHz SYNC run composed only; the CAN bridge runs separate at 250 Hz (ra_pkm_s1_can.yaml).
RATE_RUNS = (('barrier_S0', ('separate', 'composed'), False),
             ('pmsm_s1', ('separate', 'composed'), True),
             ('pmsm_s1_8khz', ('composed',), True),
             ('ra_pkm_s1', ('separate', 'composed'), False),
             ('visual_servo_s1', ('separate', 'composed'), False),
             ('ra_pkm_s1_can', ('separate',), False),
             ('ra_pkm_s1_can_1khz', ('composed',), False))


def topic_rates(duration_s, runs=RATE_RUNS, keep_dir=None):
    """Run each scenario of ``runs`` in each of its modes and measure the topics of its bag.

    Parameters
    ----------
    duration_s : float
        Plant time of the runs whose entry says so, s (the others run for their scenario's duration).
    runs : sequence of (str, tuple of str, bool)
        ``(scenario, modes, stretch)``, as :data:`RATE_RUNS`.
    keep_dir : str or pathlib.Path, optional
        Keep each run's output (bag, summary, logs) in ``keep_dir/<scenario>_<mode>``; default: a temporary
        directory, removed after the bag is measured.

    Returns
    -------
    dict
        ``'<scenario>/<mode>'`` -> the figures of :func:`run_rates`.
    """
    results = {}
    for name, modes, stretch in runs:
        for mode in modes:
            results[f'{name}/{mode}'] = run_rates(name, mode, duration_s if stretch else None, keep_dir=keep_dir)
    return results


def run_rates(name, mode, duration_s=None, *, keep_dir=None):
    """One run of scenario ``name`` in execution ``mode``, and the figures of its bag.

    Parameters
    ----------
    name : str
        Scenario (a name in ``config/scenarios/`` or a path).
    mode : str
        ``'separate'`` or ``'composed'``.
    duration_s : float, optional
        Plant time to run, s; None keeps the scenario's.
    keep_dir : str or pathlib.Path, optional
        Where to keep the run's output (see :func:`topic_rates`).

    Returns
    -------
    dict
        ``scenario``, ``system``, ``execution``, ``case``, ``duration_s`` (plant time asked for, s),
        ``nominal_hz`` (the loop rate, 1/period), ``passed``, ``error``, ``wall_time_s``, ``realtime_factor``
        (from the run's ``realtime`` block), ``bag_duration_s`` and ``topics`` (topic ->
        :meth:`robust_control_ros.topic_rates.TopicRate.as_dict`; empty when the bag could not be read).
    """
    from robust_control_ros.bench import bench_scenario, run_for_summary
    from robust_control_ros.ros.bringup import runspec

    scenario = bench_scenario(name, mode, duration_s)
    spec = runspec(scenario.system)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(keep_dir) / f'{name}_{mode}' if keep_dir is not None else Path(tmp) / 'run'
        summary = run_for_summary(scenario, out)      # a failed run's bag holds what it recorded
        result = {'scenario': name, 'system': scenario.system, 'execution': mode, 'case': scenario.case,
                  'duration_s': scenario.duration, 'nominal_hz': 1.0 / spec.period(scenario),
                  'passed': bool(summary.get('passed')), 'error': summary.get('error'),
                  'wall_time_s': summary.get('wall_time_s'),
                  'realtime_factor': (summary.get('realtime') or {}).get('realtime_factor'),
                  'bag_duration_s': None, 'topics': {}}
        try:
            rates = bag_topic_rates(out / 'bag')
        except Exception as exc:  # noqa: BLE001 - no bag (the run did not start) is reported, not raised
            result['error'] = result['error'] or f'could not measure the bag: {exc}'
            return result
    result['bag_duration_s'] = rates.duration_s
    result['topics'] = {topic: rate.as_dict() for topic, rate in rates.topics.items()}
    return result


def format_topic_rates(results):
    """The figures of :func:`topic_rates` as text: a header line per run, a line per topic.

    Parameters
    ----------
    results : dict
        From :func:`topic_rates`.

    Returns
    -------
    str
        Per topic: messages/s and samples/s (whole span and steady), samples per message, the stamp rate (Hz)
        and the largest gap (ms; whole span and steady).
    """
    lines = []
    for key, r in results.items():
        verdict = 'PASS' if r['passed'] else 'FAIL'
        rtf = r.get('realtime_factor')
        lines.append(f'{key}: nominal {r["nominal_hz"]:g} Hz, {verdict}, rtf {"—" if rtf is None else f"{rtf:.3f}"}, '
                     f'bag {_f(r.get("bag_duration_s"), 1)} s' + (f'  ({r["error"]})' if r.get('error') else ''))
        if r['topics']:
            width = max(len(t) for t in r['topics'])
            lines.append(f'    {"topic":<{width}}      msg/s     steady  samples/s     steady  per msg  stamp rate  '
                         'max gap [ms]  steady gap [ms]')
        for topic, t in r['topics'].items():
            low, high = t['samples_per_message']
            batch = f'{low}' if low == high else f'{low}-{high}'
            gap = None if t['max_gap_s'] is None else t['max_gap_s'] * 1e3
            steady_gap = None if t.get('steady_max_gap_s') is None else t['steady_max_gap_s'] * 1e3
            lines.append(f'    {topic:<{width}} {_f(t["messages_per_s"], 1):>10} '
                         f'{_f(t.get("steady_messages_per_s"), 1):>10} {_f(t["samples_per_s"], 1):>10} '
                         f'{_f(t.get("steady_samples_per_s"), 1):>10} {batch:>8} {_f(t["stamp_rate_hz"], 1):>11} '
                         f'{_f(gap, 1):>13} {_f(steady_gap, 1):>16}')
    return '\n'.join(lines)


def _f(value, digits):
    return '—' if value is None else f'{value:.{digits}f}'


def main(argv=None):
    """``python -m robust_control_ros.rates_bench [DURATION_S] [--json] [--keep DIR]``."""
    import argparse
    parser = argparse.ArgumentParser(prog='python -m robust_control_ros.rates_bench',
                                     description='Run the representative scenarios in both execution modes and '
                                                 'print the rate each topic held.')
    parser.add_argument('duration', nargs='?', type=float, default=10.0,
                        help='plant time of the PMSM runs, s (default 10)')
    parser.add_argument('--json', action='store_true', help='print the figures as one JSON object')
    parser.add_argument('--keep', type=Path, default=None, metavar='DIR', help='keep each run\'s output in DIR')
    parser.add_argument('--only', action='append', metavar='SCENARIO', help='run only this scenario (repeatable)')
    args = parser.parse_args(argv)
    known = [r[0] for r in RATE_RUNS]
    unknown = sorted(set(args.only or ()) - set(known))
    if unknown:
        print(f'rates_bench: --only: no run of scenario {unknown[0]!r} (runs: {", ".join(known)})', file=sys.stderr)
        return 2
    runs = [r for r in RATE_RUNS if not args.only or r[0] in args.only]
    results = topic_rates(args.duration, runs=runs, keep_dir=args.keep)
    print(json.dumps(results, indent=2) if args.json else format_topic_rates(results))
    return 0


if __name__ == '__main__':
    sys.exit(main())
