"""The benchmark functions run and report consistent figures (no timing is asserted: timing is the benchmark's
output, docs/performance.md)."""
from robust_control_ros.can.bench import capacity, run_rate, sync_rate_benchmark
from robust_control_ros.can.faults import FAULT_KINDS


def test_run_rate_counts_every_cycle_and_reports_latency():
    r = run_rate(200, seconds=0.05, warmup=5)
    assert r['rate_hz'] == 200 and r['cycles'] == 10
    assert 0 <= r['missed'] <= r['cycles']
    assert set(r['faults']) <= set(FAULT_KINDS)
    assert r['latency']['p50_us'] is not None and r['latency']['p50_us'] <= r['latency']['max_us']
    assert 0.0 <= r['cpu_bridge_percent'] <= r['cpu_process_percent'] + 1.0


def test_capacity_reports_cycles_per_second_and_cpu_per_cycle():
    c = capacity(cycles=50)
    assert c['cycles'] == 50 and c['cycles_per_s'] > 0.0
    assert 0.0 < c['bridge_cpu_us_per_cycle'] <= c['process_cpu_us_per_cycle'] + 1.0


def test_highest_sustained_rate_is_one_of_the_clean_rates():
    b = sync_rate_benchmark(rates=(100,), seconds=0.05, capacity_cycles=20)
    clean = [r['rate_hz'] for r in b['results'] if r['missed'] == 0 and not r['faults']]
    assert b['highest_sustained_hz'] == (max(clean) if clean else None)
    assert b['drives'] == 3 and 'capacity' in b
