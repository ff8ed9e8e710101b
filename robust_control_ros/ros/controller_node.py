"""What every controller node shares: the ROS side of a controller supervisor.

A controller node (``barrier_controller``, ``pmsm_hosm_controller``, ``ra_pkm_controller``,
``visual_servo_controller``) adapts a plain supervisor object (``robust_control_ros.<system>.supervised``: the law,
the start gate, the plant-time clock, engagement, the watchdog decision and the safe output) to topics and
services.  :class:`ControllerNode` holds what they have in common:

* the scenario parameters (:func:`~robust_control_ros.ros.scenario_params.declare_scenario_parameters`) and the
  ``controller`` diagnostics;
* in separate execution the ``commands`` and ``controller_state`` publishers and the measurement subscription
  behind the source lock (one commander, :func:`~robust_control_ros.ros.diagnostics.locked_subscription`), with
  the QoS of :mod:`robust_control_ros.ros.qos`; in a composed loop the batched topics and the loop's faults
  (:class:`~robust_control_ros.ros.composed.ComposedLoop`);
* the measurement watchdog and its timer, which publishes the safe command when the supervisor says the input is
  stale; the loop statistics; the measurement latency window (stamp -> received, one DDS hop);
* the start / stop services, answered by the supervisor (:func:`~robust_control_ros.ros.composed.call_core`: the
  composed loop's copy between two ticks);
* :meth:`ControllerNode.answer`, which publishes one answer of the supervisor and keeps the figures.

A node subclasses it, builds its supervisor, calls :meth:`ControllerNode.wire`, and keeps only what is its own:
how it reads a measurement, its run-time parameters, its log line.
"""
import array
import math
import time

from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.ros.composed import call_core
from robust_control_ros.ros.conversions import to_multiarray
from robust_control_ros.ros.diagnostics import ERROR, WARN, DiagnosticsReporter, locked_subscription, scenario_peers
from robust_control_ros.ros.latency import LatencyWindow
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, open_services
from robust_control_ros.ros.qos import CONTROL_QOS, PUBLISH_QOS
from robust_control_ros.ros.scenario_params import declare_scenario_parameters
from robust_control_ros.ros.timing import LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog

__all__ = ['ControllerNode']


