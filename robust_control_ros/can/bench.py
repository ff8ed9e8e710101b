"""SYNC-rate benchmark of the CAN bridge: three simulated CiA 402 drives on the virtual bus (docs/performance.md).

For each SYNC rate the bridge runs ``seconds`` of cycles paced by the wall clock (sleep to each period's
deadline, no busy wait), with a PD command computed from each feedback, and counts

* **missed cycles**: a cycle whose TPDOs were not all in before the next SYNC was due, or that ended after
  it (overrun);
* **SYNC → feedback latency**: SYNC sent to the last TPDO of that SYNC processed (p50 / p99 / max);
* **SYNC lateness**: how late each SYNC left against its deadline (the loop's jitter);
* **CPU**: of the whole process (bridge *and* the simulated drives, which share the interpreter and its lock)
  and of the bridge's thread alone, in % of one core;
* **capacity**: cycles run back to back, without pacing: cycles per second and CPU µs per cycle, the figures
  that do not depend on how the operating system schedules a sleeping process on a busy machine.

The highest rate without a missed cycle is the figure of docs/performance.md.  On the virtual bus there is no
bit timing: a real 1 Mbit/s bus carries three drives with this PDO layout up to 1.17 kHz without stuff bits and
0.97 kHz with the worst-case number of them (85 % and 103 % load at 1 kHz,
:func:`robust_control_ros.can.config.bus_load`).  On hardware the drives answer in their own time; here their
simulation runs in the same Python process as the bridge, and python-can's virtual interface deep-copies every
frame for every receiver (~20 µs a frame on the development machine), so the latency and the process CPU are
upper bounds of the bridge's own.

Run: ``python -m robust_control_ros.can.bench [--seconds 2] [--rates 250 500 1000 2000]``.
"""
import argparse
import json
import sys
import time

import numpy as np

__all__ = ['DEFAULT_RATES', 'run_rate', 'capacity', 'sync_rate_benchmark', 'main']

DEFAULT_RATES = (250, 500, 1000, 2000, 4000)


def _stats_us(values):
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float) * 1e6
    if v.size == 0:
        return {'p50_us': None, 'p99_us': None, 'max_us': None}
    return {'p50_us': round(float(np.percentile(v, 50)), 1), 'p99_us': round(float(np.percentile(v, 99)), 1),
            'max_us': round(float(v.max()), 1)}


def _rig(period, feedback_timeout, channel):
    from robust_control_ros.can.bridge import CanBridge
    from robust_control_ros.can.config import load_bus_config
    from robust_control_ros.can.sim_drive import RigidJoints, SimulatedDrives

    # no bit-timing check on the virtual bus: the master settings are replaced without the bus-load check
    config = load_bus_config('ra_pkm_drives').with_channel(channel).with_master(
        period=round(period * 1e6) * 1e-6, feedback_timeout=feedback_timeout, max_missed_cycles=10000)
    sim = SimulatedDrives(config, plant=RigidJoints(1e-3, n=3))
    return sim, CanBridge(config)


_REF = np.array([0.1, -0.1, 0.05])


def _command(fb):
    return np.clip(2.5 * (_REF - fb.positions) - 0.09 * fb.velocities, -1.0, 1.0)


