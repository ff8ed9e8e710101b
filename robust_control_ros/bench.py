"""``robust-control bench``: the timing and speed figures of docs/performance.md, in one run.

Measured here, on this machine:

* loop timing of :class:`~robust_control_ros.ros.timing.FixedRateLoop` against a plain rclpy
  ``create_timer`` loop at 100 Hz and 1 kHz (each in a fresh process);
* one DDS hop plant -> controller (joint_states stamp to its reception in the controller) and the
  plant's reply time (joint_states out -> command in), from a closed-loop run of the nodes;
* compute time of one controller update and of one plant period (switched driver, 1000 sub-steps);
* a batch (no ROS) 5 s opening on the switched plant, as a real-time factor;
* the scenario runner's recorder at 10,000 messages/s on the events and the plain executor;
* a command flood on the barrier plant;
* PMSM S1, S2, S3-a, S4, S6 at the chapter's 8 kHz and S1 at 1 kHz in composed execution, with the share of the
  period that publishing takes (docs/performance.md, "Composed");
* each node's start-up: its start to its service listed and to the first answered call
  (:mod:`robust_control_ros.ros.startup_bench`);
* the rate each topic holds in each execution mode (:mod:`robust_control_ros.rates_bench`).
"""
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ['compute_times', 'pmsm_compute_times', 'ra_pkm_compute_times', 'visual_servo_frame_cost', 'batch_speed',
           'closed_loop_latency', 'loop_timing', 'recording_throughput', 'command_flood', 'can_cycle_costs',
           'COMPOSED_RUNS', 'startup_times', 'bench_scenario', 'run_for_summary', 'composed_runs', 'GROUPS',
           'run_benchmarks', 'format_results']


def _percentiles_us(samples_ns):
    values = np.asarray(samples_ns, dtype=float) * 1e-3
    return {'mean_us': float(values.mean()), 'p50_us': float(np.percentile(values, 50)),
            'p99_us': float(np.percentile(values, 99)), 'max_us': float(values.max())}


def compute_times(repeats=2000):
    """Compute time of one FL-PD update and one switched-plant period (numba, n_sub = 1000)."""
    from robust_control_ros.barrier.configure import build_plant, controller_parts
    from robust_control_ros.barrier.params import BarrierParams
    from robust_control_ros.scenario import load_scenario

    scenario = load_scenario('barrier_open')
    params = BarrierParams.from_mapping(scenario.sections['params'])
    law, reference, _ = controller_parts(params, scenario.sections, scenario.duration)
    plant = build_plant(params, scenario.sections['plant'])
    plant.step(0.0)  # JIT warm-up
    plant.reset()
    update_ns, step_ns = [], []
    for k in range(repeats):
        t = (k % 500) * params.T
        measurement = plant.measure()
        ref = reference.sample(t)
        start = time.perf_counter_ns()
        command = law.update(t, measurement, ref)
        update_ns.append(time.perf_counter_ns() - start)
        start = time.perf_counter_ns()
        plant.step(command.delta)
        step_ns.append(time.perf_counter_ns() - start)
        if k % 500 == 499:
            plant.reset()
    return {'controller_update': _percentiles_us(update_ns), 'plant_period': _percentiles_us(step_ns)}


def pmsm_compute_times(scenarios=('pmsm_s3a', 'pmsm_s6')):
    """Compute time of one PMSM controller sample (controller + differentiators + observer/estimator).

    Timed inside a closed-loop 8 kHz run of each scenario (scheme A with the torque estimator on S3-a,
    scheme B with the observer in the loop on S6 b), so every branch of the law is exercised.
    """
    from robust_control_ros.pmsm.scenarios import load_pmsm_scenario
    from robust_control_ros.pmsm.simulate import build

    results = {}
    for name in scenarios:
        scenario = load_pmsm_scenario(name)
        case = scenario.cases[-1]
        plant, controller, reference, tau = build(scenario, case)
        samples = []
        for k in range(int(round(2.0 / tau))):
            t = k * tau
            m = plant.measure()
            r = reference(t)
            start = time.perf_counter_ns()
            u = controller.update(t, m.theta, (m.i_d, m.i_q), r)
            samples.append(time.perf_counter_ns() - start)
            plant.step(u, tau)
        results[f'{name}_{case.name}'] = _percentiles_us(samples[100:])
    return results


