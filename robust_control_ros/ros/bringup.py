"""The scenario runner behind ``robust-control run``: start the nodes, record, stop, report.

Each node of the scenario runs as its own OS process (``python -m robust_control_ros.nodes.<node>``
with a ROS params file written from the scenario), talking over DDS on this host.  The runner
itself is a small node that records every topic into a rosbag2 MCAP bag, asks the controller to
start, follows the plant time to show progress, and, after the scenario's duration, stops the
nodes with SIGINT, closes the bag and writes ``summary.json`` and the plots.  On Ctrl-C the same
stop path runs: the bag is closed and keeps every message received before the signal.  When the run
fails (a node dies, the start is refused, the experiment never begins) the nodes are stopped and
``summary.json`` is written too, with ``passed: false`` and the ``error``, before :class:`RunError`
is raised.
"""
import contextlib
import ctypes
import json
import math
import os
import signal
import stat
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

import rclpy
import yaml
from rclpy.logging import LoggingSeverity
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.records import (latched_faults, missing_periods, multiarray_rows, node_loop_statistics,
                                        realtime_block, foreign_publishers)
from robust_control_ros import systems
from robust_control_ros.bags import RecordedBag
from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.bag import BagRecorder
from robust_control_ros.ros.composed import OffTheLoopCpu
from robust_control_ros.ros.executors import make_executor
from robust_control_ros.ros.qos import ROWS_QOS
from robust_control_ros.scenario import composed_parameters
from robust_control_ros.verdict import cases_verdict, runner_verdict

__all__ = ['STARTUP_TIMEOUT_S', 'START_TIMEOUT_S', 'END_GRACE_S', 'STOP_TIMEOUT_S', 'RUN_OUTPUTS', 'OUTPUT_MANIFEST',
           'OUTPUT_TOOL', 'RunError', 'ros_environment', 'with_fresh_design', 'COMPOSED_NODE', 'write_params_files',
           'prepare_output', 'write_output_manifest', 'node_command', 'scenario_processes', 'NodeProcess',
           'run_scenario', 'ReadySignals', 'runspec', 'check_alive', 'NAMESPACE_LOOK_S', 'refuse_a_held_namespace',
           'refuse_a_shared_namespace', 'summarise_run', 'aborted_summary', 'run_cases']

#: Seconds allowed for the nodes to come up (the plant compiles its integrator on first start).
STARTUP_TIMEOUT_S = 90.0
#: Seconds after the accepted start requests within which the experiment must show that it began.
START_TIMEOUT_S = 30.0
#: Seconds of recording after the last period of a run that ended normally, before the nodes are stopped.
END_GRACE_S = 0.25
#: Seconds a node gets to exit after SIGINT before it is killed.
STOP_TIMEOUT_S = 10.0

#: What a run may write into ``--out`` (the common files and every system's plots, from the registry).
RUN_OUTPUTS = systems.run_outputs()
#: The file in an output directory that lists what a run wrote there: the next run replaces that and nothing else.
OUTPUT_MANIFEST = '.robust_control_outputs.json'
#: The tool a manifest must name for its entries to be replaced.
OUTPUT_TOOL = 'robust-control run'


class RunError(RuntimeError):
    """A run could not be carried out (a node failed to start, the controller refused, ...).

    Attributes
    ----------
    summary : dict or None
        The summary written to ``summary.json`` before the error was raised (None if none was written).
    """

    summary = None


class _Interrupted(Exception):
    pass


def ros_environment(base=None):
    """Environment of the node processes: DDS stays on this host unless the user chose otherwise."""
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


def with_fresh_design(scenario, design_dir, log=None):
    """The scenario, with ``reference.design: fresh`` replaced by a design made now into ``design_dir``.

    Designing once here (rather than in the controller node) keeps the artifact with the run's results.
    """
    from robust_control_ros.barrier.configure import FRESH_DESIGN
    reference = scenario.sections.get('reference', {})
    if reference.get('design') != FRESH_DESIGN:
        return scenario
    from robust_control_ros.barrier.design import run_design, save_design
    from robust_control_ros.barrier.params import BarrierParams
    from robust_control_ros.scenario import scenario_from_mapping
    params = BarrierParams.from_mapping(scenario.sections['params'])
    if log:
        log(f'designing reference and gains for the scenario parameters into {design_dir}')
    save_design(run_design(params, log=log), design_dir)
    raw = dict(scenario.sections, name=scenario.name, system=scenario.system, namespace=scenario.namespace,
               duration=scenario.duration, description=scenario.description)
    raw['reference'] = dict(reference, design=str(design_dir))
    if scenario.ros:
        raw['ros'] = dict(scenario.ros)
    if scenario.can:
        raw['can'] = dict(scenario.can)
    return scenario_from_mapping(raw, path=scenario.path)


#: The process of a composed run (robust_control_ros.nodes.control_loop) and its module.
COMPOSED_NODE = 'control_loop'


