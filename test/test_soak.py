"""Soak measurements (robust_control_ros.soak): RSS sampling, windowed loop statistics, growth and drift verdict."""
import argparse
import json
import math
import subprocess
import sys
import time
from array import array

import numpy as np
import pytest

from robust_control_ros import soak
from robust_control_ros.soak import (LoopWindows, ProcessSampler, format_table, least_squares_slope, soak_report,
                                     warmup_seconds, write_report)


class FakeSampler:
    """RSS series as ProcessSampler holds them, made up: ``{name: (times_s, rss_bytes)}``."""

    def __init__(self, series):
        self.series = {name: (array('d', t), array('d', v)) for name, (t, v) in series.items()}
        self.pids = {name: 1000 + i for i, name in enumerate(series)}
        self.exited = dict.fromkeys(series, False)

    def names(self):
        return list(self.series)


def _rss(times, base_mb, slope_mb_per_h, jump_mb=0.0, jump_until_s=0.0, seed=0):
    """Bytes: a start-up jump before ``jump_until_s``, then growth at ``slope_mb_per_h`` with page-size noise."""
    rng = np.random.default_rng(seed)
    t = np.asarray(times, dtype=float)
    mb = base_mb + np.where(t < jump_until_s, jump_mb * t / max(jump_until_s, 1e-9), jump_mb)
    mb = mb + slope_mb_per_h * t / 3600.0 + rng.integers(0, 3, t.size) * 4096 / 1e6
    return list(mb * 1e6)


def test_least_squares_slope_of_a_line_and_of_too_few_points():
    t = np.linspace(0.0, 10.0, 11)
    assert least_squares_slope(t, 3.0 * t - 2.0) == pytest.approx(3.0)
    assert least_squares_slope([1.0], [2.0]) is None
    assert least_squares_slope([1.0, 1.0], [2.0, 3.0]) is None


def test_warmup_is_a_tenth_at_least_two_minutes_at_most_half():
    assert warmup_seconds(3600.0) == pytest.approx(360.0)
    assert warmup_seconds(600.0) == pytest.approx(soak.WARMUP_MIN_S)
    assert warmup_seconds(20.0) == pytest.approx(10.0)
    assert warmup_seconds(600.0, 30.0) == pytest.approx(30.0)


def test_rss_growth_is_fitted_after_the_warm_up_only():
    times = list(np.arange(0.0, 3600.0, 10.0))
    steady = _rss(times, 150.0, 0.2, jump_mb=80.0, jump_until_s=300.0, seed=1)
    leaking = _rss(times, 40.0, 5.0, jump_mb=80.0, jump_until_s=300.0, seed=2)
    report = soak_report(FakeSampler({'runner': (times, steady), 'plant': (times, leaking)}), LoopWindows(60.0),
                         duration_s=3600.0)
    assert report['warmup_s'] == pytest.approx(360.0)
    growth = {name: p['growth_mb_per_h'] for name, p in report['processes'].items()}
    assert growth['runner'] == pytest.approx(0.2, abs=0.05)       # the start-up jump is not taken for growth
    assert growth['plant'] == pytest.approx(5.0, abs=0.05)
    assert report['missed'] == ['rss growth of plant']
    assert not report['passed']


def test_a_soak_without_fitted_rss_does_not_pass():
    report = soak_report(FakeSampler({'runner': ([0.0, 1.0], [1e8, 1e8])}), LoopWindows(60.0), duration_s=2.0)
    assert report['processes']['runner']['growth_mb_per_h'] is None
    assert not report['passed'] and report['not_judged']


def _feed(windows, minutes, lateness_us, missed_per_min, status='plant_simulator: plant'):
    """Reports once a second: ``lateness_us(t)`` as the window's p99, the missed deadlines counted up."""
    missed = 0.0
    for second in range(int(minutes * 60)):
        t = float(second)
        missed += missed_per_min(t) / 60.0
        windows.add(t, status, {'loop.lateness_p99_us': f'{lateness_us(t):.6g}',
                                'loop.missed_deadlines': str(math.floor(missed)), 'loop.wait_policy': 'sleep',
                                'fault.rejected_command': '0', 'unrelated': '7'})