def ra_pkm_compute_times(modes=('pd', 'pd_af', 'apd', 'ctc', 'ctc_minimal'), repeats=5000):
    """Compute time of one RA-PKM controller update per mode, including a cold configuration estimate.

    Every call starts the Gauss–Newton estimate from x^d (all iterations run): an upper bound of the running
    loop, where the warm start stops after one or two (``robust_control_ros.ra_pkm.timing``).
    """
    from robust_control_ros.ra_pkm.timing import update_callable

    results = {}
    for mode in modes:
        update = update_callable(mode)
        samples = []
        for _ in range(repeats):
            start = time.perf_counter_ns()
            update()
            samples.append(time.perf_counter_ns() - start)
        results[mode] = _percentiles_us(samples)
    return results


def visual_servo_frame_cost():
    """Per-frame cost of blob tracking + exact reconstruction + law (15) on the 750 frames of S1 (image path)."""
    from robust_control_ros.visual_servo.frame_loop import frame_cost
    return frame_cost('visual_servo_s1')


def batch_speed(runs=3):
    """Wall time of a batch 5 s opening (switched plant, n_sub = 1000, same controller objects)."""
    from robust_control_ros.barrier.configure import build_plant, controller_parts
    from robust_control_ros.barrier.params import BarrierParams
    from robust_control_ros.barrier.simulate import simulate_opening
    from robust_control_ros.scenario import load_scenario

    scenario = load_scenario('barrier_open')
    params = BarrierParams.from_mapping(scenario.sections['params'])
    build_plant(params, scenario.sections['plant']).step(0.0)  # JIT warm-up
    walls = []
    for _ in range(runs):
        plant = build_plant(params, scenario.sections['plant'])
        law, reference, _ = controller_parts(params, scenario.sections, scenario.duration)
        start = time.perf_counter()
        log = simulate_opening(plant, law, reference, duration=scenario.duration)
        walls.append(time.perf_counter() - start)
    best = min(walls)
    return {'simulated_s': scenario.duration, 'n_sub': scenario.sections['plant']['n_sub'],
            'wall_s': best, 'realtime_factor': scenario.duration / best,
            't99_s': log.metrics()['t99']}


def closed_loop_latency():
    """Run the barrier_open scenario over DDS; return hop latency and the nodes' loop statistics."""
    from robust_control_ros.ros.bringup import run_scenario
    from robust_control_ros.scenario import load_scenario

    with tempfile.TemporaryDirectory() as tmp:
        summary = run_scenario(load_scenario('barrier_open'), Path(tmp) / 'run', progress=False)
    stats = summary.get('loop_statistics', {})
    controller = next((v for k, v in stats.items() if 'barrier_controller' in k), {})
    plant = next((v for k, v in stats.items() if 'plant_simulator' in k), {})
    pick = ('rate_hz', 'period_error_p99_us', 'period_error_max_us', 'overruns', 'missed_deadlines')
    return {
        'plant_to_controller_latency_p50_us': controller.get('measurement_latency_p50_us'),
        'plant_to_controller_latency_p99_us': controller.get('measurement_latency_p99_us'),
        'plant_reply_time_p50_us': plant.get('reply_latency_p50_us'),
        'plant_reply_time_p99_us': plant.get('reply_latency_p99_us'),
        'plant_loop': {key: plant.get(f'loop.{key}') for key in pick},
        'late_commands': plant.get('late_commands', 0.0),
        'opening_t99_s': summary.get('metrics', {}).get('t99'),
    }