def write_params_files(scenario, params_dir):
    """Write one ROS 2 params file per node process of ``scenario``; return ``{process: path}``.

    In composed execution one process hosts every node: its file ``control_loop.yaml`` has a section per node,
    under the node's full name (``/pmsm/plant_simulator``), and one for ``control_loop`` itself.
    """
    params_dir.mkdir(parents=True, exist_ok=True)
    files = {}
    if scenario.execution == 'composed':
        path = params_dir / f'{COMPOSED_NODE}.yaml'
        path.write_text(yaml.safe_dump(composed_parameters(scenario), sort_keys=False))
        files = {COMPOSED_NODE: path}
        outside = scenario.outside_loop_nodes       # processes of their own beside the loop (sim_drives)
    else:
        outside = None
    for node, values in scenario.ros_parameters().items():
        if outside is not None and node not in outside:
            continue
        path = params_dir / f'{node}.yaml'
        document = {'/**': {'ros__parameters': values}}
        path.write_text(yaml.safe_dump(document, sort_keys=False))
        files[node] = path
    return files


def prepare_output(out_dir, case_dirs=()):
    """Create ``out_dir`` and clear it of an earlier run's outputs; refuse anything else in the way.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The run's output directory (``--out``).
    case_dirs : sequence of str
        The case directories a run of several cases writes into (``out_dir/<case>/``): one that an earlier
        run wrote whole is removed with its outputs, any other is left for its case's own check.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ConfigError
        Naming ``--out`` and the path, when ``out_dir`` is not a directory or when one of :data:`RUN_OUTPUTS`
        (in it, or in an existing case directory) is there but not as an earlier run left it: not listed in
        the :data:`OUTPUT_MANIFEST` of that directory, changed since, or a directory holding anything the
        manifest does not list.  Nothing is removed then.

    Notes
    -----
    Only entries the manifest lists, each still as the run wrote it (size and modification time), are removed;
    a user's ``logs/`` or ``summary.json`` is never taken for an earlier run's.
    """
    out_dir = Path(out_dir)
    removed, files, dirs = _outputs_to_replace(out_dir)
    for case in case_dirs:
        if case not in removed and (out_dir / case).exists():
            _outputs_to_replace(out_dir / case)
    out_dir.mkdir(parents=True, exist_ok=True)
    if removed:
        print(f'[run] replacing the previous run in {out_dir}', file=sys.stderr)
        for name in removed:
            _remove_listed(out_dir, name, files, dirs)
        (out_dir / OUTPUT_MANIFEST).unlink(missing_ok=True)
    return out_dir


def write_output_manifest(out_dir, names):
    """Write :data:`OUTPUT_MANIFEST` into ``out_dir``: every file and directory under ``names`` there, as it is now.

    ``names`` are entries of ``out_dir`` this run created (:func:`prepare_output` left none of
    :data:`RUN_OUTPUTS` behind); a failure to write is reported on stderr, not raised (the next run into
    ``out_dir`` then refuses these outputs as unknown).
    """
    out_dir = Path(out_dir)
    files, dirs = {}, []
    for name in names:
        _list_entry(out_dir, name, files, dirs)
    document = {'tool': OUTPUT_TOOL, 'directories': dirs, 'files': files}
    try:
        (out_dir / OUTPUT_MANIFEST).write_text(json.dumps(document, indent=1) + '\n')
    except OSError as exc:
        print(f'[run] could not write {out_dir / OUTPUT_MANIFEST} ({exc}): a later run into {out_dir} will '
              f'not replace these outputs', file=sys.stderr)


def _outputs_to_replace(out_dir):
    """``(entries, files, directories)``: the entries of ``out_dir`` an earlier run wrote and a new one replaces,
    with that run's manifest (:func:`_read_manifest`); ConfigError for anything else in the way."""
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError('--out', f'{out_dir} exists and is not a directory')
    if not out_dir.exists():
        return [], {}, set()
    files, dirs = _read_manifest(out_dir)
    listed = {name.split('/')[0] for name in (*files, *dirs)}
    removed = []
    for name in sorted(listed | {name for name in RUN_OUTPUTS if os.path.lexists(out_dir / name)}):
        foreign = _first_foreign(out_dir, name, files, dirs)
        if foreign is None:
            removed.append(name)
        elif name in RUN_OUTPUTS:
            if name not in listed:
                reason = f'no earlier `{OUTPUT_TOOL}` wrote it (no {OUTPUT_MANIFEST} there lists it)'
            elif foreign == out_dir / name:
                reason = f'it changed since the earlier `{OUTPUT_TOOL}` there wrote it'
            else:
                reason = f'it holds {foreign}, which the earlier `{OUTPUT_TOOL}` there did not write'
            raise ConfigError('--out', f'{out_dir / name} is in the way: {reason}; nothing was removed '
                                       f'(move it, or choose another --out)')
        # a changed entry of an earlier run that this one does not write (an old case directory) stays as it is
    return [name for name in removed if os.path.lexists(out_dir / name)], files, dirs