def run_rate(rate, seconds=2.0, channel=None, warmup=100):
    """Benchmark one SYNC rate (Hz) paced by the wall clock; returns the figures of the module docstring."""
    period = 1.0 / rate
    sim, bridge = _rig(period, 0.9 * period, channel or f'bench_{rate}_{time.monotonic_ns()}')
    n = int(round(seconds * rate))
    latency, lateness, missed = [], [], 0
    try:
        bridge.configure()
        bridge.activate()
        fb = bridge.cycle([0.0, 0.0, 0.0])
        for _ in range(warmup):
            fb = bridge.cycle(_command(fb))
        cpu0, thread0, wall0 = time.process_time(), time.thread_time(), time.perf_counter()
        start = wall0 + period
        for k in range(n):
            deadline = start + k * period
            pause = deadline - time.perf_counter()
            if pause > 0.0:
                time.sleep(pause)
            lateness.append(time.perf_counter() - deadline)
            fb = bridge.cycle(_command(fb))
            done = time.perf_counter()
            latency.append(fb.latency)
            if not fb.complete or done > deadline + period:
                missed += 1
        wall = time.perf_counter() - wall0
        cpu, thread = time.process_time() - cpu0, time.thread_time() - thread0
        faults = [s.fault.kind for s in fb.devices if s.fault is not None]
    finally:
        bridge.shutdown()
        sim.stop()
    return {'rate_hz': rate, 'cycles': n, 'missed': missed, 'missed_percent': round(100.0 * missed / n, 2),
            'faults': faults, 'latency': _stats_us(latency), 'sync_lateness': _stats_us(lateness),
            'cpu_process_percent': round(100.0 * cpu / wall, 1), 'cpu_bridge_percent': round(100.0 * thread / wall, 1)}


def capacity(cycles=3000, channel=None):
    """Cycles run back to back (no pacing): the cycle rate the bridge and the simulated drives reach together
    on this machine, and the CPU time of one cycle (bridge thread; whole process)."""
    sim, bridge = _rig(0.001, 0.5, channel or f'bench_capacity_{time.monotonic_ns()}')
    latency = []
    try:
        bridge.configure()
        bridge.activate()
        fb = bridge.cycle([0.0, 0.0, 0.0])
        cpu0, thread0, wall0 = time.process_time(), time.thread_time(), time.perf_counter()
        for _ in range(cycles):
            fb = bridge.cycle(_command(fb))
            latency.append(fb.latency)
        wall = time.perf_counter() - wall0
        cpu, thread = time.process_time() - cpu0, time.thread_time() - thread0
    finally:
        bridge.shutdown()
        sim.stop()
    return {'cycles': cycles, 'cycles_per_s': round(cycles / wall, 1), 'latency': _stats_us(latency),
            'bridge_cpu_us_per_cycle': round(1e6 * thread / cycles, 1),
            'process_cpu_us_per_cycle': round(1e6 * cpu / cycles, 1)}


def sync_rate_benchmark(rates=DEFAULT_RATES, seconds=2.0, switch_interval=None, capacity_cycles=3000):
    """:func:`run_rate` for each rate and :func:`capacity`; ``highest_sustained_hz`` is the highest rate with
    no missed cycle (None if every rate missed some).

    ``switch_interval`` (s) sets the interpreter's thread switch interval for the run (default 5 ms): the
    bridge and the simulated drives hand the interpreter lock to each other twice per cycle.
    """
    previous = sys.getswitchinterval()
    if switch_interval is not None:
        sys.setswitchinterval(switch_interval)
    try:
        results = [run_rate(r, seconds) for r in rates]
        back_to_back = capacity(capacity_cycles)
        interval = sys.getswitchinterval()
    finally:
        sys.setswitchinterval(previous)
    clean = [r['rate_hz'] for r in results if r['missed'] == 0 and not r['faults']]
    return {'drives': 3, 'seconds_per_rate': seconds, 'python': sys.version.split()[0],
            'switch_interval_s': interval, 'load_average': _load_average(), 'results': results,
            'capacity': back_to_back,
            'highest_sustained_hz': max(clean) if clean else None}


def _load_average():
    try:
        import os
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=2.0, help='run time per rate, s')
    parser.add_argument('--rates', type=int, nargs='+', default=list(DEFAULT_RATES), help='SYNC rates, Hz')
    parser.add_argument('--switch-interval', type=float, default=None, help='interpreter switch interval, s')
    args = parser.parse_args(argv)
    print(json.dumps(sync_rate_benchmark(args.rates, args.seconds, args.switch_interval), indent=2))


if __name__ == '__main__':
    main()