def test_windows_hold_counter_increases_per_minute_and_gauge_levels():
    windows = LoopWindows(60.0)
    _feed(windows, 5, lambda t: 40.0 + (10.0 if int(t) % 2 else 0.0), lambda t: 6.0)
    series = windows.series('plant_simulator: plant')
    assert set(series) == {'loop.lateness_p99_us', 'loop.missed_deadlines', 'fault.rejected_command'}
    assert series['loop.lateness_p99_us']['value'] == pytest.approx([45.0] * 5)
    assert series['loop.lateness_p99_us']['max'] == pytest.approx([50.0] * 5)
    # 6 per minute, counted from the first report of the first window: 5 in it, 6 in each after
    assert series['loop.missed_deadlines']['value'][1:] == pytest.approx([6.0] * 4, abs=1.0)
    assert series['loop.missed_deadlines']['t_s'] == pytest.approx([30.0, 90.0, 150.0, 210.0, 270.0])
    # a soak that ended 20 s into its last window: that part of a window is left out
    assert windows.series('plant_simulator: plant', until_s=260.0)['loop.missed_deadlines']['t_s'] == \
        pytest.approx([30.0, 90.0, 150.0, 210.0])


def test_rising_lateness_is_a_drift_and_flat_lateness_is_not():
    times = list(np.arange(0.0, 1200.0, 5.0))
    flat_rss = _rss(times, 100.0, 0.0)
    rising, flat = LoopWindows(60.0), LoopWindows(60.0)
    _feed(rising, 20, lambda t: 200.0 + 2.0 * t, lambda t: 1.0)     # +2400 us over the soak
    _feed(flat, 20, lambda t: 200.0 + 20.0 * math.sin(t / 30.0), lambda t: 1.0)
    judged = {}
    for name, windows in (('rising', rising), ('flat', flat)):
        report = soak_report(FakeSampler({'runner': (times, flat_rss)}), windows, duration_s=1200.0)
        judged[name] = report
        drift = report['loop']['plant_simulator: plant']['statistics']['loop.lateness_p99_us']['drift']
        assert drift['windows'] == 18                       # 20 one-minute windows, the 2-min warm-up left out
    lateness = 'drift of plant_simulator: plant loop.lateness_p99_us'
    assert judged['rising']['missed'] == [lateness]
    assert not judged['rising']['passed']
    assert judged['flat']['missed'] == [] and judged['flat']['passed']
    change = next(g for g in judged['rising']['goals'] if g['name'] == lateness)['value']
    assert change == pytest.approx(2.0 * 17 * 60.0, rel=0.05)   # slope x span of the judged window centres


def test_missed_deadlines_rising_per_minute_are_a_drift():
    times = list(np.arange(0.0, 1200.0, 5.0))
    windows = LoopWindows(60.0)
    _feed(windows, 20, lambda t: 50.0, lambda t: t / 60.0)        # 0, 1, 2, ... missed per minute
    report = soak_report(FakeSampler({'runner': (times, _rss(times, 100.0, 0.0))}), windows, duration_s=1200.0)
    assert report['missed'] == ['drift of plant_simulator: plant loop.missed_deadlines']


def test_report_files_hold_the_verdict(tmp_path):
    times = list(np.arange(0.0, 600.0, 5.0))
    windows = LoopWindows(60.0)
    _feed(windows, 10, lambda t: 30.0, lambda t: 0.0)
    report = soak_report(FakeSampler({'soak_runner': (times, _rss(times, 140.0, 0.1)),
                                      'plant_simulator': (times, _rss(times, 200.0, 0.0, seed=3))}),
                         windows, duration_s=600.0, meta={'scenario': 'barrier_open', 'execution': 'separate',
                                                          'experiments': 100, 'completed': 99})
    paths = write_report(report, tmp_path)
    assert sorted(p.split('/')[-1] for p in paths) == sorted(soak.SOAK_OUTPUTS)
    back = json.loads((tmp_path / 'soak.json').read_text())
    assert back['passed'] is True and back['experiments'] == 100
    assert set(back['processes']) == {'soak_runner', 'plant_simulator'}
    table = (tmp_path / 'soak.txt').read_text()
    assert 'plant_simulator' in table and 'verdict: PASS' in table
    assert (tmp_path / 'rss.png').stat().st_size > 1000 and (tmp_path / 'loop.png').stat().st_size > 1000
    assert format_table(report) + '\n' == table


GROWING_CHILD = '''
import subprocess, sys, time
helper = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
blocks = []
print('ready', flush=True)
for _ in range(30):
    blocks.append(bytearray(2_000_000))      # 2 MB, touched: resident
    time.sleep(0.1)
time.sleep(60)
'''