def _read_manifest(out_dir):
    """``(files, directories)`` of ``out_dir``'s :data:`OUTPUT_MANIFEST`: ``{path: [size, mtime_ns]}`` and a set of paths.

    A missing, unreadable or foreign manifest lists nothing; so does one naming a path outside ``out_dir``.
    """
    try:
        document = json.loads((out_dir / OUTPUT_MANIFEST).read_text())
        if not isinstance(document, dict) or document.get('tool') != OUTPUT_TOOL:
            return {}, set()
        files = {str(k): [int(v[0]), int(v[1])] for k, v in document['files'].items()}
        dirs = {str(d) for d in document['directories']}
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError):
        return {}, set()
    for name in (*files, *dirs):
        parts = name.split('/')
        if not name or name.startswith('/') or any(part in ('', '.', '..') for part in parts):
            return {}, set()
    return files, dirs


def _stamp(stat_result):
    return [stat_result.st_size, stat_result.st_mtime_ns]


def _first_foreign(out_dir, name, files, dirs):
    """The first path at or below ``out_dir/name`` that the manifest does not list as it is now (None: none)."""
    path = out_dir / name
    try:
        status = os.lstat(path)
        if not stat.S_ISDIR(status.st_mode):
            return None if files.get(name) == _stamp(status) else path
        if name not in dirs:
            return path
        for child in sorted(os.listdir(path)):
            foreign = _first_foreign(out_dir, f'{name}/{child}', files, dirs)
            if foreign is not None:
                return foreign
    except FileNotFoundError:
        return None
    except OSError:
        return path
    return None


def _remove_listed(out_dir, name, files, dirs):
    """Remove ``out_dir/name`` and what it holds, as far as the manifest lists it."""
    path = out_dir / name
    if name in dirs and path.is_dir() and not path.is_symlink():
        for child in os.listdir(path):
            _remove_listed(out_dir, f'{name}/{child}', files, dirs)
        try:
            path.rmdir()
        except OSError:
            pass   # something appeared in it since the check: it stays, with the directory
    elif name in files:
        path.unlink(missing_ok=True)


def _list_entry(out_dir, name, files, dirs):
    path = out_dir / name
    try:
        status = os.lstat(path)
    except FileNotFoundError:
        return
    if not stat.S_ISDIR(status.st_mode):
        files[name] = _stamp(status)
        return
    dirs.append(name)
    for child in sorted(os.listdir(path)):
        _list_entry(out_dir, f'{name}/{child}', files, dirs)


@contextlib.contextmanager
def _environment(variables):
    """This process's environment with ``variables`` set for the block, restored after."""
    saved = {name: os.environ.get(name) for name in variables}
    os.environ.update(variables)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _terminate_with_parent():
    """In the child before exec: ask Linux for SIGTERM when the parent process dies."""
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


_PR_SET_PDEATHSIG = 1


def node_command(name, namespace, params_file, *, rename=True, extra_args=()):
    """The command line of the package's node ``name`` (``robust_control_ros.nodes.<name>``) in ``namespace``
    with its parameter file; ``rename=False`` for a process that hosts several nodes (composed), which keep their
    own names (``__node`` would rename them all).  ``extra_args``: e.g. the ``--enclave`` of a secured run."""
    return [sys.executable, '-m', f'robust_control_ros.nodes.{name}', '--ros-args', '-r', f'__ns:={namespace}',
            *(('-r', f'__node:={name}') if rename else ()), '--params-file', str(params_file), *extra_args]


def scenario_processes(scenario, params_files, log_dir, env, enclave=None):
    """Start the node processes of a run of ``scenario``, in order: one per node in separate execution; the
    ``control_loop`` process and the nodes that stay outside it (``scenario.outside_loop_nodes``) in composed.

    Parameters
    ----------
    params_files : dict
        Node -> its parameter file (:func:`write_params_files`).
    enclave : dict, optional
        Node -> its ``--ros-args --enclave`` arguments (a secured run).

    Returns
    -------
    list of NodeProcess
    """
    enclave = enclave or {}
    ns = scenario.namespace
    if scenario.execution == 'composed':
        names = [(COMPOSED_NODE, False), *((name, True) for name in scenario.outside_loop_nodes)]
    else:
        names = [(name, True) for name in scenario.nodes]
    return [NodeProcess(name, node_command(name, ns, params_files[name], rename=rename,
                                           extra_args=enclave.get(name, ())), log_dir, env)
            for name, rename in names]


