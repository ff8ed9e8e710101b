"""Campaigns on Dask: an embedded LocalCluster, an interrupted and resumed campaign, an external scheduler.

The cheapest system is the barrier (about 0.1 s a sample once a worker is warm); these campaigns run the
proposed controller only, on 12 samples.
"""
import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from robust_control_ros.campaign_command import add_sweep_parser, main, run_sweep_campaign
from robust_control_ros.campaigns import store
from robust_control_ros.campaigns.spec import load_campaign
from robust_control_ros.criteria import Criterion

pytestmark = pytest.mark.slow

N = 12
CHUNK = 3
IMPACT_LIMIT = 0.05


def _campaign_file(tmp_path, n=N):
    path = tmp_path / 'barrier_small.yaml'
    path.write_text(yaml.safe_dump({
        'system': 'barrier', 'scenario': 'barrier_S0', 'n': n, 'seed': 3, 'chunk': CHUNK, 'worst': 2,
        'controllers': ['lmi_20_pi6'],
        'parameters': {'plant.mismatch.J_scale': {'dist': 'uniform', 'low': 0.8, 'high': 1.3},
                       'plant.wind.tau_w0': {'dist': 'uniform', 'low': -10.0, 'high': 10.0}},
        'criteria': [{'metric': 'impact_speed_bar', 'le': IMPACT_LIMIT}],
        'metrics': ['nrmse_window']}))
    return path


def _args(*argv):
    parser = argparse.ArgumentParser()
    add_sweep_parser(parser.add_subparsers(dest='command'))
    return parser.parse_args(['sweep', *map(str, argv)])


def _check_rows(results, campaign):
    assert results['sample'] == list(range(campaign.n))                       # every sample once
    crit = Criterion('impact_speed_bar', 'le', IMPACT_LIMIT)
    label = 'c:lmi_20_pi6/k0_impact_speed_bar'
    for i, row_index in enumerate(results['sample']):
        values = campaign.values(row_index)
        for path, value in values.items():
            assert results[f'p:{path}'][i] == pytest.approx(value, rel=1e-12)   # the draws of (seed, index)
        assert results['error'][i] == ''
        assert results[f'{label}:passed'][i] == crit.check(results[f'{label}:value'][i])
        assert results['passed'][i] == results[f'{label}:passed'][i]
        assert 0.0 < results['m:lmi_20_pi6/nrmse_window'][i] < 1.0


def test_small_campaign_on_a_local_cluster_of_two_processes(tmp_path, capsys):
    out = tmp_path / 'out'
    (out / 'notes.txt').parent.mkdir()
    (out / 'notes.txt').write_text('mine')                                    # a user's file in --out
    status, summary = run_sweep_campaign(_args('barrier', '--campaign', _campaign_file(tmp_path), '--out', out,
                                               '--workers', 2))
    campaign = load_campaign(out / 'campaign.yaml', check=False)
    results = store.read_results(out)
    _check_rows(results, campaign)
    assert len(set(results['worker'])) == 2                                   # both worker processes ran chunks
    assert os.getpid() not in results['worker']
    parts = sorted((out / 'results').glob('part-*.parquet'))
    assert len(parts) == N // CHUNK
    passes = sum(results['passed'])
    assert summary['overall']['passed'] == passes and summary['overall']['n'] == N
    lo, hi = summary['overall']['wilson95']
    assert lo <= passes / N <= hi
    assert status == 0
    for name in ('summary.md', 'summary.json', 'histograms.png', 'scatter.png', 'campaign.yaml'):
        assert (out / name).stat().st_size > 0, name
    worst = summary['worst']
    assert len(worst) == 2
    margins = sorted(m for m in results['worst_margin'])
    assert worst[0]['worst_margin'] == pytest.approx(margins[0])
    from robust_control_ros.scenario import load_scenario
    scenario = load_scenario(worst[0]['scenario_file'])                       # a scenario the nodes accept
    sample = campaign.values(worst[0]['sample'])
    assert scenario.sections['plant']['mismatch']['J_scale'] == pytest.approx(sample['plant.mismatch.J_scale'])
    assert (out / 'notes.txt').read_text() == 'mine'
    err = capsys.readouterr().err
    assert f'{N}/{N} samples' in err and 'samples/s' in err and 'ETA' in err and 'dashboard' in err
    # the printed command runs the worst sample again, in this process, to the same figures
    from robust_control_ros.campaigns.replay import main as replay
    command = worst[0]['command'].split()
    assert command[:3] == ['python', '-m', 'robust_control_ros.campaigns.replay']
    label = 'c:lmi_20_pi6/k0_impact_speed_bar'
    row = results['sample'].index(worst[0]['sample'])
    assert replay(command[3:]) == (0 if results['passed'][row] else 1)
    replayed = capsys.readouterr().out
    assert f'{results[label + ":value"][row]:.6g}' in replayed
    # --fail-under: exit 1 only when the pass rate is below it
    rate = passes / N
    again = run_sweep_campaign(_args('barrier', '--campaign', _campaign_file(tmp_path), '--out', out, '--resume',
                                     '--fail-under', min(1.0, rate + 1e-9)))[0]
    assert again == (1 if rate < 1.0 else 0)
    assert run_sweep_campaign(_args('barrier', '--campaign', _campaign_file(tmp_path), '--out', out, '--resume',
                                    '--fail-under', rate))[0] == 0


