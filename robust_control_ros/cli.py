"""``robust-control``: the user's command line.

    robust-control run SCENARIO [--out DIR] [--execution composed|separate]
                                                   run a scenario over ROS 2, record a bag, report
    robust-control design barrier --out DIR        OCP reference/feed-forward + LMI gains -> design artifact
    robust-control evaluate barrier --out DIR      the paper's scenarios S0-S10 in batch, table and plots
    robust-control sweep SYSTEM --out DIR          robustness campaign on Dask (docs/campaigns.md)
    robust-control bench [--json]                  measure loop timing, latency and compute time
    robust-control scenarios                       list the scenarios shipped in config/scenarios
    robust-control bag info|record|play|repair     ros2 bag for pip-only installs (robust-control bag --help)
    robust-control keystore create|enclave DIR     DDS Security keystores, SROS2 layout (docs/security.md)
    robust-control soak SCENARIO --minutes N       keep a run up for N minutes: RSS and loop statistics per process
    robust-control drives SCENARIO                 a scenario's simulated CAN devices in this process (udp_multicast)

Exit status of ``run``: 0 verdict PASS, 1 the run failed, 2 configuration error, 3 verdict FAIL, 130
interrupted (``robust-control run --help``, docs/scenarios.md).
"""
import argparse
import os
import signal
import sys
import threading
import time
from pathlib import Path

from robust_control_ros.errors import ConfigError

__all__ = ['EXIT_RUN_FAILED', 'EXIT_CONFIG_ERROR', 'EXIT_VERDICT_FAILED', 'EXIT_INTERRUPTED', 'RUN_EPILOG', 'main']

#: Exit status of ``run``: the run could not be carried out or judged (a node died, the start was refused, ...).
EXIT_RUN_FAILED = 1
#: Exit status of every command: the scenario or another input is invalid (the message names the field).
EXIT_CONFIG_ERROR = 2
#: Exit status of ``run``: the run was carried out and its verdict is FAIL.
EXIT_VERDICT_FAILED = 3
#: Exit status of ``run``: stopped early by Ctrl-C or SIGTERM (the bag holds everything recorded until then).
EXIT_INTERRUPTED = 130

RUN_EPILOG = f"""exit status:
  0    the run completed and its verdict is PASS (an expected failure: its failure criteria held)
  {EXIT_RUN_FAILED}    the run failed: a node died, the start was refused, the experiment never began, or the
       bag could not be summarised (summary.json says what happened, with passed: false)
  {EXIT_CONFIG_ERROR}    configuration error: the scenario is invalid, or --out holds files no earlier run wrote;
       nothing was started and nothing removed
  {EXIT_VERDICT_FAILED}    the run completed and its verdict is FAIL (summary.json: criteria, verdict_reason)
  {EXIT_INTERRUPTED}  interrupted by Ctrl-C or SIGTERM (passed: false; the bag is complete up to then)
"""