@pytest.mark.slow
def test_sampler_measures_a_growing_child_and_finds_its_children():
    child = subprocess.Popen([sys.executable, '-c', GROWING_CHILD], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == 'ready'
        import os
        sampler = ProcessSampler({'runner': os.getpid(), 'grower': child.pid})   # the grower is the runner's child
        start = time.monotonic()
        while time.monotonic() - start < 60.0:
            sampler.sample(time.monotonic() - start)
            times, rss = sampler.series['grower']
            if len(rss) >= 2 and rss[-1] - rss[0] >= 50e6 and len(sampler.names()) > 1:
                break
            time.sleep(0.05)
        times, rss = sampler.series['grower']
        assert rss[-1] - rss[0] >= 50e6           # 30 blocks of 2 MB, most of them after the first sample
        assert least_squares_slope(times, rss) > 0.0
        helpers = [name for name in sampler.names() if name.startswith('grower/')]
        assert len(helpers) == 1 and sampler.series[helpers[0]][1][-1] > 0
        assert sampler.pids[helpers[0]] not in [pid for name, pid in sampler.pids.items() if name.startswith('runner/')]
        child.kill()
        child.wait()
        n = len(sampler.series['grower'][0])
        sampler.sample(time.monotonic() - start)
        assert sampler.exited['grower'] and len(sampler.series['grower'][0]) == n
    finally:
        for process in [child]:
            if process.poll() is None:
                process.kill()
                process.wait()
        import psutil
        for p in psutil.Process().children(recursive=True):
            p.kill()


def _args(tmp_path, **changes):
    from robust_control_ros.soak_command import add_soak_parser
    parser = argparse.ArgumentParser(prog='robust-control')
    add_soak_parser(parser.add_subparsers(dest='command', required=True))
    argv = ['soak', 'barrier_open', '--minutes', '1', '--out', str(tmp_path / 'out')]
    for key, value in changes.items():
        argv += [f'--{key.replace("_", "-")}', str(value)]
    return parser.parse_args(argv)


@pytest.mark.parametrize('option, value', [('minutes', '0'), ('minutes', 'nan'), ('sample_every', '-1'),
                                           ('window', '0'), ('warmup', '60')])
def test_bad_options_exit_2_naming_the_option(tmp_path, capsys, option, value):
    from robust_control_ros.soak_command import EXIT_BAD_INPUT, main
    assert main(_args(tmp_path, **{option: value})) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f'--{option.replace("_", "-")}' in err[0]
    assert not (tmp_path / 'out').exists()


def test_an_output_directory_in_use_is_refused_and_left_alone(tmp_path, capsys):
    from robust_control_ros.soak_command import EXIT_BAD_INPUT, main
    (tmp_path / 'out').mkdir()
    (tmp_path / 'out' / 'notes.txt').write_text('mine')
    assert main(_args(tmp_path)) == EXIT_BAD_INPUT
    assert '--out' in capsys.readouterr().err
    assert (tmp_path / 'out' / 'notes.txt').read_text() == 'mine'


def test_an_unknown_scenario_exits_2(tmp_path, capsys):
    from robust_control_ros.soak_command import EXIT_BAD_INPUT, add_soak_parser, main
    parser = argparse.ArgumentParser(prog='robust-control')
    add_soak_parser(parser.add_subparsers(dest='command', required=True))
    args = parser.parse_args(['soak', 'no_such_scenario', '--minutes', '1', '--out', str(tmp_path / 'out')])
    assert main(args) == EXIT_BAD_INPUT
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_multiprocessing_child_is_named_spawned():
    import multiprocessing
    import os
    worker = multiprocessing.get_context('spawn').Process(target=time.sleep, args=(30.0,))
    worker.start()
    try:
        sampler = ProcessSampler({'host': os.getpid()})
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and worker.pid not in sampler.pids.values():
            sampler.sample(0.0)
            time.sleep(0.1)
        names = {pid: name for name, pid in sampler.pids.items()}
        assert names[worker.pid].startswith('host/spawned')
    finally:
        worker.kill()
        worker.join()


def test_an_hour_of_reports_of_three_nodes_is_held_in_little_memory():
    import tracemalloc
    windows = LoopWindows(60.0)
    keys = [*soak.GAUGE_KEYS, *soak.COUNTER_KEYS, 'measurement_latency_p99_us', 'fault.rejected_command',
            'joint_states.trips', 'loop.wait_policy', 'loop.cpu']
    report = {key: '12.5' for key in keys}
    statuses = ['plant_simulator: plant', 'barrier_controller: controller', 'control_loop: loop']
    tracemalloc.start()
    try:
        for second in range(600):                  # warm the dicts: ten minutes first
            for status in statuses:
                windows.add(float(second), status, report)
        before, _ = tracemalloc.get_traced_memory()
        for second in range(600, 3600 + 600):
            for status in statuses:
                windows.add(float(second), status, report)
        after, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    per_hour_mb = (after - before) / 1e6
    assert per_hour_mb < 0.25 * soak.RSS_GOAL_MB_PER_H      # the soak's bookkeeping is not what it measures
    assert len(windows.series(statuses[0])['loop.ticks']['t_s']) == 70