def test_the_embedded_cluster_serves_the_dashboard_it_prints_on_this_host_only():
    import urllib.request
    from urllib.parse import urlparse
    from robust_control_ros.campaigns.runner import _client, _dashboard
    client, local = _client(1, None)
    try:
        link = _dashboard(client)
        assert urlparse(link).hostname == '127.0.0.1', link
        with urllib.request.urlopen(link, timeout=60) as page:   # /status, served by bokeh
            assert page.status == 200 and b'<html' in page.read(4096).lower()
    finally:
        client.close()
        local.close()


@pytest.fixture(scope='module')
def cluster():
    """A LocalCluster of two worker processes that the resumed campaign reaches by its address."""
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=40) as local:
        yield local.scheduler_address


def test_an_interrupted_campaign_resumes_without_running_a_sample_twice(tmp_path, cluster):
    out = tmp_path / 'out'
    args = _args('barrier', '--campaign', _campaign_file(tmp_path), '--out', out, '--scheduler', cluster)
    status, summary = run_sweep_campaign(args, stop_after_chunks=2)
    first = store.read_results(out)
    assert status == 0 and 2 * CHUNK <= len(first['sample']) < N              # interrupted part-way
    first_parts = {p.name: p.read_bytes() for p in (out / 'results').glob('part-*.parquet')}
    first_token = set(first['token'])
    assert len(first_token) == 1
    args = _args('barrier', '--campaign', _campaign_file(tmp_path), '--out', out, '--scheduler', cluster, '--resume')
    status, summary = run_sweep_campaign(args)
    results = store.read_results(out)
    campaign = load_campaign(out / 'campaign.yaml', check=False)
    _check_rows(results, campaign)
    for name, data in first_parts.items():                                    # finished chunks were not rerun
        assert (out / 'results' / name).read_bytes() == data
    tokens = dict(zip(results['sample'], results['token']))
    done_first = set(first['sample'])
    assert all(tokens[s] in first_token for s in done_first)
    assert all(tokens[s] not in first_token for s in set(range(N)) - done_first)
    assert summary['n'] == N
    # a different campaign in the same --out is refused on --resume
    (tmp_path / 'other').mkdir()
    other = _campaign_file(tmp_path / 'other', n=N + 3)
    assert main(_args('barrier', '--campaign', other, '--out', out, '--resume')) == 2


def _wait_for(path, proc, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.stat().st_size > 0:
            return
        if proc.poll() is not None:
            raise RuntimeError(f'process exited with {proc.returncode}')
        time.sleep(0.2)
    raise TimeoutError(f'{path} did not appear')


def test_a_campaign_sent_to_a_dask_scheduler_and_worker(tmp_path):
    dask = Path(sys.executable).with_name('dask')
    scheduler_file = tmp_path / 'scheduler.json'
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    procs = []
    try:
        procs.append(subprocess.Popen([str(dask), 'scheduler', '--scheduler-file', str(scheduler_file), '--host',
                                       '127.0.0.1', '--port', '0', '--no-dashboard'], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        _wait_for(scheduler_file, procs[0], 120)
        address = yaml.safe_load(scheduler_file.read_text())['address']
        procs.append(subprocess.Popen([str(dask), 'worker', '--scheduler-file', str(scheduler_file), '--nthreads', '1',
                                       '--nworkers', '1', '--no-dashboard', '--host', '127.0.0.1'], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client
        with Client(address, timeout='60s') as client:
            client.wait_for_workers(1, timeout=120)
        out = tmp_path / 'out'
        status, summary = run_sweep_campaign(_args('barrier', '--campaign', _campaign_file(tmp_path, n=6), '--out',
                                                   out, '--scheduler', address))
        results = store.read_results(out)
        _check_rows(results, load_campaign(out / 'campaign.yaml', check=False))
        assert status == 0 and summary['n'] == 6
        assert os.getpid() not in results['worker'] and len(set(results['worker'])) == 1
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()


def test_an_unreachable_scheduler_is_a_configuration_error(tmp_path, capsys):
    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    status = main(_args('barrier', '--campaign', _campaign_file(tmp_path), '--out', tmp_path / 'o', '--scheduler',
                        f'tcp://127.0.0.1:{port}'))
    assert status == 2 and '--scheduler' in capsys.readouterr().err