def _parser():
    parser = argparse.ArgumentParser(prog='robust-control', description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='run a scenario over ROS 2 and write bag, summary.json and plots',
                         description='Run a scenario over ROS 2 and write bag, summary.json and plots.',
                         epilog=RUN_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    run.add_argument('scenario', help='scenario name (see `robust-control scenarios`) or path to a YAML file')
    run.add_argument('--out', type=Path, default=None,
                     help='output directory (default: results/<scenario>-<date>-<time>)')
    run.add_argument('--execution', choices=('separate', 'composed'), default=None,
                     help='separate: a process per node, topics in the loop; composed: plant and controller in one '
                          'process and one fixed-rate loop (for 500 Hz and above); default: the scenario\'s')
    run.add_argument('--quiet', action='store_true', help='no progress display')
    run.add_argument('--live', nargs='?', type=int, const=8765, default=None, metavar='PORT',
                     help='watch the run in Foxglove: a WebSocket server on ws://127.0.0.1:PORT (default 8765) '
                          'streams its topics; layouts in config/foxglove/ (docs/live_view.md)')
    run.add_argument('--keystore', type=Path, default=None, metavar='DIR',
                     help='run every process enrolled in this DDS Security keystore (SROS2 layout; created with '
                          'the enclaves it lacks), enforced; needs a Fast DDS with security (docs/security.md)')
    bench = sub.add_parser('bench', help='benchmark: loop timing, plant->controller latency, compute time')
    bench.add_argument('--json', action='store_true', help='print the results as one JSON object')
    bench.add_argument('--duration', type=float, default=10.0, help='seconds per loop measurement (default 10)')
    bench.add_argument('--only', action='append', metavar='GROUP',
                       help='run only this group (repeatable): loop, compute, pmsm_compute, ra_pkm_compute, '
                            'visual_servo_frame, batch, closed_loop, recording, flood, can_cycle, composed, startup, '
                            'topic_rates')
    sub.add_parser('scenarios', help='list the scenarios in config/scenarios')
    design = sub.add_parser('design', help='run the design procedure (OCP + LMI) and write a design artifact')
    design.add_argument('system', choices=['barrier'])
    design.add_argument('--params', type=Path, default=None,
                        help='parameter YAML (default: config/barrier/params.yaml)')
    design.add_argument('--out', type=Path, required=True, help='artifact directory to write')
    design.add_argument('--paper-variant', action='store_true',
                        help='OCP without the end-stop bound (the paper as printed: no bound on θ in (26))')
    design.add_argument('--no-tradeoff', action='store_true', help='skip the gamma*(alpha) trade-off plot')
    design.add_argument('--current-floor', type=float, default=None, metavar='FRACTION',
                        help='soft current floor of the plan as a fraction of i_aM (default: design.yaml, 0.05 as '
                             'in the paper); 0.075 leaves the braking margin the robustness sweep needs')
    evaluate = sub.add_parser('evaluate', help="the paper's evaluation (NRMSE (39) on scenarios S0-S10, see "
                                               'docs/evaluation.md) in batch mode')
    evaluate.add_argument('system', choices=['barrier'])
    evaluate.add_argument('--out', type=Path, required=True)
    from robust_control_ros.campaign_command import add_sweep_parser
    add_sweep_parser(sub)
    identify = sub.add_parser('identify', help='identify plant parameters from recorded experiments (bags)')
    identify.add_argument('bags', nargs='+', type=Path, metavar='BAG',
                          help='bag directories (barrier: the locked-rotor and the staircase run)')
    identify.add_argument('--plant', choices=['barrier', 'pmsm'], required=True)
    identify.add_argument('--out', type=Path, required=True, help='directory for params.yaml, report.yaml, plots')
    identify.add_argument('--base', type=Path, default=None,
                          help='base parameter file (default: config/barrier/params.yaml or config/pmsm/params.yaml)')
    identify.add_argument('--namespace', default=None, help='namespace of the plant topics (default: found in the bag)')
    identify.add_argument('--k-t', dest='k_t', choices=['identify', 'known'], default='identify',
                          help='barrier: k_t from the staircase (default) or from the base file')
    identify.add_argument('--no-coulomb', action='store_true', help='barrier: keep the base tau_c, fit (12) without it')
    identify.add_argument('--method', choices=['ls', 'iv', 'oe'], default='iv', help='barrier: batch estimator')
    from robust_control_ros.bag_command import add_bag_parser
    add_bag_parser(sub)
    from robust_control_ros.keystore_command import add_keystore_parser
    add_keystore_parser(sub)
    from robust_control_ros.soak_command import add_soak_parser
    add_soak_parser(sub)
    from robust_control_ros.drives_command import add_drives_parser
    add_drives_parser(sub)
    return parser


def main(argv=None):
    args = _parser().parse_args(argv)
    try:
        if args.command == 'run':
            return _run(args)
        if args.command == 'bench':
            from robust_control_ros.bench import run_benchmarks
            return run_benchmarks(duration_s=args.duration, as_json=args.json, only=args.only)
        if args.command == 'scenarios':
            return _list_scenarios()
        if args.command == 'design':
            from robust_control_ros.barrier.design_command import run_design_command
            return run_design_command(args.params, args.out, paper_variant=args.paper_variant,
                                      tradeoff=not args.no_tradeoff, current_floor=args.current_floor)
        if args.command == 'evaluate':
            from robust_control_ros.barrier.evaluation_command import run_evaluation_command
            return run_evaluation_command(args.out)
        if args.command == 'identify':
            from robust_control_ros.estimation.identify_command import main as identify_main
            return identify_main(args)
        if args.command == 'bag':
            from robust_control_ros.bag_command import main as bag_main
            return bag_main(args)
        if args.command == 'soak':
            from robust_control_ros.soak_command import main as soak_main
            return soak_main(args)
        if args.command == 'drives':
            from robust_control_ros.drives_command import main as drives_main
            return drives_main(args)
        if args.command == 'keystore':
            from robust_control_ros.keystore_command import main as keystore_main
            return keystore_main(args)
        if args.command == 'sweep':
            from robust_control_ros.campaign_command import main as sweep_main
            return sweep_main(args)
    except ConfigError as exc:
        print(f'robust-control: configuration error: {exc}', file=sys.stderr)
        return EXIT_CONFIG_ERROR
    return 0


def _run(args):
    from robust_control_ros.scenario import load_scenario
    scenario = load_scenario(args.scenario)
    if args.execution is not None:
        scenario = scenario.with_execution(args.execution)
    from robust_control_ros.ros.bringup import COMPOSED_NODE, RunError, run_cases
    if args.live is not None:
        _check_live_port(args.live)
    security = None
    if args.keystore is not None:      # refused here (one line, exit 2) before anything starts
        from robust_control_ros.security.launch import security_launch
        processes = ([COMPOSED_NODE, *scenario.outside_loop_nodes] if scenario.execution == 'composed'
                     else list(scenario.nodes))
        processes += ['live_view'] if args.live is not None else []
        security = security_launch(args.keystore, scenario.namespace, processes + ['scenario_runner'],
                                   system=scenario.system, plant=scenario.plant_node)
    out = args.out or Path('results') / f'{scenario.name}-{time.strftime("%Y%m%d-%H%M%S")}'
    interrupt, abort = threading.Event(), threading.Event()

    def on_signal(signum, frame):
        # never an exception from here: it could land in the middle of a bag write and leave the bag unreadable
        if abort.is_set():
            print(f'[run] still closing the bag (kill -9 {os.getpid()} abandons it)', file=sys.stderr, flush=True)
        elif interrupt.is_set():
            print('[run] aborting: killing the nodes, closing the bag without a summary', file=sys.stderr,
                  flush=True)
            abort.set()
        else:
            print('\n[run] stopping: closing the bag (Ctrl-C again to abort)', file=sys.stderr, flush=True)
            interrupt.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        summary = run_cases(scenario, out, progress=not args.quiet, interrupt=interrupt, abort=abort,
                            security=security, live_port=args.live)
    except RunError as exc:
        written = f'; details in {Path(out) / "summary.json"} and {Path(out) / "logs"}' if exc.summary else ''
        print(f'robust-control run: {str(exc).splitlines()[0].rstrip(":")}{written}', file=sys.stderr)
        return EXIT_RUN_FAILED
    if summary.get('aborted'):
        print(f'\nrobust-control run: {summary.get("verdict_reason", "aborted")}', file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f'\nscenario {scenario.name}: results in {Path(out).resolve()}')
    print(f'  bag:      {summary["bag"]}')
    print(f'  summary:  {Path(out) / "summary.json"}')
    if 'plots' in summary:
        print(f'  plots:    {", ".join(summary["plots"])}')
    print()
    print(_summary_text(scenario, summary))
    lost = sum((s.get('recording') or {}).get('missing', 0) for s in (summary.get('cases') or {'': summary}).values())
    if lost:
        print(f'\n{lost} plant periods are missing from the bag (the recorder fell behind on a busy machine); '
              f'the figures above miss them', file=sys.stderr)
    if 'error' in summary:
        print(f'\n{summary["error"]}', file=sys.stderr)
        return EXIT_RUN_FAILED
    if summary['interrupted']:
        print('\nrun interrupted: the bag holds everything recorded until then', file=sys.stderr)
        return EXIT_INTERRUPTED
    if not summary.get('passed'):
        return EXIT_VERDICT_FAILED
    return 0


def _check_live_port(port):
    """Refuse a ``--live`` port out of range or in use on 127.0.0.1 (one line, before anything starts)."""
    import socket
    if not 1 <= port <= 65535:
        raise ConfigError('--live', f'must be a TCP port in [1, 65535], got {port}')
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind(('127.0.0.1', port))
        except OSError:
            raise ConfigError('--live', f'127.0.0.1:{port} is in use (another live view?); give another port, '
                                        f'e.g. --live {port + 1}') from None


def _summary_text(scenario, summary):
    """The short table printed after a run: the system's own figures (its record's ``summary_table``), then the
    verdict."""
    from robust_control_ros import systems
    from robust_control_ros.verdict import verdict_table
    target = systems.system(scenario.system).summary_table
    own = systems.resolve(target)(summary) if target else None
    return f'{own}\n\n{verdict_table(summary)}' if own else verdict_table(summary)


def _list_scenarios():
    from robust_control_ros import config_values as cv
    from robust_control_ros import systems
    from robust_control_ros.resources import config_path
    from robust_control_ros.scenario import BATCH_ONLY, load_scenario
    # the systems' own strict loaders (they also check the name against the file)
    loaders = {s.name: s.loader for s in systems.SYSTEMS if s.loader}
    for path in sorted(config_path('scenarios').glob('*.yaml')):
        try:
            raw = cv.read_yaml_file(path, 'scenario')
            system = raw.get('system') if isinstance(raw, dict) else None
            if system in loaders:
                detail = systems.resolve(loaders[system])(path)
            if system in BATCH_ONLY:
                description = f'{detail.description}  (batch)'
            else:
                scenario = load_scenario(path)
                system, description = scenario.system, scenario.description
            print(f'{path.stem:<24} {system:<10} {description}')
        except ConfigError as exc:
            print(f'{path.stem:<24} INVALID: {exc}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
