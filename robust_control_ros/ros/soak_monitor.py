"""The ROS side of ``robust-control soak``: keep a scenario's nodes up, repeat its experiment, listen, sample.

The nodes are started as a run starts them (:mod:`robust_control_ros.ros.bringup`: a process per node, or one
``control_loop`` process in composed execution, each with its params file and log).  Instead of ending after one
experiment, the soak calls the runspec's ``START_SERVICES`` again each time an experiment has ended (for the
barrier: ``barrier_controller/open`` after each opening; for the PMSM, RA-PKM and visual servo the plant's
``reset`` and the controller's ``start``), until the soak's minutes are over or Ctrl-C.

An experiment has ended when the plant time has advanced by the scenario's ``duration`` (plus two periods) since
its start requests were answered and, for a runspec with a ``START_SIGNAL``, its signal (the barrier controller's
``active``) is off again.

The soak's node ``soak_monitor`` folds every ``/diagnostics`` report into windows
(:class:`robust_control_ros.soak.LoopWindows`) and samples the RSS of itself and of every node process
(:class:`robust_control_ros.soak.ProcessSampler`) every ``sample_every_s``.  It keeps only the last plant time and
the signal's state of the topics it follows, so its memory stays flat; no bag is recorded unless asked for
(``bag=True``: every topic into ``out_dir/bag``, written to disk as it arrives and never read back).
"""
import contextlib
import os
import sys
import threading
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.logging import LoggingSeverity
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.errors import ConfigError
from robust_control_ros.records import SAMPLES_LABEL
from robust_control_ros.ros import bringup
from robust_control_ros.ros.composed import OffTheLoopCpu
from robust_control_ros.ros.executors import make_executor
from robust_control_ros.ros.qos import ROWS_QOS
from robust_control_ros.soak import LoopWindows, ProcessSampler, soak_report, write_report

__all__ = ['SoakOptions', 'run_soak', 'check_soak_output', 'RUNNER_NAME']

#: The name of the soak's own process in the report.
RUNNER_NAME = 'soak_runner'
#: Seconds a start request may take to be answered before it counts as refused.
ANSWER_TIMEOUT_S = 10.0
#: Seconds between two tries after a refused start request, and the refusals in a row that end the soak.
RETRY_S = 1.0
MAX_REFUSALS = 10
#: Seconds of plant time an experiment may overrun its duration while its start signal is still on before it is
#: started again anyway (the controller then refuses or restarts it, and says so).
SIGNAL_GRACE_S = 5.0
#: Seconds between two progress lines.
PROGRESS_EVERY_S = 30.0


class SoakOptions:
    """What a soak does besides the scenario.

    Parameters
    ----------
    minutes : float
        Length of the soak from the nodes being ready, min (> 0).
    sample_every_s : float
        RSS sampling period, s (> 0; default 5).
    window_s : float, optional
        Window of the loop statistics, s (default: 60, or a tenth of a soak shorter than 10 min).
    warmup_s : float, optional
        Warm-up excluded from the fits, s (default :func:`robust_control_ros.soak.warmup_seconds`).
    bag : bool
        Record every topic into ``out_dir/bag``.
    """

    def __init__(self, minutes, sample_every_s=5.0, window_s=None, warmup_s=None, bag=False):
        self.minutes = float(minutes)
        self.sample_every_s = float(sample_every_s)
        self.window_s = float(window_s) if window_s is not None else min(60.0, max(self.minutes * 6.0, 1.0))
        self.warmup_s = None if warmup_s is None else float(warmup_s)
        self.bag = bool(bag)