class NodeProcess:
    """One node's process (``command``, see :func:`node_command`), its output in ``logs/<name>.log``."""

    def __init__(self, name, command, log_dir, env):
        self.name = name
        self.log_path = log_dir / f'{name}.log'
        self._log = open(self.log_path, 'wb')
        # A new session keeps the terminal's Ctrl-C away from the node: the runner stops it in order.
        # If the runner dies without stopping it (SIGKILL), the kernel sends the node SIGTERM.
        self.process = subprocess.Popen(command, stdout=self._log, stderr=subprocess.STDOUT, env=env,
                                        start_new_session=True, preexec_fn=_terminate_with_parent)

    def poll(self):
        return self.process.poll()

    def stop(self, abort=None):
        """SIGINT, then SIGKILL after :data:`STOP_TIMEOUT_S` or as soon as ``abort`` (an Event) is set."""
        if self.process.poll() is None and not (abort is not None and abort.is_set()):
            self.process.send_signal(signal.SIGINT)
            deadline = time.monotonic() + STOP_TIMEOUT_S
            while self.process.poll() is None and time.monotonic() < deadline:
                if abort is not None and abort.is_set():
                    break
                time.sleep(0.02)
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        self._log.close()
        return self.process.returncode

    def log_tail(self, lines=15):
        try:
            return '\n'.join(self.log_path.read_text(errors='replace').splitlines()[-lines:])
        except OSError:
            return ''


class _Progress:
    """A one-line progress display (rewritten in place on a terminal, a line per second otherwise)."""

    def __init__(self, total, stream=sys.stderr):
        self.total = total
        self.stream = stream
        self.tty = stream.isatty()
        self._last = 0.0

    def show(self, t, extra=''):
        now = time.monotonic()
        if now - self._last < (0.2 if self.tty else 1.0):
            return
        self._last = now
        width = 30
        filled = int(width * min(max(t / self.total, 0.0), 1.0))
        line = f'[run] [{"#" * filled}{"." * (width - filled)}] t = {t:5.2f} / {self.total:.2f} s {extra}'
        self.stream.write(('\r' + line) if self.tty else (line + '\n'))
        self.stream.flush()

    def done(self):
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()


def run_scenario(scenario, out_dir, *, progress=True, env=None, interrupt=None, abort=None, security=None,
                 live_port=None):
    """Run a scenario over ROS 2 and write its results into ``out_dir``.

    Parameters
    ----------
    scenario : robust_control_ros.scenario.Scenario
    out_dir : str or pathlib.Path
        Receives ``bag/`` (rosbag2, MCAP), ``summary.json``, the PNG plots, ``params/`` (the
        params file of each node), ``logs/`` (each node's output) and :data:`OUTPUT_MANIFEST` (what the
        run wrote there: the next run into ``out_dir`` replaces that, see :func:`prepare_output`).
    progress : bool
        Show a progress line on stderr.
    env : dict, optional
        Environment for the node processes (default: this process's, DDS limited to localhost).
    interrupt : threading.Event, optional
        Set by the caller (e.g. on SIGINT) to end the run early; the bag is still closed.
    abort : threading.Event, optional
        Set by the caller (a second Ctrl-C) to end an interrupted run at once: the nodes are killed instead
        of waited for, the bag is closed, and the summary says ``aborted`` without reading the bag back.
    security : robust_control_ros.security.launch.SecurityLaunch, optional
        Run enrolled in a DDS Security keystore (``robust-control run --keystore DIR``): its environment for
        every process, the runner's included, and each process's ``--enclave``.
    live_port : int, optional
        Start the ``live_view`` node beside the run (``robust-control run --live``): a Foxglove WebSocket server
        on ``ws://127.0.0.1:<live_port>`` streaming the namespace's topics (docs/live_view.md).

    Returns
    -------
    dict
        The summary written to ``summary.json`` (``interrupted`` is True after an early stop, and
        ``passed`` then False).

    Raises
    ------
    RunError
        A node exited, the nodes were not ready in time, a start request was refused or the experiment
        did not begin; the message carries the end of that node's log.  ``summary.json`` is written
        first (``passed: false``, ``error``, what the bag holds) and is the exception's ``summary``.
    ConfigError
        ``out_dir`` holds something in the way that no earlier run wrote (:func:`prepare_output`); nothing
        was started.
    """
    out_dir = prepare_output(out_dir)
    try:
        return _run_prepared(scenario, out_dir, progress=progress, env=env, interrupt=interrupt, abort=abort,
                             security=security, live_port=live_port)
    finally:
        write_output_manifest(out_dir, RUN_OUTPUTS)