def loop_timing(duration_s):
    """FixedRateLoop vs create_timer at 100 Hz and 1 kHz, each in its own process."""
    from robust_control_ros.ros.loop_bench import measure_loop
    results = {}
    for rate in (100, 1000):
        for kind in ('fixed', 'timer'):
            results[f'{kind}_{rate}hz'] = measure_loop(kind, rate, duration_s)
    return results


def recording_throughput(rate_hz=2500, topics=4, duration_s=5.0):
    """The runner's recorder on each executor: ``topics`` streams at ``rate_hz`` (10,000 messages/s)."""
    from robust_control_ros.ros.recording_bench import measure_recording
    return {kind: measure_recording(kind, rate_hz, duration_s, topics) for kind in ('events', 'single')}


def command_flood(rate_hz=10000.0):
    """The barrier plant's CPU share quiet and under a ``rate_hz`` flood of commands."""
    from robust_control_ros.ros.flood_bench import measure_flood
    return measure_flood(rate_hz)


def can_cycle_costs(cycles=2000, scenario='ra_pkm_s1_can_1khz'):
    """Where the time of a CAN cycle goes with simulated drives, in this process as in a composed loop.

    The bridge and the three simulated CiA 402 drives of ``scenario`` on python-can's virtual bus: ``cycles`` bus
    cycles paced at the SYNC period give the SYNC -> feedback latency; then the drives' own work for one SYNC
    (latch the RPDOs, sample, send the six TPDOs, step the plant) is timed by calling their SYNC handler directly.
    """
    from robust_control_ros.ros.can_loop import CanLoopPlant
    from robust_control_ros.scenario import load_scenario

    values = dict(load_scenario(scenario).node_parameters()['can_bridge'],
                  **{'sim.feedback_timeout': 0.1, 'sim.watchdog_min': 0.5})
    plant = CanLoopPlant(values, lambda key, text: None, 0)
    try:
        period_ns = int(round(plant.period * 1e9))
        deadline = time.monotonic_ns()
        for k in range(cycles):
            deadline += period_ns
            plant.measure(k * period_ns)
            plant.step(plant.safe, k * period_ns)
            delay = deadline - time.monotonic_ns()
            if delay > 0:
                time.sleep(delay * 1e-9)
            else:
                deadline = time.monotonic_ns()
        latency = plant.status()['latency']
        handler = []
        for _ in range(cycles // 4):
            started = time.perf_counter()
            plant.sim._on_sync(0x80, b'', 0.0)
            handler.append((time.perf_counter() - started) * 1e6)
    finally:
        plant.close()
    handler = np.array(handler)
    return {'sync_feedback_p50_us': latency.get('sync_feedback_latency_run_p50_us'),
            'sync_feedback_p99_us': latency.get('sync_feedback_latency_run_p99_us'),
            'drives_sync_work_p50_us': float(np.percentile(handler, 50)),
            'drives_sync_work_p99_us': float(np.percentile(handler, 99)), 'cycles': cycles}


#: The composed runs of docs/performance.md: (scenario, case, whether the duration is the benchmark's); the
#: hardest case of each PMSM scenario at the chapter's 8 kHz, PMSM S1 at its 1 kHz ROS rate, RA-PKM S1 at 1 kHz
#: (also through the CAN bridge and three simulated drives at 1 kHz SYNC, in the loop's process and in a process
#: of their own on udp_multicast) and the barrier's S0 at 100 Hz as their scenarios define them.
COMPOSED_RUNS = (('pmsm_s1_8khz', 'nominal', True), ('pmsm_s2_8khz', '+++', True),
                 ('pmsm_s3a_8khz', 'nominal', True), ('pmsm_s4_8khz', '++++', True),
                 ('pmsm_s6_8khz', 'b_observer_in_loop', True), ('pmsm_s1', 'nominal', True),
                 ('ra_pkm_s1', 'pd', False), ('ra_pkm_s1_can_1khz', 'pd', False),
                 ('ra_pkm_s1_can_1khz_udp', 'pd', False), ('barrier_S0', '', False))


def startup_times():
    """Each node executable's start -> its ``~/get_parameters`` listed -> the first answered call, s."""
    from robust_control_ros.ros.startup_bench import startup_times as measure
    return measure()


def bench_scenario(name, execution, duration_s=None, case=None):
    """Scenario ``name`` as a benchmark runs it: in ``execution``, with its duration set to ``duration_s`` (s; None
    keeps the scenario's) and on ``case`` (its first case when it has no such case)."""
    from robust_control_ros.scenario import load_scenario
    scenario = load_scenario(name, overrides={'duration': float(duration_s)} if duration_s is not None else None)
    scenario = scenario.with_execution(execution)
    return scenario.with_case(case if case in scenario.cases else scenario.cases[0])


def run_for_summary(scenario, out_dir):
    """The summary of the user's ``robust-control run`` of ``scenario`` into ``out_dir``; a run that failed is a
    result too (its summary, or ``{'error': ...}``)."""
    from robust_control_ros.ros.bringup import run_scenario
    try:
        return run_scenario(scenario, out_dir, progress=False)
    except Exception as exc:
        return getattr(exc, 'summary', None) or {'error': str(exc)}


def composed_runs(duration_s, runs=COMPOSED_RUNS):
    """Scenarios in composed execution: verdict, loop figures and the samples in the bag.

    The run is the user's ``robust-control run <scenario> --execution composed``, with the scenario's duration set
    to ``duration_s`` where the entry says so (the PMSM trajectories repeat; the barrier's opening and the
    RA-PKM's triangle have their own length).
    """
    results = {}
    for name, case, stretch in runs:
        scenario = bench_scenario(name, 'composed', duration_s if stretch else None, case)
        case = scenario.case
        with tempfile.TemporaryDirectory() as tmp:
            summary = run_for_summary(scenario, Path(tmp) / 'run')
        realtime = summary.get('realtime', {})
        bus = summary.get('loop_statistics', {}).get('can_bridge: bus')
        results[f'{name}/{case}' if case else name] = {
            'passed': bool(summary.get('passed')), 'error': summary.get('error'),
            'criteria': {c['criterion']: c['value'] for c in summary.get('criteria', [])},
            'samples': (summary.get('samples') or {}).get('samples') if isinstance(summary.get('samples'), dict)
            else summary.get('recording', {}).get('rows'),
            'messages': summary.get('messages', {}).get(f'{scenario.namespace}/controller_state'),
            'missing_in_bag': summary.get('recording', {}).get('missing'),
            **{key: realtime.get(key) for key in ('rate_hz', 'ticks', 'missed_deadlines', 'overruns',
                                                  'realtime_factor', 'wake_p99_us', 'work_p99_us', 'wait_policy',
                                                  'publish_share', 'output_share')},
            **({} if bus is None else {
                'lost_feedback': bus.get('missed_cycles', 0.0) + bus.get('incomplete_cycles', 0.0),
                'missed_cycles': bus.get('missed_cycles', 0.0),
                'sync_feedback_p50_us': bus.get('sync_feedback_latency_run_p50_us'),
                'sync_feedback_p99_us': bus.get('sync_feedback_latency_run_p99_us')})}
    return results


#: The benchmark groups, in the order they run: key -> (what the progress line says, the function, whether it
#: takes the duration).
GROUPS = {
    'loop': ('loop timing ({d:g} s per case)', lambda d: loop_timing(d)),
    'compute': ('compute time', lambda d: compute_times()),
    'pmsm_compute': ('PMSM controller update', lambda d: pmsm_compute_times()),
    'ra_pkm_compute': ('RA-PKM controller update', lambda d: ra_pkm_compute_times()),
    'visual_servo_frame': ('visual-servo frame (track + reconstruct + control)', lambda d: visual_servo_frame_cost()),
    'batch': ('batch simulation', lambda d: batch_speed()),
    'closed_loop': ('closed loop over DDS (barrier_open)', lambda d: closed_loop_latency()),
    'recording': ('recorder throughput (10,000 messages/s)', lambda d: recording_throughput()),
    'flood': ('plant under a command flood (10,000 messages/s)', lambda d: command_flood()),
    'can_cycle': ('CAN cycle with simulated drives (ra_pkm_s1_can_1khz, in process)', lambda d: can_cycle_costs()),
    'composed': ('composed execution (PMSM at 8 kHz, {d:g} s each; RA-PKM S1, also over CAN; barrier S0)',
                 lambda d: composed_runs(d)),
    'startup': ('node start-up (start -> first answered service call)', lambda d: startup_times()),
    'topic_rates': ('topic rates per execution mode (PMSM {d:g} s; barrier S0, RA-PKM S1 and over CAN, '
                    'visual servo S1 at their length)', lambda d: _topic_rates(d)),
}


def run_benchmarks(duration_s=10.0, as_json=False, only=None):
    """Run every benchmark (or the groups named in ``only``, keys of :data:`GROUPS`); print a table (or one JSON
    object with ``as_json``)."""
    unknown = sorted(set(only or ()) - set(GROUPS))
    if unknown:
        from robust_control_ros.errors import ConfigError
        raise ConfigError('--only', f'unknown benchmark group {unknown[0]!r} (groups: {", ".join(GROUPS)})')
    results = {'machine': _machine()}
    for key, (text, function) in GROUPS.items():
        if only and key not in only:
            continue
        print(f'[bench] {text.format(d=duration_s)} ...', file=sys.stderr, flush=True)
        results[key] = function(duration_s)
    if as_json:
        print(json.dumps(results, indent=2))
    else:
        print(format_results(results))
    return 0


def format_results(results):
    """A human-readable table of :func:`run_benchmarks` results."""
    lines = []
    if 'loop' in results:
        lines.append('loop timing            rate [Hz]  p99 err [us]  max err [us]  missed  cpu [%]')
        for name, r in results['loop'].items():
            lines.append(f'  {name:<20} {r["rate_hz"]:9.1f} {r["period_error_p99_us"]:13.1f} '
                         f'{r["period_error_max_us"]:13.1f} {int(r["missed_deadlines"]):7d} '
                         f'{r.get("cpu_percent", 0):8.1f}')
    c = results.get('compute')
    if c:
        lines.append(f'controller update      mean {c["controller_update"]["mean_us"]:.1f} us, '
                     f'p99 {c["controller_update"]["p99_us"]:.1f} us')
        lines.append(f'plant period (1000 sub-steps) mean {c["plant_period"]["mean_us"]:.1f} us, '
                     f'p99 {c["plant_period"]["p99_us"]:.1f} us')
    for name, r in results.get('pmsm_compute', {}).items():
        lines.append(f'PMSM update {name:<22} mean {r["mean_us"]:.1f} us, p99 {r["p99_us"]:.1f} us')
    for name, r in results.get('ra_pkm_compute', {}).items():
        lines.append(f'RA-PKM update {name:<20} mean {r["mean_us"]:.1f} us, p50 {r["p50_us"]:.1f} us, '
                     f'p99 {r["p99_us"]:.1f} us')
    v = results.get('visual_servo_frame')
    if v:
        lines.append(f'visual-servo frame     mean {v["mean_us"] / 1e3:.2f} ms, p99 {v["p99_us"] / 1e3:.2f} ms, '
                     f'max {v["max_us"] / 1e3:.2f} ms ({v["frames"]} frames)')
    b = results.get('batch')
    if b:
        lines.append(f'batch 5 s opening      {b["wall_s"] * 1e3:.1f} ms wall = {b["realtime_factor"]:.0f}x real time')
    cl = results.get('closed_loop')
    if cl:
        lines.append(f'plant -> controller    p50 {_fmt(cl["plant_to_controller_latency_p50_us"])} us, '
                     f'p99 {_fmt(cl["plant_to_controller_latency_p99_us"])} us; plant reply p50 '
                     f'{_fmt(cl["plant_reply_time_p50_us"])} us, p99 {_fmt(cl["plant_reply_time_p99_us"])} us')
    for kind, r in results.get('recording', {}).items():
        lines.append(f'recorder ({kind:<6})      {r["recorded"]} of {r["offered"]} messages at '
                     f'{r["offered_per_s"]:.0f}/s, {r["cpu_us_per_message"]:.0f} us CPU each')
    f = results.get('flood')
    if f:
        lines.append(f'command flood          plant CPU {f["plant_cpu_quiet_percent"]:.1f} % quiet, '
                     f'{f["plant_cpu_flooded_percent"]:.1f} % under {f["reached_hz"]:.0f} messages/s '
                     f'({f["cpu_us_per_message"]:.0f} us each)')
    cc = results.get('can_cycle')
    if cc:
        lines.append(f'CAN cycle (simulated)  SYNC -> feedback p50 {_fmt(cc["sync_feedback_p50_us"])} us, p99 '
                     f'{_fmt(cc["sync_feedback_p99_us"])} us; the drives\' own work per SYNC p50 '
                     f'{_fmt(cc["drives_sync_work_p50_us"])} us, p99 {_fmt(cc["drives_sync_work_p99_us"])} us')
    composed = results.get('composed')
    if composed:
        lines.append('composed execution     verdict  ticks   missed  rtf      wake p99  work p99  samples  '
                     'publish  output')
        for name, r in composed.items():
            missed = r['missed_deadlines']
            share = f'{100.0 * missed / max(r["ticks"], 1):.2f} %' if missed is not None and r['ticks'] else '—'
            lines.append(f'  {name:<30} {"PASS" if r["passed"] else "FAIL"} {_fmt(r["ticks"]):>7} '
                         f'{share:>8} {_fmt3(r["realtime_factor"])} {_fmt(r["wake_p99_us"]):>6} us '
                         f'{_fmt(r["work_p99_us"]):>6} us {_fmt(r["samples"]):>7}  {_percent(r.get("publish_share"))} '
                         f'{_percent(r.get("output_share"))}')
            if 'lost_feedback' in r:
                lines.append(f'    CAN: lost feedback {_fmt(r["lost_feedback"])} (missed cycles '
                             f'{_fmt(r.get("missed_cycles"))}), SYNC -> feedback p50 '
                             f'{_fmt(r.get("sync_feedback_p50_us"))} us, p99 {_fmt(r["sync_feedback_p99_us"])} us')
    if 'topic_rates' in results:
        from robust_control_ros.rates_bench import format_topic_rates
        lines.append("topic rates (steady: the middle 90 % of each topic's messages)")
        lines.append(format_topic_rates(results['topic_rates']))
    if 'startup' in results:
        from robust_control_ros.ros.startup_bench import format_startup
        lines.append(format_startup(results['startup']))
    return '\n'.join(lines)


def _topic_rates(duration_s):
    from robust_control_ros.rates_bench import topic_rates
    return topic_rates(duration_s)


def _percent(share):
    """A share of the period as a percentage, 6 characters."""
    return '     —' if share is None else f'{100.0 * share:5.1f}%'


def _fmt3(value):
    return '—' if value is None else f'{value:.4f}'


def _fmt(value):
    return '—' if value is None else f'{value:.0f}'


def _machine():
    import os
    import platform
    return {'python': platform.python_version(), 'cpus': os.cpu_count(), 'platform': platform.platform()}
