"""Periodic ``/diagnostics`` report of a node: loop timing, input watchdogs, fault counters.

Every node says on ``/diagnostics`` how well it keeps its period, whether its inputs are alive
and which bad inputs it refused (ARCHITECTURE.md, "Timing" and "Safety and bad input"), so a user
sees in ``rqt_runtime_monitor`` or a bag what the log alone would bury.
"""
import inspect
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from robust_control_ros.errors import ConfigError
from robust_control_ros.source_lock import SourceLock

__all__ = ['OK', 'WARN', 'ERROR', 'LEVEL_BYTES', 'DIAGNOSTICS_TOPIC', 'UNKNOWN_NODE_NAME', 'format_value',
           'DiagnosticsReporter', 'message_gid', 'scenario_peers', 'locked_subscription']

OK = 0
WARN = 1
ERROR = 2
#: DiagnosticStatus.level byte of each of our levels.
LEVEL_BYTES = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN, ERROR: DiagnosticStatus.ERROR}

#: Diagnostics topic; absolute so that a node in a namespace still reports to the aggregator.
DIAGNOSTICS_TOPIC = '/diagnostics'
#: The node name the ROS graph gives an endpoint whose node it has not discovered yet.
UNKNOWN_NODE_NAME = '_NODE_NAME_UNKNOWN_'