class ControllerNode(Node):
    """Base of the controller nodes (module docstring).

    Parameters
    ----------
    name : str
        The node's name, and its key in the scenario's node parameters.
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The loop of a composed run (the loop process runs the supervisor; this node forwards services and parameter
        changes to it and publishes its outputs), or None: a node of its own on topics.
    read_only_prefixes : tuple of str
        Parameters under these prefixes cannot change at run time.

    Attributes
    ----------
    scenario, parameter_values
        What :func:`~robust_control_ros.ros.scenario_params.declare_scenario_parameters` gave.
    diagnostics : DiagnosticsReporter
    """

    #: The measurement topic (a ``sensor_msgs/JointState``).
    INPUT = 'joint_states'
    #: Labels of the ``commands`` and ``controller_state`` rows (``robust_control_ros.<system>.topics``).
    COMMAND_LABELS = ()
    STATE_LABELS = ()
    #: The command published when the measurements stop (the supervisor's safe output).
    SAFE = ()
    #: Answers between two refreshes of the status values (latency, the supervisor's own).
    STATUS_EVERY = 100

    def __init__(self, name, composed=None, read_only_prefixes=('params.',)):
        super().__init__(name, **DEFERRED_SERVICES)
        self.scenario, self.parameter_values = declare_scenario_parameters(self, name,
                                                                           read_only_prefixes=read_only_prefixes)
        self.composed = composed
        self.diagnostics = DiagnosticsReporter(self, 'controller')
        self.source_lock = None
        self._answers = 0

    def wire(self, supervisor, period, timeout, on_measurement, services, watchdog_period=None, on_status=None):
        """Topics, watchdog, statistics and services around ``supervisor``.

        Parameters
        ----------
        supervisor : object
            The supervisor (``sample``, ``check_stale``, ``active``, the services' methods).
        period : float
            The control period, s (loop statistics).
        timeout : float
            The measurement watchdog's timeout, s.
        on_measurement : callable
            The subscription callback of :attr:`INPUT` (separate execution only).
        services : sequence of (str, callable)
            ``(name, handler(request, response))`` of the node's ``std_srvs/Trigger`` services.
        watchdog_period : float, optional
            How often the watchdog is checked, s (default ``timeout / 2``).
        on_status : callable, optional
            ``on_status(values)`` with the composed loop's status values of the supervisor.
        """
        self.supervisor = supervisor
        composed = self.composed
        if composed is None:
            self.command_pub = self.create_publisher(Float64MultiArray, 'commands', PUBLISH_QOS)
            self.state_pub = self.create_publisher(Float64MultiArray, 'controller_state', PUBLISH_QOS)
            self.source_lock = locked_subscription(self, self.diagnostics, self.input_type(), self.INPUT,
                                                   on_measurement, CONTROL_QOS, scenario_peers(self, self.scenario))
        else:
            composed.batch(self, 'commands', self.COMMAND_LABELS)
            composed.batch(self, 'controller_state', self.STATE_LABELS)
            composed.attach('controller', self.diagnostics, on_status=on_status)
        self.watchdog = InputWatchdog(self.INPUT, timeout, armed=False)
        self.stats = LoopStats(period) if composed is None else composed.stats
        self.diagnostics.add_loop('loop', self.stats)
        self.latency = LatencyWindow()
        if composed is None:
            self.diagnostics.add_watchdog(self.watchdog)
            self.create_timer(watchdog_period or timeout / 2.0, self.check_watchdog)
        # one message object per topic, refilled each sample: the layout (labels) never changes
        self._command_msg = to_multiarray(list(self.SAFE), self.COMMAND_LABELS)
        self._state_msg = to_multiarray([math.nan] * len(self.STATE_LABELS), self.STATE_LABELS)
        open_services(self, tuple((Trigger, name, handler) for name, handler in services), hold=composed is not None)

    @staticmethod
    def input_type():
        """The message type of :attr:`INPUT`."""
        from sensor_msgs.msg import JointState
        return JointState

    @property
    def active(self):
        """Whether the supervisor is running a manoeuvre."""
        return self.supervisor.active

    def report_fault(self, key, text, error):
        """The supervisor's fault callback: a fault of this node's diagnostics (ERROR or WARN)."""
        self.diagnostics.fault(key, text, level=ERROR if error else WARN)

    def call_supervisor(self, method, *args):
        """``method(*args)`` of the supervisor: this node's, or the composed loop's between two ticks."""
        return call_core(self.composed, self.supervisor, 'controller', method, *args)

    # -- services ----------------------------------------------------------------------------------------------
    def start_service(self, method, response):
        """A start-like service (``~/start``, ``~/open``): a new run, so the measurements' publisher is chosen anew;
        the supervisor's ``(success, message)``."""
        if self.source_lock is not None:
            self.source_lock.reset()
        try:
            response.success, response.message = self.call_supervisor(method)
        except (TimeoutError, RuntimeError) as exc:
            response.success, response.message = False, str(exc)
        return response

    def stop_service(self, method, response, stopped, idle, success=True):
        """A stop-like service: the supervisor's ``method`` says whether it was active; ``stopped`` or ``idle`` is
        the answer's message."""
        try:
            was = self.call_supervisor(method)
        except (TimeoutError, RuntimeError) as exc:
            response.success, response.message = False, str(exc)
            return response
        response.success = success
        response.message = stopped if was else idle
        return response

    # -- the sample --------------------------------------------------------------------------------------------
    def answer(self, answer, wake_ns, now, latency_ns=None, rejected=None, record=True):
        """Publish one answer ``(command, row)`` of the supervisor (None: not answered) and keep the figures.

        Parameters
        ----------
        wake_ns : int
            ``time.monotonic_ns()`` when the measurement came.
        now : float
            ``time.monotonic()`` then (the watchdog is fed with it).
        latency_ns : int, optional
            Receive time minus the measurement's stamp, ns.
        rejected : object, optional
            Why the measurement was refused (the watchdog is not fed), or None.
        record : bool
            Count the sample in the loop statistics.
        """
        if answer is None:
            return
        if rejected is None:
            self.watchdog.feed(now)
            if latency_ns is not None:
                self.latency.add(latency_ns)
        command, row = answer
        self._command_msg.data = array.array('d', command)
        self.command_pub.publish(self._command_msg)
        self._state_msg.data = array.array('d', row)
        self.state_pub.publish(self._state_msg)
        if record:
            self.stats.record(wake_ns, wake_ns, time.monotonic_ns())
        self._answers += 1
        if self._answers % self.STATUS_EVERY == 0:
            self.refresh_status()

    def refresh_status(self):
        """The status values: the measurement latency (subclasses add the supervisor's own)."""
        if self.latency.count:
            for key, value in self.latency.snapshot('measurement_latency').items():
                self.diagnostics.set_value(key, value)

    def check_watchdog(self):
        """The watchdog timer: the safe command when the supervisor finds the measurements stale."""
        if not self.supervisor.check_stale(time.monotonic()):
            return
        self.watchdog.is_stale(time.monotonic())   # count the trip
        self._command_msg.data = array.array('d', self.SAFE)
        self.command_pub.publish(self._command_msg)
        self.on_stale()

    def on_stale(self):
        """After the safe command of a stale input (a subclass may publish more)."""