def _run_prepared(scenario, out_dir, *, progress, env, interrupt, abort=None, security=None, live_port=None):
    """:func:`run_scenario` once ``out_dir`` is ready."""
    interrupt = interrupt or threading.Event()
    scenario = with_fresh_design(scenario, out_dir / 'design', log=lambda text: _say(progress, text))
    params_files = write_params_files(scenario, out_dir / 'params')
    log_dir = out_dir / 'logs'
    log_dir.mkdir(exist_ok=True)
    env = ros_environment(env)
    enclave = {} if security is None else security.arguments
    if security is not None:
        env = dict(env, **security.env)
    ns = scenario.namespace
    spec = runspec(scenario.system)
    period = spec.period(scenario)
    started = time.monotonic()

    context = rclpy.Context()
    with _environment(security.env if security is not None else {}):   # rcl reads security from the environment
        rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO,
                   args=['robust-control', *enclave.get('scenario_runner', ())],
                   domain_id=int(env['ROS_DOMAIN_ID']) if env.get('ROS_DOMAIN_ID') else None)
    node = rclpy.create_node('scenario_runner', context=context)
    node.get_logger().set_level(LoggingSeverity.WARN)  # the runner reports progress itself
    executor = make_executor(context)
    executor.add_node(node)
    recorder = BagRecorder(node, out_dir / 'bag', within=ns)     # never another run's topics
    plant_rows = _PlantRows()
    node.create_subscription(Float64MultiArray, f'{ns}/plant_state', plant_rows.on_message, ROWS_QOS)
    started_at = _StartSignal(node, ns, getattr(spec, 'START_SIGNAL', None))
    links = ReadySignals(node, ns, getattr(spec, 'READY_SIGNALS', ()))
    processes = []
    cpu_guard = contextlib.ExitStack()
    interrupted = False
    failure = None
    t_start = elapsed = None
    bar = _Progress(scenario.duration) if progress else None
    try:
        refuse_a_held_namespace(node, executor, scenario)
        processes.extend(scenario_processes(scenario, params_files, log_dir, env, enclave))
        if live_port is not None:
            from robust_control_ros.ros.live_view import live_view_command
            live = live_view_command(ns, live_port) + list(enclave.get('live_view', ()))
            processes.append(NodeProcess('live_view', live, log_dir, env))
            _say(True, f'live view: ws://127.0.0.1:{live_port} (Foxglove; layouts in config/foxglove/)')
        if scenario.execution == 'composed':
            cpu_guard.enter_context(OffTheLoopCpu())      # the recorder beside the loop, never on its CPU
        _say(progress, f'started {", ".join(p.name for p in processes)} (logs in {log_dir})')
        clients = [node.create_client(Trigger, f'{ns}/{name.replace("plant_simulator/", scenario.plant_node + "/")}')
                   for name in spec.START_SERVICES]
        expected = [f'{ns}/{name}' for name in spec.RECORDED_TOPICS] + ['/diagnostics']
        _wait_for_start(executor, clients, processes, plant_rows, recorder, expected, links, interrupt)
        refuse_a_shared_namespace(node, scenario)
        _say(progress, f'nodes up after {time.monotonic() - started:.1f} s; recording to {recorder.path}')
        plant_rows.mark()
        for client in clients:
            future = client.call_async(Trigger.Request())
            answer_by = time.monotonic() + 10.0
            while not future.done() and time.monotonic() < answer_by:   # records on meanwhile, as in the run
                executor.spin_once(timeout_sec=0.05)
            if not future.done() or not future.result().success:
                message = future.result().message if future.done() else 'no answer within 10 s'
                raise RunError(f'{client.srv_name} refused to start: {message}')
        start_deadline = time.monotonic() + START_TIMEOUT_S
        while not interrupt.is_set():
            executor.spin_once(timeout_sec=0.05)
            check_alive(processes)
            if t_start is None and plant_rows.since_mark():
                t_start = spec.start_time(started_at.rows(plant_rows.since_mark()))
                if t_start is not None:
                    plant_rows.release()
            if t_start is None and time.monotonic() > start_deadline:
                raise RunError(f'the experiment did not begin within {START_TIMEOUT_S:.0f} s of the start requests '
                               f'({started_at.describe()}; plant messages since: {len(plant_rows.since_mark())})')
            if t_start is not None and plant_rows.last is not None:
                elapsed = plant_rows.last[1] - t_start
                if bar:
                    bar.show(elapsed, spec.progress_text(scenario, plant_rows.last))
                if elapsed >= scenario.duration + 2 * period:
                    break
        interrupted = interrupt.is_set()
        if not interrupted:
            # the last periods' messages may still be on their way (a node's DDS writer sends from its own
            # thread): record them before the nodes are stopped, not only what is queued here afterwards
            recorder.drain(executor, max_s=END_GRACE_S)
    except _Interrupted:
        interrupted = True
    except RunError as exc:
        failure = exc
    finally:
        if bar:
            bar.done()
        for process in processes:
            process.stop(abort)
        cpu_guard.close()
        if abort is None or not abort.is_set():
            recorder.drain(executor)
        recorder.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    if abort is not None and abort.is_set():
        summary = aborted_summary(scenario, out_dir)
    else:
        summary = summarise_run(scenario, out_dir, processes, interrupted, t_start, failure=failure,
                                elapsed=elapsed)
    summary['wall_time_s'] = round(time.monotonic() - started, 2)
    (out_dir / 'summary.json').write_text(json.dumps(summary, indent=2, sort_keys=False) + '\n')
    if failure is not None:
        failure.summary = summary
        raise failure
    return summary