def format_value(value):
    """Return the text of a diagnostic value: integers without a decimal point, floats to 6 digits."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isfinite(value) and value == int(value) and abs(value) < 1e15:
            return str(int(value))
        return f'{value:.6g}'
    return str(value)


class DiagnosticsReporter:
    """Publish one ``DiagnosticStatus`` of a node on ``/diagnostics`` once per period.

    Parameters
    ----------
    node : rclpy.node.Node
        Node that owns the publisher and the timer; its logger receives fault messages.
    name : str
        What the status describes (e.g. ``'control loop'``); the status is named
        ``'<node name>: <name>'``.
    period_s : float, optional
        Reporting period in seconds (default 1 s, the rate diagnostic aggregators expect).
    hardware_id : str, optional
        ``DiagnosticStatus.hardware_id`` (e.g. the CAN node id of a drive).
    now_fn : callable, optional
        Clock (seconds) the watchdogs are evaluated with; default :func:`time.monotonic`, the
        watchdog's own default, so nodes can feed watchdogs with ``wd.feed()``.
    log_throttle_s : float, optional
        A fault key is logged at most once per this many seconds (default 1 s); suppressed
        repetitions are counted and mentioned in the next log line.

    Raises
    ------
    ConfigError
        If ``period_s`` is not a finite positive number.

    Notes
    -----
    Level rule, evaluated at each report over the period since the previous one:

    - ERROR if a watchdog is stale now and was already stale at the previous report (an input
      missing for a whole reporting period), or a fault was reported with ``level=ERROR``;
    - WARN if a fault was reported, a watchdog tripped (even if its input came back), or a
      watchdog is stale for the first report;
    - OK otherwise.

    The message is that of the most severe cause (the last fault message for faults).  Values
    published as KeyValues: ``<loop>.<stat>`` for every :meth:`add_loop` (see
    :meth:`LoopStats.snapshot <robust_control_ros.ros.timing.LoopStats.snapshot>`),
    ``<watchdog>.stale`` / ``.trips`` / ``.age_s`` for every :meth:`add_watchdog`,
    ``fault.<key>`` (cumulative count) and ``last_fault`` for faults, the values of every
    :meth:`add_source_lock` (``<stream>.publisher``, ``.refused``, ``.refused_from``, ...; WARN once it has
    refused a message), and every :meth:`set_value`.
    """

    def __init__(self, node, name, *, period_s=1.0, hardware_id='', now_fn=time.monotonic,
                 log_throttle_s=1.0):
        try:
            period = float(period_s)
        except (TypeError, ValueError):
            period = math.nan
        if not math.isfinite(period) or period <= 0.0:
            raise ConfigError('period_s', f'diagnostics period must be a finite number of seconds > 0, '
                                          f'got {period_s!r}')
        self._node = node
        self.status_name = f'{node.get_name()}: {name}'
        self.hardware_id = str(hardware_id)
        self._now = now_fn
        self._log_throttle_s = float(log_throttle_s)
        self._loops = {}
        self._watchdogs = []
        self._locks = []
        self._values = {}
        self._fault_counts = {}
        self._last_fault = ''
        self._last_log = {}
        self._suppressed = {}
        self._period_level = OK
        self._period_message = ''
        self._was_stale = {}
        self._trips_at_report = {}
        self._publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._timer = node.create_timer(period, self._on_timer)

    def add_loop(self, name, stats):
        """Report the :class:`~robust_control_ros.ros.timing.LoopStats` ``stats`` as ``<name>.*``."""
        self._loops[str(name)] = stats

    def add_watchdog(self, watchdog):
        """Report an :class:`~robust_control_ros.ros.watchdog.InputWatchdog` and let it raise the level."""
        self._watchdogs.append(watchdog)
        self._was_stale[id(watchdog)] = False
        self._trips_at_report[id(watchdog)] = watchdog.trips

    def add_source_lock(self, lock):
        """Report a :class:`~robust_control_ros.source_lock.SourceLock`: its values, ``fault.foreign_<name>`` (the
        messages refused in all) and, once it has refused one, a WARN naming the foreign publishers in every report
        (the refusals of the period, else those since the start)."""
        self._locks.append(lock)

    def set_value(self, key, value):
        """Publish ``key = value`` in every following report (numbers formatted by :func:`format_value`)."""
        self._values[str(key)] = value

    def fault(self, key, message, *, level=WARN):
        """Count a refused input or other fault, log it (throttled per key), raise the next report's level.

        Parameters
        ----------
        key : str
            Fault class, e.g. ``'command_nan'``; published as ``fault.<key>`` (cumulative count).
        message : str
            Human-readable cause, e.g. ``'command[1] is NaN; holding zero duty'``.
        level : int, optional
            ``WARN`` (default) or ``ERROR``: the least level of the next report.
        """
        key = str(key)
        self._fault_counts[key] = self._fault_counts.get(key, 0) + 1
        self._last_fault = str(message)
        if level >= self._period_level:
            self._period_level = max(int(level), WARN)
            self._period_message = self._last_fault
        now = time.monotonic()
        last = self._last_log.get(key)
        if last is None or now - last >= self._log_throttle_s:
            suppressed = self._suppressed.pop(key, 0)
            suffix = f' (+{suppressed} more since the last log line)' if suppressed else ''
            logger = self._node.get_logger()
            # rclpy refuses one call site that logs at two severities: one line each
            if level >= ERROR:
                logger.error(f'{key}: {message}{suffix}')
            else:
                logger.warning(f'{key}: {message}{suffix}')
            self._last_log[key] = now
        else:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1

    @property
    def fault_counts(self):
        """Cumulative fault count per key (a copy)."""
        return dict(self._fault_counts)

    def status(self):
        """Return the ``DiagnosticStatus`` for the period so far, and close that period.

        Returns
        -------
        diagnostic_msgs.msg.DiagnosticStatus
        """
        level, message = self._period_level, self._period_message
        now = self._now()
        values = []
        for loop_name, stats in self._loops.items():
            for key, value in stats.snapshot().items():
                values.append(KeyValue(key=f'{loop_name}.{key}', value=format_value(value)))
        for wd in self._watchdogs:
            stale = wd.is_stale(now)
            wid = id(wd)
            tripped = wd.trips > self._trips_at_report[wid]
            if stale and self._was_stale[wid]:
                age = wd.age(now)
                why = 'no message yet' if math.isinf(age) else f'no message for {age:.3g} s'
                level, message = ERROR, f'input {wd.name!r} stale: {why}'
            elif (stale or tripped) and level < WARN:
                level = WARN
                new_trips = wd.trips - self._trips_at_report[wid]
                message = (f'input {wd.name!r} stale' if stale
                           else f'input {wd.name!r} went stale {new_trips} time(s) since the last report')
            self._was_stale[wid] = stale
            self._trips_at_report[wid] = wd.trips
            values.append(KeyValue(key=f'{wd.name}.stale', value=format_value(stale)))
            values.append(KeyValue(key=f'{wd.name}.trips', value=format_value(wd.trips)))
            values.append(KeyValue(key=f'{wd.name}.age_s', value=format_value(wd.age(now))))
        for lock in self._locks:
            report = lock.report()
            for warn, text in report.notices:
                if warn:        # rclpy refuses one call site that logs at two severities: one line each
                    self._node.get_logger().warning(text)
                else:
                    self._node.get_logger().info(text)
            if lock.refused_total:
                self._fault_counts[f'foreign_{lock.name}'] = lock.refused_total
            if report.new_refusals:
                self._last_fault = report.message
            if report.message and level < WARN:
                level, message = WARN, report.message
            values.extend(KeyValue(key=k, value=format_value(v)) for k, v in report.values.items())
        for key, count in sorted(self._fault_counts.items()):
            values.append(KeyValue(key=f'fault.{key}', value=format_value(count)))
        if self._fault_counts:
            values.append(KeyValue(key='last_fault', value=self._last_fault))
        for key, value in self._values.items():
            values.append(KeyValue(key=key, value=format_value(value)))
        # the status name is the node's own ('plant_simulator: plant'): this says which run's node it is
        values.append(KeyValue(key='node', value=self._node.get_fully_qualified_name()))
        self._period_level, self._period_message = OK, ''
        return DiagnosticStatus(level=LEVEL_BYTES[level], name=self.status_name,
                                message=message or 'ok', hardware_id=self.hardware_id,
                                values=values)

    def publish_now(self):
        """Publish a report at once (and close the period); returns the published ``DiagnosticArray``."""
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [self.status()]
        self._publisher.publish(msg)
        return msg

    def publish_final(self, timeout_s=0.5):
        """Publish a last report (a node that stops) and wait up to ``timeout_s`` until readers have it."""
        self.publish_now()
        try:
            from rclpy.duration import Duration
            self._publisher.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))
        except Exception:  # an rclpy without it, or a context already going down: the report was sent
            pass

    def _on_timer(self):
        self.publish_now()

    def destroy(self):
        """Remove the timer and the publisher from the node."""
        self._node.destroy_timer(self._timer)
        self._node.destroy_publisher(self._publisher)


def message_gid(info):
    """The publisher GID (bytes) in rclpy's ``MessageInfo``, or None where the middleware gives none."""
    gid = (info or {}).get('publisher_gid')
    return None if not gid else bytes(gid['data'])


