"""Throughput of campaigns: samples/s of each system's shipped campaign on 1 and 2 LocalCluster workers.

``python -m robust_control_ros.campaigns.bench [--systems barrier pmsm ...] [--workers 1 2] [--json]``.  Each
measurement starts a LocalCluster, warms every worker with one sample (imports, numba kernels from the disk
cache, the barrier's design), then times the chunks of the first ``n`` samples of the campaign, results
gathered in the driver (no Parquet).  The figures depend on the machine's load: the 1-minute load average is
reported with them (docs/campaigns.md).
"""
import argparse
import json
import os
import sys
import time

__all__ = ['DEFAULT_SAMPLES', 'measure', 'run_bench', 'main']

#: Samples timed per system (about 2-20 s of work on one core each, idle): an even number of the campaign's
#: chunks, so that two workers share them evenly (PMSM once had 12 samples = 3 chunks of 4: 2 workers ≤ 1.5×).
DEFAULT_SAMPLES = {'barrier': 60, 'pmsm': 48, 'ra_pkm': 40, 'visual_servo': 40, 'estimation': 10}


def _warm(document):
    from robust_control_ros.campaigns.worker import run_chunk
    run_chunk(document, -1, [0])
    return os.getpid()


def measure(system, workers, n=None, chunk=None):
    """Samples/s of ``system``'s shipped campaign on ``workers`` warm worker processes.

    Returns
    -------
    dict
        ``system``, ``workers``, ``samples``, ``wall_s``, ``samples_per_s``, ``load_avg_1min`` (at the end).
    """
    from distributed import Client, LocalCluster

    from robust_control_ros import config_values as cv
    from robust_control_ros.campaigns.spec import campaign_from_mapping, default_campaign_path
    from robust_control_ros.campaigns.worker import run_chunk
    n = n or DEFAULT_SAMPLES[system]
    raw = cv.read_yaml_mapping(default_campaign_path(system), 'campaign')
    raw['n'] = n
    if chunk:
        raw['chunk'] = chunk
    campaign = campaign_from_mapping(raw, check=False)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=40) as cluster, Client(cluster) as client:
        client.run(_warm, campaign.document)
        start = time.perf_counter()
        futures = [client.submit(run_chunk, campaign.document, k, list(r), pure=False) for k, r in campaign.chunks()]
        rows = sum(len(f['rows']) for f in client.gather(futures))
        wall = time.perf_counter() - start
    return {'system': system, 'workers': workers, 'samples': rows, 'chunk': campaign.chunk, 'wall_s': wall,
            'samples_per_s': rows / wall, 'load_avg_1min': os.getloadavg()[0]}


def run_bench(systems=None, workers=(1, 2), stream=None):
    """:func:`measure` for each system and worker count; one line per figure on ``stream``."""
    stream = stream or sys.stderr
    out = []
    for system in systems or DEFAULT_SAMPLES:
        for w in workers:
            figure = measure(system, w)
            out.append(figure)
            print(f'{system:13s} {w} workers: {figure["samples_per_s"]:.2f} samples/s ({figure["samples"]} samples '
                  f'in {figure["wall_s"]:.1f} s, load {figure["load_avg_1min"]:.2f})', file=stream, flush=True)
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m robust_control_ros.campaigns.bench')
    parser.add_argument('--systems', nargs='+', choices=sorted(DEFAULT_SAMPLES), default=None)
    parser.add_argument('--workers', nargs='+', type=int, default=[1, 2])
    parser.add_argument('--json', action='store_true', help='print the figures as JSON on stdout')
    args = parser.parse_args(argv)
    figures = run_bench(args.systems, args.workers)
    if args.json:
        print(json.dumps(figures, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