class _PlantRows:
    """What the runner keeps of the plant's rows (stamp, t, ...): how many came, the newest, and, from
    :meth:`mark` (the start requests) to :meth:`release` (the experiment's start found), every row since.

    Nothing else is held, so the runner's memory does not grow with the length of a run (an hour at 8 kHz
    is 29 million rows; all of them are in the bag).
    """

    def __init__(self):
        self.count = 0
        self.last = None
        self._since = None

    def on_message(self, msg):
        rows = [list(row[:3]) for row in multiarray_rows(msg)[1] if len(row) >= 2]   # (stamp, t, ...)
        if rows:
            self.count += len(rows)
            self.last = rows[-1]
            if self._since is not None:
                self._since.extend(rows)

    def mark(self):
        self._since = []

    def since_mark(self):
        return self._since or []

    def release(self):
        self._since = None


class _StartSignal:
    """When the experiment really began: the stamp of the first row flagged active on a node's state topic.

    A start request is answered at once, but the node begins with the next measurement it sees after the
    request reached it, which on a loaded machine can be many periods after the runner sent it (DDS
    matching of a new service, a busy executor).  Counting the run from the first plant row after the
    request then ends it early by that delay and cuts the end of the experiment.  A runspec's
    ``START_SIGNAL = (topic, label)`` names the topic (under the namespace) whose rows carry the stamp
    of the measurement they answered and a ``label`` that turns > 0.5 when the experiment begins; the
    run then counts from the plant row of that measurement.  Without one every row counts (the lock-step
    systems start at a plant reset, which the rows show as t = 0).
    """

    def __init__(self, node, ns, signal):
        self.stamp = None
        self._label = None
        if signal is not None:
            topic, self._label = signal
            self._topic = f'{ns}/{topic}'
            node.create_subscription(Float64MultiArray, self._topic, self._on_row, ROWS_QOS)

    def _on_row(self, msg):
        if self.stamp is None:
            labels, samples = multiarray_rows(msg)
            for sample in samples:
                row = dict(zip(labels, sample))
                if row.get(self._label, 0.0) > 0.5 and 'stamp' in row:
                    self.stamp = row['stamp']
                    return

    def describe(self):
        """What the runner waits for, in words."""
        if self._label is None:
            return 'waiting for the plant to publish its first period'
        return f'waiting for a row with {self._label} > 0.5 on {self._topic}' + (
            '' if self.stamp is None else f' (seen at stamp {self.stamp:.6f})')

    def rows(self, plant_rows):
        """The plant rows (stamp, t, ...) of the experiment: all without a signal, else from its stamp on."""
        if self._label is None:
            return plant_rows
        if self.stamp is None:
            return []
        return [row for row in plant_rows if row[0] >= self.stamp - 0.5e-6]


class ReadySignals:
    """Whether the nodes hear each other: for each ``(topic, label)`` of a runspec's ``READY_SIGNALS``, a row
    of that topic (under the namespace) with a finite ``label`` has been seen.

    DDS matches every writer with every reader on its own, so the runner hearing a node's outputs does not
    mean that node hears its inputs: on a loaded machine a reader can match seconds after the others, and an
    experiment started before then runs without it (an online estimator that took its first sample at the
    end of the experiment).  A signal is an output a node fills only from its input (the estimator's ``t``,
    the time of the last sample it took); the runner starts the experiment only when all are seen.
    """

    def __init__(self, node, ns, signals):
        self._seen = {}
        for topic, label in signals:
            name = f'{label} on {ns}/{topic}'
            self._seen[name] = False
            node.create_subscription(Float64MultiArray, f'{ns}/{topic}',
                                     lambda msg, name=name, label=label: self._on_row(name, label, msg),
                                     ROWS_QOS)

    def _on_row(self, name, label, msg):
        labels, samples = multiarray_rows(msg)
        for sample in samples:
            value = dict(zip(labels, sample)).get(label)
            if value is not None and math.isfinite(value):
                self._seen[name] = True

    def pending(self):
        """The signals not seen yet, in words."""
        return [f'finite {name}' for name, seen in self._seen.items() if not seen]


def runspec(system):
    """The module ``robust_control_ros.<system>.runspec``: what a run of that system starts, records and reports.

    It holds ``START_SERVICES`` (Trigger services under the namespace, called in order), ``RECORDED_TOPICS``
    (must be recorded before the start), ``period(scenario)``, ``start_time(plant_rows)``,
    ``progress_text(scenario, plant_row)`` and ``summarise(scenario, out_dir, bag, summary)`` (``bag`` a
    :class:`robust_control_ros.bags.RecordedBag`: it asks for the topics it needs); optionally
    ``START_SIGNAL`` (see :class:`_StartSignal`) and ``READY_SIGNALS`` (see :class:`ReadySignals`).
    """
    import importlib
    return importlib.import_module(f'robust_control_ros.{system}.runspec')


def _say(enabled, text):
    if enabled:
        print(f'[run] {text}', file=sys.stderr, flush=True)


def check_alive(processes):
    for process in processes:
        code = process.poll()
        if code is not None:
            raise RunError(f'node {process.name} exited with status {code}:\n{process.log_tail()}')


#: How long a runner looks for nodes of its namespace before it starts its own, s (a new participant saw a node
#: already up on this host after 0.75 s; a node that died is never seen by a participant created after it).
NAMESPACE_LOOK_S = 1.0
_GHOST_HINT = 'a node killed in the last 20 s still counts until DDS sees it gone'


