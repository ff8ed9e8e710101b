"""How long each node takes from its start to its first answered service call.

Every node executable is started as its own process (``python -m robust_control_ros.nodes.<name> --ros-args
-r __ns:=/<ns> -p scenario:=<scenario>``), on a DDS domain of its own confined to this host, and a probe node in
this process times, from the ``Popen``,: the node's ``~/get_parameters`` service discovered, the first
answer to a ``get_parameters`` call (harmless: it changes nothing), and the gap between them, the time a user sees
the service listed while a call to it times out.  The request is sent again every :data:`RESEND_S` until one is
answered, so a request lost while DDS matches the reply path does not count as deafness.  The node's first line
of output is timed too: most nodes log one line when they are built, so it tells the node's own start-up from
the time DDS discovery takes on top of it (up to one participant announcement period of Fast DDS, about 3 s).

``python -m robust_control_ros.ros.startup_bench [--cold] [executable ...]`` prints the table; ``--cold`` deletes
numba's cached kernels of the package (its ``*.nbi`` / ``*.nbc`` files, nothing else) before each node starts.
``python -m robust_control_ros.ros.startup_bench --warm`` builds each node once in this process instead
(:func:`warm_kernels`), so that numba's disk cache holds the kernels the nodes load when they start (``make venv``
runs it).
"""
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ['STARTUP_SCENARIOS', 'FIRST_DOMAIN_ID', 'RESEND_S', 'TIMEOUT_S', 'STOP_TIMEOUT_S', 'numba_cache_files',
           'clear_numba_cache', 'node_command', 'measure_startup', 'startup_times', 'format_startup', 'WARM_NODES',
           'warm_kernels', 'main']

#: Executable -> the shipped scenario it starts with (one that has that node).
STARTUP_SCENARIOS = {
    'plant_simulator': 'ra_pkm_s1',
    'barrier_controller': 'barrier_open',
    'pmsm_hosm_controller': 'pmsm_s1',
    'ra_pkm_controller': 'ra_pkm_s1',
    'feature_tracker': 'visual_servo_s1',
    'visual_servo_controller': 'visual_servo_s1',
    'parameter_estimator': 'identification_pmsm',
    'bag_recorder': None,
    'can_bridge': 'ra_pkm_s1_can',
    'excitation_source': 'identification_locked',
    'control_loop': 'ra_pkm_s1',
    'sim_drives': 'ra_pkm_s1_can_udp',
    'live_view': None,
}
#: The first DDS domain the measurements use; each executable takes the next one.
FIRST_DOMAIN_ID = 70
#: Seconds between two requests while none has been answered.
RESEND_S = 1.0
#: Seconds a node gets to answer before the measurement gives up.
TIMEOUT_S = 180.0
#: Seconds a node gets to exit after SIGINT before it is killed.
STOP_TIMEOUT_S = 15.0


def numba_cache_files(package_dir=None):
    """numba's cached kernels of the package: ``*.nbi`` / ``*.nbc`` under its ``__pycache__`` folders and under
    ``NUMBA_CACHE_DIR`` (when set, numba keeps them there instead)."""
    from robust_control_ros import jit
    roots = [Path(package_dir) if package_dir else Path(jit.__file__).resolve().parent]
    cache_dir = os.environ.get('NUMBA_CACHE_DIR') or jit.cache_dir()
    if cache_dir:
        roots.append(Path(cache_dir))
    found = []
    for root in roots:
        if root.is_dir():
            found.extend(p for pattern in ('*.nbi', '*.nbc') for p in root.rglob(pattern)
                         if root != roots[0] or '__pycache__' in p.parts)
    return sorted(set(found))


def clear_numba_cache(package_dir=None):
    """Delete numba's cached kernels of the package (see :func:`numba_cache_files`); return how many files."""
    files = numba_cache_files(package_dir)
    for path in files:
        path.unlink(missing_ok=True)
    return len(files)


def node_command(executable, namespace, scenario, workdir):
    """The command line that starts ``executable`` in ``namespace`` with ``scenario`` (None: the node's own
    defaults; the bag recorder gets a fresh output directory in ``workdir``)."""
    args = ['-r', f'__ns:=/{namespace}']
    if scenario is not None:
        args += ['-p', f'scenario:={scenario}']
    if executable == 'bag_recorder':
        args += ['-p', f'output:={Path(workdir) / "bag"}']
    if executable == 'live_view':
        args += ['-p', 'port:=0']             # a free port: never a live view the user has open
    if executable == 'sim_drives':            # a multicast group of this measurement only
        group = '.'.join(str(random.randint(1, 254)) for _ in range(3))
        args += ['-p', f'can.bus.channel:=239.{group}']
    return [sys.executable, '-m', f'robust_control_ros.nodes.{executable}', '--ros-args', *args]


