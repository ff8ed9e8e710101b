"""``robust-control sweep <system>``: a robustness campaign on Dask (docs/campaigns.md).

``robust-control sweep <system> [--campaign FILE] [--n N] [--seed S] --out DIR [--workers N]
[--scheduler ADDR] [--resume] [--fail-under RATE] [--design DIR]``; the campaign file defaults to
``config/campaigns/<system>.yaml``.  Exit status: 0 the campaign ran (whatever it found), 1 the overall pass rate
is below ``--fail-under``, 2 bad input (the message names the field), 130 stopped by Ctrl-C (what finished is kept:
``--resume`` continues).
"""
import argparse
import sys
from pathlib import Path

from robust_control_ros.errors import ConfigError

__all__ = ['add_sweep_parser', 'main', 'run_sweep_campaign']

EXIT_BELOW_RATE = 1
EXIT_CONFIG_ERROR = 2
#: Stopped by Ctrl-C: the finished chunks and a report of them are in --out (continue with --resume).
EXIT_INTERRUPTED = 130


def add_sweep_parser(subparsers):
    """Add the ``sweep`` subcommand to ``subparsers`` (of ``argparse``); returns its parser."""
    from robust_control_ros.campaigns.spec import SYSTEMS
    sweep = subparsers.add_parser('sweep', help='robustness campaign over perturbed plants on Dask '
                                                '(docs/campaigns.md)')
    sweep.add_argument('system', choices=SYSTEMS)
    sweep.add_argument('--campaign', type=Path, default=None,
                       help='campaign file (default: config/campaigns/<system>.yaml)')
    sweep.add_argument('--n', type=int, default=None, help="number of samples (default: the campaign file's)")
    sweep.add_argument('--seed', type=int, default=None, help="seed of the draws (default: the campaign file's)")
    sweep.add_argument('--out', type=Path, required=True, help='directory for results/, summary.md, plots')
    sweep.add_argument('--workers', type=int, default=None,
                       help='worker processes of the embedded LocalCluster (default: one per core)')
    sweep.add_argument('--scheduler', default=None, help='address of an existing Dask scheduler, tcp://host:8786')
    sweep.add_argument('--resume', action='store_true', help='run only the chunks --out does not hold yet')
    sweep.add_argument('--fail-under', dest='fail_under', type=float, default=None, metavar='RATE',
                       help='exit 1 if the overall pass rate is below RATE (in [0, 1])')
    sweep.add_argument('--design', type=Path, default=None,
                       help='barrier: design artifact the controllers use (default: the one the scenario names)')
    return sweep


def _campaign(args):
    from robust_control_ros import config_values as cv
    from robust_control_ros.campaigns.spec import campaign_from_mapping, default_campaign_path
    path = args.campaign or default_campaign_path(args.system)
    if not Path(path).is_file():
        raise ConfigError('--campaign', f'no campaign file {path}')
    raw = cv.read_yaml_mapping(path, 'campaign')
    if raw.get('system') != args.system:
        raise ConfigError('system', f'{path} is a campaign for {raw.get("system")!r}, not {args.system}')
    if args.n is not None:
        if 'grid' in raw:
            raise ConfigError('--n', 'the campaign has a grid: its size is the number of samples')
        raw['n'] = args.n
    if args.seed is not None:
        raw['seed'] = args.seed
    if args.design is not None:
        if args.system != 'barrier':
            raise ConfigError('--design', 'applies to the barrier only')
        from robust_control_ros.barrier.sweep import checked_design_dir
        design = checked_design_dir(args.design)
        raw['overrides'] = cv.merged(raw.get('overrides') or {},
                                     {'reference': {'design': str(design.resolve())}})
    for flag, value, lo in (('--n', args.n, 1), ('--workers', args.workers, 1), ('--seed', args.seed, 0)):
        if value is not None and value < lo:
            raise ConfigError(flag, f'must be >= {lo}, got {value}')
    if args.fail_under is not None and not 0.0 <= args.fail_under <= 1.0:
        raise ConfigError('--fail-under', f'must be a rate in [0, 1], got {args.fail_under}')
    return campaign_from_mapping(raw, base_dir=Path(path).parent)


def run_sweep_campaign(args, stream=None, stop_after_chunks=None):
    """Run the campaign of parsed ``args`` and write its report; returns ``(exit status, summary)``."""
    from robust_control_ros.campaigns import store
    from robust_control_ros.campaigns.report import write_report
    from robust_control_ros.campaigns.runner import run_campaign
    stream = stream or sys.stderr
    campaign = _campaign(args)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError('--out', f'{out} is not a directory')
    out.mkdir(parents=True, exist_ok=True)
    run = run_campaign(campaign, out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                       stop_after_chunks=stop_after_chunks, stream=stream)
    manifest = store.Manifest(out)
    criteria = {k: tuple(v) for k, v in manifest.data.get('criteria', {}).items()}
    summary = write_report(campaign, out, store.read_results(out), criteria, manifest, run.wall_time_s)
    o = summary['overall']
    print(f'[sweep] {o["passed"]}/{o["n"]} samples pass ({o["rate"]:.1%}, 95 % Wilson '
          f'[{o["wilson95"][0]:.1%}, {o["wilson95"][1]:.1%}]); report in {(out / "summary.md").resolve()}',
          file=stream, flush=True)
    for w in summary['worst'][:1]:
        print(f'[sweep] worst sample {w["sample"]}: {w["command"]}', file=stream, flush=True)
    if not run.complete:
        print(f'[sweep] incomplete: {summary["n"]}/{campaign.n} samples; finish with --resume', file=stream)
    if run.interrupted:
        return EXIT_INTERRUPTED, summary
    if args.fail_under is not None and o['rate'] < args.fail_under:
        return EXIT_BELOW_RATE, summary
    return 0, summary


def main(args):
    """``robust-control sweep`` with parsed ``args``: 0 ran, 1 below --fail-under, 2 bad input."""
    try:
        return run_sweep_campaign(args)[0]
    except ConfigError as exc:
        print(f'robust-control: configuration error: {exc}', file=sys.stderr)
        return EXIT_CONFIG_ERROR


def _standalone(argv=None):
    parser = argparse.ArgumentParser(prog='robust-control')
    add_sweep_parser(parser.add_subparsers(dest='command', required=True))
    return main(parser.parse_args(argv))


if __name__ == '__main__':
    sys.exit(_standalone())