def _namesakes(node, scenario):
    """``{name: count}`` of the nodes in the scenario's namespace named as one of this run's."""
    ns = scenario.namespace.rstrip('/') or '/'
    ours = set(scenario.nodes) | {COMPOSED_NODE, scenario.plant_node}
    seen = {}
    for name, namespace in node.get_node_names_and_namespaces():
        if (namespace.rstrip('/') or '/') == ns and name in ours:
            seen[name] = seen.get(name, 0) + 1
    return seen


def refuse_a_held_namespace(node, executor, scenario):
    """RunError, before anything starts, if nodes named as this run's are already up in its namespace: another run
    (or a hand-started node) holds it, and the start requests and the recording would reach both."""
    deadline = time.monotonic() + NAMESPACE_LOOK_S
    held = []
    while not held and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        held = sorted(_namesakes(node, scenario))
    if held:
        raise RunError(f'another run holds {scenario.namespace}: {", ".join(held)} {"is" if len(held) == 1 else "are"} '
                       f'up there already; stop it, or run in another ROS_DOMAIN_ID ({_GHOST_HINT})')


def refuse_a_shared_namespace(node, scenario):
    """RunError if a node of this run is up twice in its namespace once this run's nodes are discovered: a run that
    started at the same moment as this one (:func:`refuse_a_held_namespace` catches one that was up before)."""
    twice = sorted(name for name, count in _namesakes(node, scenario).items() if count > 1)
    if twice:
        raise RunError(f'another run holds {scenario.namespace}: {", ".join(twice)} '
                       f'{"is" if len(twice) == 1 else "are"} up twice there; stop it, or run in another '
                       f'ROS_DOMAIN_ID ({_GHOST_HINT})')


def _wait_for_start(executor, clients, processes, plant_rows, recorder, expected_topics, links, interrupt):
    """Wait until the start requests can be served, every node topic is being recorded and every
    node-to-node link of the runspec's ``READY_SIGNALS`` carries data."""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while time.monotonic() < deadline:
        if interrupt.is_set():
            raise _Interrupted()
        check_alive(processes)
        recording = recorder.counts
        missing = [topic for topic in expected_topics if recording.get(topic, 0) == 0]
        if (all(c.service_is_ready() for c in clients) and plant_rows.count >= 3 and not missing
                and not links.pending()):
            return
        executor.spin_once(timeout_sec=0.05)
    not_ready = [c.srv_name for c in clients if not c.service_is_ready()]
    raise RunError(f'nodes not ready within {STARTUP_TIMEOUT_S:.0f} s (services not ready: '
                   f'{", ".join(not_ready) or "none"}, plant messages: {plant_rows.count}, '
                   f'topics not yet recorded: {", ".join(missing) or "none"}, '
                   f'links without data: {", ".join(links.pending()) or "none"})')


def summarise_run(scenario, out_dir, processes=(), interrupted=False, t_start=None, *, failure=None, elapsed=None):
    """Read the run's bag, write plots and judge the run; return the summary dictionary.

    Parameters
    ----------
    scenario : robust_control_ros.scenario.Scenario
    out_dir : pathlib.Path
        The run's output directory (``bag/`` in it).
    processes : sequence of NodeProcess
        The stopped node processes (their exit status goes into ``node_exit_status``).
    interrupted : bool
        The run was stopped early.
    t_start : float, optional
        Plant time of the experiment's start, s (None: it never began).
    failure : RunError, optional
        What ended the run (a node died, the start was refused, ...): its message is the summary's ``error``.
    elapsed : float, optional
        Plant time of the experiment when the run stopped, s.

    Notes
    -----
    The system's summariser runs whenever the bag reads back, also on the partial bag of a failed run; if it
    fails there, that goes into ``error`` too.  :func:`robust_control_ros.verdict.runner_verdict` then judges
    what the criteria cannot: an interrupted or failed run, periods missing from the bag, latched controller
    faults (``controller_faults``).
    """
    ns = scenario.namespace
    summary = {
        'scenario': scenario.name,
        'scenario_file': str(scenario.path),
        'execution': scenario.execution,
        'interrupted': bool(interrupted),
        'bag': str(out_dir / 'bag'),
        'node_exit_status': {p.name: p.process.returncode for p in processes},
    }
    errors = [] if failure is None else [str(failure)]
    try:   # one topic at a time, each Float64MultiArray topic as one array (RecordedBag)
        bag = RecordedBag(out_dir / 'bag')
        summary['messages'] = bag.counts
        summary['loop_statistics'] = node_loop_statistics(bag.messages('/diagnostics'), ns)
        plant_state = bag.table(f'{ns}/plant_state')
    except Exception as exc:  # an unreadable bag is reported, not hidden
        bag = None
        errors.append(f'could not read the bag: {exc}')
        for key in ('messages', 'loop_statistics'):
            summary.pop(key, None)
    if bag is not None:
        foreign = foreign_publishers(summary['loop_statistics'])
        if foreign:
            summary['foreign_publishers'] = foreign
        summary['realtime'] = realtime_block(summary['loop_statistics'], scenario.execution)
        summary['recording'] = missing_periods(plant_state, t_start)
        del plant_state
        # before the system's summariser, which may drop the tables it has used
        faults = latched_faults(scenario.system, bag.table(f'{ns}/controller_state'))
        summary = _system_summary(scenario, out_dir, bag, summary)
        errors += [summary.pop('error')] if 'error' in summary else []
        if faults:
            summary['controller_faults'] = faults
        del bag
    if errors:
        summary['error'] = '\n'.join(errors)
    return runner_verdict(summary, scenario.duration, interrupted=interrupted, elapsed=elapsed)