def check_soak_output(out_dir):
    """``out_dir`` as a Path, created; ConfigError naming ``--out`` if it is a file or a directory that is not
    empty (a soak writes only into a directory of its own, and never removes anything)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError('--out', f'{out_dir} exists and is not a directory')
    if out_dir.is_dir() and any(out_dir.iterdir()):
        raise ConfigError('--out', f'{out_dir} is not empty; a soak writes into a new or empty directory')
    out_dir.mkdir(parents=True, exist_ok=True)
    return out_dir


def _label_column(msg, label):
    """``(column, width, labels)`` of ``label`` in a (batched) labelled Float64MultiArray (column None: absent)."""
    dims = msg.layout.dim
    if len(dims) >= 2 and dims[0].label == SAMPLES_LABEL:
        text, width = dims[1].label, int(dims[1].size) or 1
    else:
        text, width = (dims[0].label if dims else ''), len(msg.data) or 1
    labels = text.split(',') if text else []
    return (labels.index(label) if label in labels else None), width


class _Experiments:
    """The repeated experiment: its start requests, the plant time since them, and its signal."""

    def __init__(self, node, scenario, spec):
        ns = scenario.namespace
        self.duration = scenario.duration + 2.0 * spec.period(scenario)
        plant = scenario.plant_node + '/'
        self.clients = [node.create_client(Trigger, f'{ns}/{name.replace("plant_simulator/", plant)}')
                        for name in spec.START_SERVICES]
        self.started = 0
        self.completed = 0
        self.refusals = 0
        self.refusals_in_a_row = 0
        self.last_refusal = ''
        self.plant_rows = 0
        self._t_last = None
        self._t_start = None
        self._pending = None        # index of the next start request; None while an experiment runs
        self._future = None
        self._answer_by = 0.0
        self._retry_at = 0.0
        self._signal_on = False
        self._signal_seen = False
        signal = getattr(spec, 'START_SIGNAL', None)
        self._signal_label = signal[1] if signal else None
        node.create_subscription(Float64MultiArray, f'{ns}/plant_state', self._on_plant, ROWS_QOS)
        if signal is not None:
            node.create_subscription(Float64MultiArray, f'{ns}/{signal[0]}', self._on_signal, ROWS_QOS)

    def _on_plant(self, msg):
        column, width = _label_column(msg, 't')
        column = 1 if column is None else column
        if len(msg.data) <= column:
            return
        self.plant_rows += max(len(msg.data) // width, 1)
        t = float(msg.data[len(msg.data) - width + column]) if width <= len(msg.data) else float(msg.data[column])
        if self._pending is None and (self._t_start is None or (self._t_last is not None and t < self._t_last)):
            self._t_start = t          # the first row after the start requests, or the plant's reset
        self._t_last = t

    def _on_signal(self, msg):
        column, width = _label_column(msg, self._signal_label)
        if column is None:
            return
        values = msg.data[column::width]
        if len(values):
            self._signal_on = float(values[-1]) > 0.5
            if self._pending is None and any(float(v) > 0.5 for v in values):
                self._signal_seen = True

    def ready(self):
        return all(c.service_is_ready() for c in self.clients) and self.plant_rows >= 3

    def begin(self):
        """Start the first experiment."""
        self._pending = 0

    @property
    def elapsed(self):
        """Plant time of the running experiment, s (None before it began)."""
        if self._pending is not None or self._t_start is None or self._t_last is None:
            return None
        return self._t_last - self._t_start

    def step(self, now):
        """Advance the start requests or check for the experiment's end; RuntimeError after MAX_REFUSALS."""
        if self._pending is None:
            elapsed = self.elapsed
            if elapsed is None or elapsed < self.duration:
                return
            if self._signal_label is not None and self._signal_on and elapsed < self.duration + SIGNAL_GRACE_S:
                return
            if self._signal_label is None or self._signal_seen:
                self.completed += 1
            self._pending = 0
        if now < self._retry_at:
            return
        if self._future is None:
            self._future = self.clients[self._pending].call_async(Trigger.Request())
            self._answer_by = now + ANSWER_TIMEOUT_S
            return
        if not self._future.done() and now < self._answer_by:
            return
        client = self.clients[self._pending]
        result = self._future.result() if self._future.done() else None
        self._future = None
        if result is not None and result.success:
            self._pending += 1
            if self._pending == len(self.clients):
                self._pending = None
                self._t_start = None
                self._signal_seen = False
                self.started += 1
                self.refusals_in_a_row = 0
            return
        self.refusals += 1
        self.refusals_in_a_row += 1
        self.last_refusal = f'{client.srv_name}: {result.message if result is not None else "no answer"}'
        self._pending = 0
        self._retry_at = now + RETRY_S
        if self.refusals_in_a_row >= MAX_REFUSALS:
            raise RuntimeError(f'{MAX_REFUSALS} start requests in a row refused, the last by {self.last_refusal}')


