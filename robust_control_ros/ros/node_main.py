"""Process entry point for every node: init, spin, and a quiet, clean exit on SIGINT/SIGTERM.

rclpy's own signal handlers are replaced by ours so that both signals end the process the
same way: the node's loop is asked to stop, the node is destroyed, the context shut down, and
the process exits with status 0 and no traceback.  A configuration error found while the node
is constructed (a parameter out of range, a malformed file) ends the process with status 2 and
a one-line message naming the offending field.

A node offers its services only once it can answer them: it is created with ``start_parameter_services=False``
and calls :func:`open_services` as the last step of its ``__init__``, after every warm-up (a compiled kernel
loaded or compiled, a spare copy of the controller run once).  A service that is listed is then answered as soon
as the executor spins, instead of a call timing out while the node is still being built.

Every node warns once at start when any host on the network can reach it: discovery not kept to this host and no
DDS Security (:func:`open_discovery_warning`).  The nodes then take their input streams from one expected publisher
only (:mod:`robust_control_ros.source_lock`), which is defence in depth, not access control.
"""
import os
import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.parameter_service import ParameterService
from rclpy.signals import SignalHandlerOptions

from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.executors import make_executor

__all__ = ['EXIT_CONFIG_ERROR', 'StopToken', 'HOST_ONLY_RANGES', 'open_discovery_warning', 'warn_open_discovery',
           'DEFERRED_SERVICES', 'open_services', 'run_node', 'main_for']

EXIT_CONFIG_ERROR = 2


class StopToken:
    """Set once by SIGINT/SIGTERM; loops poll it, and the executor is woken so a blocking spin returns."""

    def __init__(self):
        self._event = threading.Event()
        self._wake = None

    def attach(self, executor):
        """Wake ``executor`` (its ``wake()``: both rclpy executors have one) when a stop is requested."""
        self._wake = executor.wake

    def set(self, *_):
        self._event.set()
        if self._wake is not None:
            self._wake()

    def is_set(self):
        return self._event.is_set()

    def wait(self, timeout):
        return self._event.wait(timeout)


#: ``ROS_AUTOMATIC_DISCOVERY_RANGE`` values that keep discovery on this host.
HOST_ONLY_RANGES = ('LOCALHOST', 'OFF')


def open_discovery_warning(environ=None):
    """The warning a node logs at start when others on the network can publish to it, or None.

    Parameters
    ----------
    environ : mapping, optional
        The environment (default ``os.environ``).

    Returns
    -------
    str or None
        One line naming the variables, when discovery is not kept to the host (``ROS_AUTOMATIC_DISCOVERY_RANGE`` is
        set to neither ``LOCALHOST`` nor ``OFF``, or it is unset and ``ROS_LOCALHOST_ONLY`` is not ``1``) and
        ``ROS_SECURITY_ENABLE`` is not ``true``; None otherwise.
    """
    env = os.environ if environ is None else environ
    discovery = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').strip().upper()
    localhost_only = env.get('ROS_LOCALHOST_ONLY', '').strip()
    security = env.get('ROS_SECURITY_ENABLE', '').strip().lower()
    # the range, where it is set, is what the middleware obeys; ROS_LOCALHOST_ONLY only where it is not
    host_only = discovery in HOST_ONLY_RANGES if discovery else localhost_only == '1'
    if host_only or security == 'true':
        return None
    return (f'any host on the network can publish to this node: ROS_AUTOMATIC_DISCOVERY_RANGE='
            f'{discovery or "(unset)"}, ROS_LOCALHOST_ONLY={localhost_only or "(unset)"}, ROS_SECURITY_ENABLE='
            f'{security or "(unset)"}; set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, or enable DDS Security '
            f'(SROS2) on a network (each input is still taken from one publisher only)')


def warn_open_discovery(node, environ=None):
    """Log :func:`open_discovery_warning` on ``node``'s logger once, if there is one; return it (or None)."""
    text = open_discovery_warning(environ)
    if text is not None:
        node.get_logger().warning(text)
    return text


#: Keyword arguments of ``rclpy.node.Node`` for a node that opens its services with :func:`open_services`.
DEFERRED_SERVICES = {'start_parameter_services': False}


def open_services(node, services=(), hold=False):
    """Create ``node``'s services and its parameter services (``get_parameters``, ...) now.

    Parameters
    ----------
    node : rclpy.node.Node
        Created with :data:`DEFERRED_SERVICES`, with its warm-ups done: a service must not be listed while the node
        still compiles or loads a kernel.
    services : sequence of (type, name, callback)
        The node's own services.
    hold : bool
        Keep them for a later ``open_services(node)`` instead: a node hosted by another one (a composed loop)
        that is built further after this node is.
    """
    pending = [*getattr(node, '_pending_services', ()), *services]
    node._pending_services = pending if hold else []
    if hold:
        return
    for srv_type, name, callback in pending:
        node.create_service(srv_type, name, callback)
    started = getattr(node, 'parameter_service', None) or getattr(node, '_parameter_service', None)
    if started is None:         # rclpy keeps its own as ``_parameter_service`` when the node started them
        node.parameter_service = ParameterService(node)


def run_node(node_factory, args=None):
    """Construct a node, run it until SIGINT/SIGTERM, and exit cleanly.

    Parameters
    ----------
    node_factory : callable
        Returns the node.  If the node has a method ``run(executor, stop)`` it is called
        (nodes with their own fixed-rate loop); otherwise the executor spins until stopped.
    args : list of str, optional
        Command-line arguments (``--ros-args ...``); defaults to ``sys.argv``.

    Returns
    -------
    int
        Process exit status: 0 on a signal-requested stop, 2 on a configuration error.
    """
    stop = StopToken()
    signal.signal(signal.SIGINT, stop.set)
    signal.signal(signal.SIGTERM, stop.set)
    rclpy.init(args=args if args is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    status = 0
    try:
        try:
            node = node_factory()
        except ConfigError as exc:
            print(f'[{_name_of(node_factory)}] configuration error: {exc}', file=sys.stderr, flush=True)
            return EXIT_CONFIG_ERROR
        warn_open_discovery(node)
        executor = make_executor()
        executor.add_node(node)
        for hosted in getattr(node, 'hosted_nodes', ()):
            executor.add_node(hosted)
        stop.attach(executor)
        runner = getattr(node, 'run', None)
        if runner is not None:
            runner(executor, stop)
        else:
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            for each in (node, *getattr(node, 'hosted_nodes', ())):
                close = getattr(each, 'close', None)
                if close is not None:
                    close()
                each.destroy_node()
        rclpy.try_shutdown()
    return status


def main_for(node_factory):
    """Return a ``main()`` suitable for a console-script entry point."""
    def main(args=None):
        sys.exit(run_node(node_factory, args))
    return main


def _name_of(factory):
    return getattr(factory, '__name__', 'node')