def aborted_summary(scenario, out_dir):
    """The summary of a run aborted by a second Ctrl-C: what happened, where the bag is, no figures."""
    bag = Path(out_dir) / 'bag'
    return {'scenario': scenario.name, 'scenario_file': str(scenario.path), 'bag': str(bag),
            'interrupted': True, 'aborted': True, 'passed': False,
            'verdict_reason': 'aborted by a second Ctrl-C: the nodes were killed and the bag closed without being '
                              f'read back (robust-control bag info {bag})'}


def _system_summary(scenario, out_dir, bag, summary):
    """The system's summariser (``runspec(system).summarise``) on the bag; its failure is the summary's ``error``."""
    try:
        return runspec(scenario.system).summarise(scenario, out_dir, bag, summary)
    except Exception as exc:  # a partial bag may not hold what the summariser needs: say so, keep the rest
        where = traceback.extract_tb(exc.__traceback__)[-1]
        summary['error'] = (f'summarising the bag failed: {type(exc).__name__}: {exc} '
                            f'({Path(where.filename).name}:{where.lineno})')
        return summary


def run_cases(scenario, out_dir, *, progress=True, env=None, interrupt=None, abort=None, security=None,
              live_port=None):
    """Run every case of a scenario (:func:`run_scenario` each); one case writes into ``out_dir`` itself.

    With several cases each goes into ``out_dir/<case>/`` and ``out_dir/summary.json`` lists them with
    the scenario's overall verdict (every case must pass, and every case must have run).  A case that
    raises :class:`RunError` ends the run: the overall summary is written with that case's, then the
    error is raised again with the overall summary as its ``summary``.  Every output directory is checked
    before the first case starts (:func:`prepare_output`: ConfigError for anything in the way).
    """
    cases = scenario.cases
    if len(cases) == 1:
        return run_scenario(scenario, out_dir, progress=progress, env=env, interrupt=interrupt, abort=abort,
                            security=security, live_port=live_port)
    case_dirs = [_case_dir(name) for name in cases]
    out_dir = prepare_output(out_dir, case_dirs)
    created = [case for case in case_dirs if not (out_dir / case).exists()]
    try:
        return _run_cases_prepared(scenario, out_dir, progress=progress, env=env, interrupt=interrupt, abort=abort,
                                   security=security, live_port=live_port)
    finally:
        write_output_manifest(out_dir, RUN_OUTPUTS + tuple(created))


def _run_cases_prepared(scenario, out_dir, *, progress, env, interrupt, abort=None, security=None,
                        live_port=None):
    """:func:`run_cases` of several cases once ``out_dir`` is ready."""
    cases = scenario.cases
    interrupt = interrupt or threading.Event()
    results = {}
    failure = None
    for name in cases:
        if interrupt.is_set():
            break
        _say(progress, f'case {name} ({len(results) + 1} of {len(cases)})')
        try:
            results[name] = run_scenario(scenario.with_case(name), out_dir / _case_dir(name), progress=progress,
                                         env=env, interrupt=interrupt, abort=abort, security=security,
                                         live_port=live_port)
        except RunError as exc:
            results[name], failure = exc.summary, exc
            break
    summary = {'scenario': scenario.name, 'scenario_file': str(scenario.path), 'cases': results,
               'interrupted': interrupt.is_set(),
               **({'aborted': True} if abort is not None and abort.is_set() else {}),
               'passed': bool(results) and all(r.get('passed', False) for r in results.values())
               and len(results) == len(cases),
               'bag': ', '.join(r['bag'] for r in results.values())}
    spec = runspec(scenario.system)
    if hasattr(spec, 'aggregate'):  # criteria that compare cases
        spec.aggregate(scenario, out_dir, {name: out_dir / _case_dir(name) for name in results}, summary)
    errors = [f'{name}: {r["error"]}' for name, r in results.items() if 'error' in r]
    if errors:
        summary['error'] = '; '.join(errors)
    cases_verdict(summary, len(cases))
    (Path(out_dir) / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    if failure is not None:
        failure.summary = summary
        raise failure
    return summary


def _case_dir(name):
    """A directory name for a case name such as ``+-+`` (signs spelled out)."""
    return name.replace('+', 'p').replace('-', 'm') or 'case'
