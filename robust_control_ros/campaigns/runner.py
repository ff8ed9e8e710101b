"""The Dask driver of a campaign: chunks of samples as tasks, results streamed to Parquet as they come back.

Default: an embedded ``distributed.LocalCluster`` with one single-threaded worker process per core
(``workers``); with ``scheduler`` the same tasks go to an existing cluster (``dask scheduler`` / ``dask worker``,
docs/campaigns.md).  Each finished chunk is written at once (:mod:`.store`); a worker lost mid-chunk is
replaced by the scheduler, which runs the chunk again elsewhere, and a campaign stopped for any reason resumes
with ``resume=True`` by running only the chunks that have no part file yet.
"""
import os
import sys
import time
import uuid
from dataclasses import dataclass

from robust_control_ros.campaigns import store
from robust_control_ros.campaigns.worker import run_chunk
from robust_control_ros.errors import ConfigError

__all__ = ['CampaignRun', 'run_campaign', 'format_eta']

#: How long the driver tries to reach a ``--scheduler`` before it gives up.
_CONNECT_TIMEOUT = '10s'


@dataclass
class CampaignRun:
    """What a run of :func:`run_campaign` did.

    Attributes
    ----------
    ran_chunks, skipped_chunks : int
        Chunks run now, and chunks already finished by an earlier run (resume).
    samples : int
        Samples run now.
    wall_time_s : float
    workers : int
        Workers of the cluster when the run started.
    dashboard : str
        Address of the Dask dashboard ('' if none).
    token : str
        Stamp of this run in the ``token`` column of its rows.
    criteria : dict
        ``{label: (text, controller)}`` of the criteria seen.
    complete : bool
        Every chunk of the campaign has a part file.
    interrupted : bool
        Stopped by Ctrl-C (the finished chunks are kept: continue with ``resume=True``).
    """

    ran_chunks: int
    skipped_chunks: int
    samples: int
    wall_time_s: float
    workers: int
    dashboard: str
    token: str
    criteria: dict
    complete: bool
    interrupted: bool = False


def format_eta(seconds):
    """``'1h02m'``, ``'3m05s'``, ``'12s'``."""
    if seconds != seconds or seconds == float('inf'):
        return '?'
    s = int(round(seconds))
    if s >= 3600:
        return f'{s // 3600}h{s % 3600 // 60:02d}m'
    if s >= 60:
        return f'{s // 60}m{s % 60:02d}s'
    return f'{s}s'


def _client(workers, scheduler):
    from distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout=_CONNECT_TIMEOUT), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError('--scheduler', f'cannot reach a Dask scheduler at {scheduler}: {exc}') from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address='127.0.0.1:0',
                           silence_logs=40)
    return Client(cluster), cluster


def _dashboard(client):
    try:
        link = client.dashboard_link or ''
    except Exception:       # no dashboard on this scheduler
        return ''
    import importlib.util
    if link and importlib.util.find_spec('bokeh') is None:
        return f'{link} (not served here: the dashboard needs bokeh)'
    return link


def run_campaign(campaign, out_dir, *, workers=None, scheduler=None, resume=False, stop_after_chunks=None,
                 stream=None):
    """Run the chunks of ``campaign`` that ``out_dir`` does not hold yet.

    Parameters
    ----------
    campaign : Campaign
    out_dir : str or Path
    workers : int, optional
        Worker processes of the embedded cluster (default: one per core).
    scheduler : str, optional
        Address of an existing scheduler (``tcp://host:8786``) instead of the embedded cluster.
    resume : bool
        Keep the part files of an earlier run of the same campaign and run the missing chunks only.  Without it,
        the part files of an earlier run (listed in the manifest) are replaced.
    stop_after_chunks : int, optional
        Stop (cancelling the rest) once this many chunks are written: an interrupted campaign, for tests.
    stream : file, optional
        Default ``sys.stderr``: progress lines (samples done / N, rate, ETA; the dashboard address at start).

    Returns
    -------
    CampaignRun

    Raises
    ------
    ConfigError
        Resuming another campaign, or an unreachable scheduler.
    """
    from distributed import as_completed
    stream = stream or sys.stderr
    manifest = store.Manifest(out_dir)
    digest = campaign.digest()
    if resume:
        if manifest.data.get('campaign') not in (None, digest):
            raise ConfigError('--resume', f'{out_dir} holds another campaign (digest {manifest.data["campaign"]}, '
                                          f'this one {digest}); use another --out or drop --resume')
        done = store.finished_chunks(out_dir)
    else:
        manifest.remove_results()
        manifest.check_free([f'{store.RESULTS_DIR}/{p.name}' for p in
                             (store.part_path(out_dir, k) for k, _ in campaign.chunks())])
        done = set()
    manifest.save(digest)
    chunks = [(k, r) for k, r in campaign.chunks() if k not in done]
    token = uuid.uuid4().hex[:12]
    start = time.perf_counter()
    ran = samples = 0
    interrupted = False
    criteria = {}
    pending_total = sum(len(r) for _, r in chunks)
    already = campaign.n - pending_total
    if not chunks:
        print(f'[sweep] {campaign.system}: all {campaign.n} samples are in {out_dir} already', file=stream, flush=True)
        return CampaignRun(0, len(done), 0, 0.0, 0, '', token, criteria, True)
    client, cluster = _client(workers, scheduler)
    try:
        n_workers = len(client.scheduler_info().get('workers', {}))
        dashboard = _dashboard(client)
        print(f'[sweep] {campaign.system}: {campaign.n} samples in {len(campaign.chunks())} chunks of '
              f'{campaign.chunk}; {len(chunks)} chunks to run on {n_workers} workers'
              + (f'; dashboard {dashboard}' if dashboard else ''), file=stream, flush=True)
        document = campaign.document
        futures = [client.submit(run_chunk, document, k, list(r), token, key=f'campaign-{digest}-{k}-{token}',
                                 pure=False, retries=2) for k, r in chunks]
        last_print = 0.0
        try:
            for future in as_completed(futures):
                result = future.result()
                path = store.write_part(out_dir, result['chunk'], result['rows'])
                manifest.add(path)
                criteria.update(result['criteria'])
                manifest.data.setdefault('criteria', {}).update({k: list(v) for k, v in result['criteria'].items()})
                manifest.save()
                ran += 1
                samples += len(result['rows'])
                now = time.perf_counter() - start
                if now - last_print >= 1.0 or ran == len(chunks):
                    rate = samples / now if now > 0 else float('nan')
                    eta = (pending_total - samples) / rate if rate > 0 else float('inf')
                    print(f'[sweep] {already + samples}/{campaign.n} samples, {rate:.2f} samples/s, '
                          f'ETA {format_eta(eta)}', file=stream, flush=True)
                    last_print = now
                if stop_after_chunks is not None and ran >= stop_after_chunks:
                    break
        except KeyboardInterrupt:        # Ctrl-C: keep what is written, stop the rest
            interrupted = True
        for f in futures:
            f.cancel()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    complete = len(store.finished_chunks(out_dir)) >= len(campaign.chunks())
    return CampaignRun(ran, len(done), samples, time.perf_counter() - start, n_workers, dashboard, token, criteria,
                       complete, interrupted)