def scenario_peers(node, scenario):
    """The names of ``scenario``'s nodes other than ``node``: the publishers its inputs are expected from."""
    return [name for name in scenario.nodes if name != node.get_name()]


def locked_subscription(node, reporter, msg_type, topic, callback, qos, expected_nodes, *, raw=False):
    """Subscribe ``callback`` to ``topic`` through a :class:`~robust_control_ros.source_lock.SourceLock`.

    ``callback(msg)`` gets the messages of the publisher the lock takes only; the others are counted by the lock,
    which ``reporter`` reports (:meth:`DiagnosticsReporter.add_source_lock`).

    Parameters
    ----------
    node : rclpy.node.Node
        Owns the subscription; asks the ROS graph for the topic's publishers (``get_publishers_info_by_topic``).
    reporter : DiagnosticsReporter
        Publishes the lock's figures.
    msg_type, topic, callback, qos, raw
        As for ``Node.create_subscription``; a relative ``topic`` is resolved in the node's namespace.  The lock is
        named as ``topic`` in the reports (``commands.refused``, ``fault.foreign_commands``).
    expected_nodes : iterable of str
        Names of the nodes expected to publish it, in ``node``'s namespace (e.g. ``['barrier_controller']``).

    Returns
    -------
    robust_control_ros.source_lock.SourceLock
    """
    stream = node.resolve_topic_name(topic)
    namespace = node.get_namespace().rstrip('/')
    expected = [f'{namespace}/{n}' for n in expected_nodes]

    def graph():
        return [(None if i.node_name == UNKNOWN_NODE_NAME else f'{i.node_namespace.rstrip("/")}/{i.node_name}',
                 bytes(i.endpoint_gid))
                for i in node.get_publishers_info_by_topic(stream)]

    lock = SourceLock(topic.rsplit('/', 1)[-1], stream, expected, graph)
    reporter.add_source_lock(lock)
    node.create_subscription(msg_type, topic, _LockedCallback(lock, callback), qos, raw=raw)
    return lock


class _LockedCallback:
    """A subscription callback that takes the message and its ``MessageInfo`` and passes on the lock's messages.

    rclpy hands the ``MessageInfo`` to a callback whose signature takes two arguments.  Its plain executor calls
    ``callback(msg, info)``; the events executor of rclpy 9.1 calls ``callback((msg, info))``: both are taken.
    """
    __signature__ = inspect.Signature([inspect.Parameter('msg', inspect.Parameter.POSITIONAL_ONLY),
                                       inspect.Parameter('info', inspect.Parameter.POSITIONAL_ONLY)])

    def __init__(self, lock, callback):
        self._admit = lock.admit
        self._callback = callback

    def __call__(self, *args):
        msg, info = args if len(args) == 2 else args[0]
        if self._admit(message_gid(info)):
            self._callback(msg)