def measure_startup(executable, scenario=None, domain_id=FIRST_DOMAIN_ID, timeout_s=TIMEOUT_S, cold=False,
                    env=None, when_listed=None):
    """Start ``executable`` and time its first answered ``~/get_parameters`` call.

    Parameters
    ----------
    executable : str
        A key of :data:`STARTUP_SCENARIOS`.
    scenario : str, optional
        The scenario it starts with; its entry of :data:`STARTUP_SCENARIOS` by default.
    domain_id : int
        The DDS domain of the node and the probe (confined to this host).
    timeout_s : float
        Seconds the node gets to answer.
    cold : bool
        Delete numba's cached kernels of the package first (:func:`clear_numba_cache`).
    env : dict, optional
        Variables added to the node's environment.
    when_listed : callable, optional
        Called once, when the service is discovered; what it returns is the row's ``when_listed``.

    Returns
    -------
    dict
        ``logged_s`` (start -> the node's first line of output: most nodes log one when they are built),
        ``discovered_s`` (start -> the service discovered), ``answered_s`` (start -> the first answer),
        ``gap_s`` (their difference), ``requests`` (how many were sent), ``error`` (None, or why there is no
        answer: the process ended, or ``timeout_s`` passed), ``when_listed``, ``cold`` and the ``scenario``.
    """
    import rclpy
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor

    scenario = STARTUP_SCENARIOS.get(executable) if scenario is None else scenario
    namespace = f'startup_{executable}'
    row = {'scenario': scenario, 'logged_s': None, 'discovered_s': None, 'answered_s': None, 'gap_s': None,
           'requests': 0, 'error': None, 'cold': cold, 'when_listed': None}
    if cold:
        clear_numba_cache()
    env = {**os.environ, **(env or {}), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'ROS_DOMAIN_ID': str(domain_id), 'PYTHONUNBUFFERED': '1'}
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    with tempfile.TemporaryDirectory(prefix='startup_') as workdir:
        log = open(Path(workdir) / 'node.log', 'w+')
        try:
            node = rclpy.create_node('startup_probe', context=context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            client = node.create_client(GetParameters, f'/{namespace}/{executable}/get_parameters')
            request = GetParameters.Request(names=['use_sim_time'])
            start = time.monotonic()
            process = subprocess.Popen(node_command(executable, namespace, scenario, workdir), env=env,
                                       stdout=log, stderr=subprocess.STDOUT, text=True)
            futures, last_sent = [], None
            try:
                while True:
                    now = time.monotonic()
                    if row['logged_s'] is None and os.fstat(log.fileno()).st_size:
                        row['logged_s'] = now - start
                    if any(f.done() and f.result() is not None for f in futures):
                        row['answered_s'] = now - start
                        break
                    if process.poll() is not None:
                        log.seek(0)
                        tail = log.read().strip().splitlines()[-3:]
                        row['error'] = f'exited with {process.returncode}: ' + ' / '.join(tail)
                        break
                    if now - start > timeout_s:
                        row['error'] = f'no answer within {timeout_s:g} s'
                        break
                    if row['discovered_s'] is None and client.service_is_ready():
                        row['discovered_s'] = now - start
                        if when_listed is not None:
                            row['when_listed'] = when_listed()
                    if row['discovered_s'] is not None and (last_sent is None or now - last_sent >= RESEND_S):
                        futures.append(client.call_async(request))
                        last_sent = now
                    executor.spin_once(timeout_sec=0.005)
            finally:
                _stop(process)
            row['requests'] = len(futures)
            if row['answered_s'] is not None and row['discovered_s'] is not None:
                row['gap_s'] = row['answered_s'] - row['discovered_s']
            executor.shutdown()
            node.destroy_node()
        finally:
            log.close()
            rclpy.try_shutdown(context=context)
    return row


def _stop(process):
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def startup_times(executables=None, cold=False, timeout_s=TIMEOUT_S):
    """:func:`measure_startup` for each executable (all of :data:`STARTUP_SCENARIOS` by default), one after the
    other, each on its own domain; ``{executable: row}``."""
    names = list(executables or STARTUP_SCENARIOS)
    return {name: measure_startup(name, domain_id=FIRST_DOMAIN_ID + i, timeout_s=timeout_s, cold=cold)
            for i, name in enumerate(names)}


def format_startup(rows):
    """The table of :func:`startup_times`, one line per executable."""
    lines = ['node start-up            scenario              logged [s]  listed [s]  answered [s]  deaf [s]']
    for name, r in rows.items():
        cells = ' '.join(f'{_seconds(r.get(key)):>{width}}' for key, width in
                         (('logged_s', 10), ('discovered_s', 11), ('answered_s', 13), ('gap_s', 9)))
        lines.append(f'  {name:<23} {r["scenario"] or "—":<21} {cells}'
                     + (f'  ({r["error"]})' if r.get('error') else ''))
    return '\n'.join(lines)


#: What :func:`warm_kernels` builds: (node class "module:Class", scenario); one plant and the controllers of each
#: system, whose construction compiles (or loads) the kernels they use.
WARM_NODES = (
    ('robust_control_ros.nodes.plant_simulator:PlantSimulator', 'barrier_open'),
    ('robust_control_ros.nodes.plant_simulator:PlantSimulator', 'pmsm_s1'),
    ('robust_control_ros.nodes.plant_simulator:PlantSimulator', 'ra_pkm_s1'),
    ('robust_control_ros.nodes.plant_simulator:PlantSimulator', 'visual_servo_s1'),
    ('robust_control_ros.nodes.plant_simulator:PlantSimulator', 'identification_locked'),
    ('robust_control_ros.nodes.barrier_controller:BarrierController', 'barrier_open'),
    ('robust_control_ros.nodes.pmsm_hosm_controller:PmsmHosmController', 'pmsm_s1'),
    ('robust_control_ros.nodes.ra_pkm_controller:RaPkmController', 'ra_pkm_s1'),
    ('robust_control_ros.nodes.feature_tracker:FeatureTracker', 'visual_servo_s1'),
    ('robust_control_ros.nodes.visual_servo_controller:VisualServoController', 'visual_servo_s1'),
    ('robust_control_ros.nodes.excitation_source:ExcitationSource', 'identification_pmsm'),
)


def warm_kernels(nodes=WARM_NODES, log=print):
    """Build each of ``nodes`` once in this process (DDS on this host only), so numba's disk cache holds the
    kernels they compile; every failure is logged and skipped.  Returns how many failed."""
    import importlib

    import rclpy
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    failed = 0
    for target, scenario in nodes:
        module, cls = target.split(':')
        start = time.monotonic()
        try:        # the nodes take the default context: one for each
            rclpy.init(args=['--ros-args', '-r', '__ns:=/warm', '-p', f'scenario:={scenario}'])
            getattr(importlib.import_module(module), cls)().destroy_node()
        except Exception as exc:  # one node that does not build must not stop the others (nor an install)
            failed += 1
            log(f'[warm] {cls} ({scenario}): not warmed: {type(exc).__name__}: {exc}')
        else:
            log(f'[warm] {cls} ({scenario}): {time.monotonic() - start:.1f} s')
        finally:
            rclpy.try_shutdown()
    return failed


def _seconds(value):
    return '—' if value is None else f'{value:.2f}'


def main(argv=None):
    """``python -m robust_control_ros.ros.startup_bench [--cold] [--json] [executable ...]``."""
    import argparse
    import json
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('executables', nargs='*', metavar='executable',
                        help=f'some of: {", ".join(STARTUP_SCENARIOS)} (default: all)')
    parser.add_argument('--cold', action='store_true', help="delete numba's cached kernels before each start")
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--warm', action='store_true', help="build each node once here: fill numba's disk cache")
    args = parser.parse_args(argv)
    if args.warm:
        start = time.monotonic()
        failed = warm_kernels()
        print(f'[warm] numba kernels {"cached" if not failed else f"cached but for {failed} node(s)"} in '
              f'{time.monotonic() - start:.0f} s')
        return 0
    unknown = sorted(set(args.executables) - set(STARTUP_SCENARIOS))
    if unknown:
        parser.error(f'unknown executable {unknown[0]!r}')
    rows = startup_times(args.executables or None, cold=args.cold)
    print(json.dumps(rows, indent=2) if args.json else format_startup(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