def _say(progress, text):
    if progress:
        print(f'[soak] {text}', file=sys.stderr, flush=True)


def run_soak(scenario, out_dir, options, *, progress=True, env=None, interrupt=None):
    """Keep the nodes of ``scenario`` up for ``options.minutes``, repeating its experiment; write the soak report.

    Parameters
    ----------
    scenario : robust_control_ros.scenario.Scenario
        Its execution (``separate`` or ``composed``) says how the nodes run.  Of a scenario with several cases
        the first is soaked.
    out_dir : str or pathlib.Path
        A new or empty directory (:func:`check_soak_output`): receives ``soak.json``, ``soak.txt``, ``rss.png``,
        ``loop.png``, ``params/``, ``logs/`` and with ``options.bag`` the bag ``bag/``.
    options : SoakOptions
    progress : bool
        A progress line on stderr every :data:`PROGRESS_EVERY_S`.
    env : dict, optional
        Environment of the node processes (default: this process's, DDS on this host).
    interrupt : threading.Event, optional
        Set (on Ctrl-C) to end the soak early; the report is written all the same.

    Returns
    -------
    dict
        The report written to ``soak.json`` (:func:`robust_control_ros.soak.soak_report`), with ``scenario``,
        ``execution``, ``interrupted``, ``experiments`` (started), ``completed``, ``refusals``,
        ``node_exit_status`` and ``error`` when a node died, the nodes never became ready or every start was
        refused.
    """
    out_dir = check_soak_output(out_dir)
    interrupt = interrupt or threading.Event()
    case = scenario.cases[0]
    if case:
        scenario = scenario.with_case(case)
    scenario = bringup.with_fresh_design(scenario, out_dir / 'design', log=lambda text: _say(progress, text))
    params_files = bringup.write_params_files(scenario, out_dir / 'params')
    log_dir = out_dir / 'logs'
    log_dir.mkdir(exist_ok=True)
    env = bringup.ros_environment(env)
    spec = bringup.runspec(scenario.system)
    windows = LoopWindows(options.window_s)

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO,
               domain_id=int(env['ROS_DOMAIN_ID']) if env.get('ROS_DOMAIN_ID') else None)
    node = rclpy.create_node('soak_monitor', context=context)
    node.get_logger().set_level(LoggingSeverity.WARN)
    executor = make_executor(context)
    executor.add_node(node)
    clock = {'t0': None, 'length_s': 60.0 * options.minutes}
    heard = set()                        # nodes heard on /diagnostics

    def on_diagnostics(msg):
        heard.update(status.name.split(':')[0] for status in msg.status)
        if clock['t0'] is None:
            return                       # the nodes' start-up is not the soak's
        t = time.monotonic() - clock['t0']
        if t > clock['length_s']:
            return                       # past the soak's end: the nodes are being stopped
        for status in msg.status:
            windows.add(t, status.name, {item.key: item.value for item in status.values})

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 50)
    experiments = _Experiments(node, scenario, spec)
    links = bringup.ReadySignals(node, scenario.namespace, getattr(spec, 'READY_SIGNALS', ()))
    recorder = None
    processes = []
    sampler = None
    cpu_guard = contextlib.ExitStack()
    error = None
    started = time.monotonic()
    t_end = None
    try:
        bringup.refuse_a_held_namespace(node, executor, scenario)
        if options.bag:
            from robust_control_ros.ros.bag import BagRecorder
            recorder = BagRecorder(node, out_dir / 'bag', within=scenario.namespace)
        processes.extend(bringup.scenario_processes(scenario, params_files, log_dir, env))
        if scenario.execution == 'composed':
            cpu_guard.enter_context(OffTheLoopCpu())
        sampler = ProcessSampler({RUNNER_NAME: os.getpid(), **{p.name: p.process.pid for p in processes}})
        _say(progress, f'started {", ".join(p.name for p in processes)} (logs in {log_dir})')
        ready_by = time.monotonic() + bringup.STARTUP_TIMEOUT_S
        next_sample = time.monotonic()
        while not (experiments.ready() and not links.pending() and {p.name for p in processes} <= heard):
            if interrupt.is_set():
                break
            bringup.check_alive(processes)
            if time.monotonic() > ready_by:
                raise bringup.RunError(f'nodes not ready within {bringup.STARTUP_TIMEOUT_S:.0f} s (start services '
                                       f'ready: {all(c.service_is_ready() for c in experiments.clients)}, plant rows: '
                                       f'{experiments.plant_rows}, on /diagnostics: '
                                       f'{", ".join(sorted(heard)) or "none"}, links without data: '
                                       f'{", ".join(links.pending()) or "none"})')
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() >= next_sample:
                sampler.sample(time.monotonic() - started)     # start-up, before t = 0 once rebased
                next_sample += options.sample_every_s
        if not interrupt.is_set():
            bringup.refuse_a_shared_namespace(node, scenario)
            clock['t0'] = time.monotonic()
            t_end = clock['t0'] + 60.0 * options.minutes
            _rebase(sampler, clock['t0'] - started)
            _say(progress, f'nodes up after {clock["t0"] - started:.1f} s; soaking for {options.minutes:g} min '
                           f'({scenario.execution}, RSS every {options.sample_every_s:g} s, windows of '
                           f'{options.window_s:g} s' + (f', recording {recorder.path})' if recorder else ')'))
            experiments.begin()
            next_sample = time.monotonic()
            next_line = time.monotonic() + PROGRESS_EVERY_S
        while t_end is not None and not interrupt.is_set():
            now = time.monotonic()
            if now >= t_end:
                break
            executor.spin_once(timeout_sec=0.05)
            bringup.check_alive(processes)
            experiments.step(now)
            if now >= next_sample:
                sampler.sample(now - clock['t0'])
                next_sample += options.sample_every_s
                if next_sample < now:          # a stall: sample on from now, do not catch up in a burst
                    next_sample = now + options.sample_every_s
            if progress and now >= next_line:
                next_line = now + PROGRESS_EVERY_S
                runner = sampler.series[RUNNER_NAME][1]
                _say(progress, f't = {(now - clock["t0"]) / 60.0:6.2f} / {options.minutes:g} min, experiments '
                               f'{experiments.started} ({experiments.completed} completed), runner RSS '
                               f'{runner[-1] / 1e6 if len(runner) else float("nan"):.1f} MB')
        if sampler is not None and clock['t0'] is not None:
            sampler.sample(time.monotonic() - clock['t0'])
    except bringup.RunError as exc:
        error = str(exc)
    except RuntimeError as exc:      # every start refused
        error = str(exc)
    finally:
        for process in processes:
            process.stop()
        cpu_guard.close()
        if recorder is not None:
            recorder.drain(executor)
            recorder.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    if clock['t0'] is None and sampler is not None:
        _rebase(sampler, time.monotonic() - started)    # all start-up: nothing after a warm-up to judge
    soaked = 0.0 if clock['t0'] is None else min(time.monotonic(), t_end) - clock['t0']
    meta = {'scenario': scenario.name, 'scenario_file': str(scenario.path), 'execution': scenario.execution,
            'case': case, 'minutes_requested': options.minutes, 'interrupted': interrupt.is_set(),
            'sample_every_s': options.sample_every_s, 'experiments': experiments.started,
            'completed': experiments.completed, 'experiment_duration_s': experiments.duration,
            'start_services': [c.srv_name for c in experiments.clients], 'refusals': experiments.refusals,
            'node_exit_status': {p.name: p.process.returncode for p in processes},
            'startup_s': None if clock['t0'] is None else round(clock['t0'] - started, 2),
            'logs': str(log_dir), 'bag': str(recorder.path) if recorder is not None else None}
    if experiments.last_refusal:
        meta['last_refusal'] = experiments.last_refusal
    if error is not None:
        meta['error'] = error
    empty = ProcessSampler({}) if sampler is None else sampler
    report = soak_report(empty, windows, duration_s=max(soaked, 0.0), warmup_s=options.warmup_s, meta=meta)
    if error is not None:
        report['passed'] = False
    write_report(report, out_dir)
    return report


def _rebase(sampler, offset_s):
    """Shift the samples taken so far by ``-offset_s`` (the start-up gets negative times)."""
    for times, _ in sampler.series.values():
        for i in range(len(times)):
            times[i] -= offset_s
