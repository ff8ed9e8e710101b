"""The composed control loop: plant (or bridge) and controller nodes in one process, one fixed-rate loop.

In separate execution every period crosses DDS twice between processes (measurement, then command), which holds
real time only up to a few hundred hertz.  Here, as in a ros2_control controller manager, one loop that this
process owns calls, each period: read (the plant's measurement of t_k) -> update (the controller's law) -> write
(the plant integrates [t_k, t_k + T) with that command).  No message crosses DDS inside the loop.

The nodes keep their names, services, parameters and topics.  Their outputs go to observers in batches
(:class:`SampleBatch`, :class:`JointStateBatch`): every sample is sent, ``batch_size`` per message, and the loop
sends at most one message per period, so a period's work stays bounded.  The layout is documented in
docs/interfaces.md ("Batched samples").

An executor thread (on the other CPUs) serves services, parameter requests and the diagnostics timers.  Whatever
such a callback wants to change in the loop's objects it hands to :meth:`ComposedLoop.at_boundary`: the loop runs
it between two periods and the callback answers with the result, so a start, a stop or a gain change takes
effect at a period boundary and never in the middle of an update.

The plant simulator is the clock, as in separate execution: each tick integrates one period and is stamped with
plant time, so a missed deadline delays the plant (``realtime_factor`` below 1) and never lengthens a period.
"""
import array
import collections
import math
import os
import sys
import threading
import time

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from robust_control_ros.records import SAMPLES_LABEL
from robust_control_ros.ros.conversions import ns_to_stamp
from robust_control_ros.ros.timing import FixedRateLoop, LoopStats

#: Outputs are queued 10 deep, as in separate execution: a recorder that falls behind for a moment loses nothing.
PUBLISH_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
#: Messages per second and topic a composed loop aims at: above it samples travel in batches.
MAX_MESSAGE_RATE_HZ = 20.0
#: How long a service or parameter callback waits for the loop to take its request, s.
BOUNDARY_TIMEOUT_S = 2.0
#: GIL switch interval while the loop runs, s: a callback in the executor thread gives the loop back its
#: interpreter within this time (Python's default, 5 ms, is 40 periods at 8 kHz).
SWITCH_INTERVAL_S = 50e-6


def batch_size_for(period_s):
    """Samples per message at the loop period ``period_s``: 1 up to :data:`MAX_MESSAGE_RATE_HZ`, then more."""
    return max(1, int(math.ceil(1.0 / (float(period_s) * MAX_MESSAGE_RATE_HZ) - 1e-9)))


class SampleBatch:
    """The samples of one labelled ``Float64MultiArray`` topic, sent ``size`` per message.

    Parameters
    ----------
    publisher : rclpy.publisher.Publisher
    labels : sequence of str
        One label per entry of a sample.
    size : int
        Samples per message; 1 sends each sample as the one-dimensional labelled vector of separate execution.

    Notes
    -----
    A batch of n samples of m entries has two layout dimensions: ``dim[0]`` labelled ``samples`` (size n,
    stride n·m) and ``dim[1]`` labelled with the comma-separated entry labels (size m, stride m); ``data`` is
    row-major, sample after sample.  :func:`robust_control_ros.records.multiarray_rows` reads both forms.
    """

    def __init__(self, publisher, labels, size):
        self.publisher = publisher
        self.labels = ','.join(labels)
        self.width = len(labels)
        self.size = int(size)
        self._data = array.array('d')
        self.count = 0
        self.sent = 0

    def add(self, values):
        """Append one sample (``width`` numbers)."""
        self._data.extend(values)
        self.count += 1

    @property
    def ready(self):
        """A whole message's samples are waiting."""
        return self.count >= self.size

    def take(self):
        """The waiting samples ``(count, data)``, handed over for :meth:`send`; the batch starts anew."""
        taken = (self.count, self._data)
        self._data = array.array('d')
        self.count = 0
        return taken

    def send(self, taken):
        """Publish samples taken by :meth:`take` (nothing if none)."""
        count, data = taken
        if not count:
            return
        msg = Float64MultiArray()
        if self.size == 1 and count == 1:
            msg.layout.dim = [MultiArrayDimension(label=self.labels, size=self.width, stride=self.width)]
        else:
            msg.layout.dim = [MultiArrayDimension(label=SAMPLES_LABEL, size=count, stride=count * self.width),
                              MultiArrayDimension(label=self.labels, size=self.width, stride=self.width)]
        msg.data = data
        self.publisher.publish(msg)
        self.sent += count

    def flush(self):
        """Send the waiting samples now (nothing if none)."""
        self.send(self.take())


class JointStateBatch:
    """The samples of a ``sensor_msgs/JointState`` topic, sent ``size`` per message.

    Parameters
    ----------
    publisher : rclpy.publisher.Publisher
    names : sequence of str
        The joints of one sample.
    size : int
        Samples per message; 1 sends each sample as its own message, as in separate execution.
    period_ns : int
        Loop period, ns: sample i of a batch is stamped ``header.stamp + i·period``.

    Notes
    -----
    A batch of n samples repeats ``name`` n times, sample after sample, with ``position`` (and ``velocity`` /
    ``effort`` where the plant measures them) in the same order; ``header.stamp`` is the first sample's.
    """

    def __init__(self, publisher, names, size, period_ns):
        self.publisher = publisher
        self.names = list(names)
        self.size = int(size)
        self.period_ns = int(period_ns)
        self._stamp_ns = None
        self._position = array.array('d')
        self._velocity = array.array('d')
        self.count = 0
        self.sent = 0

    def add(self, stamp_ns, position, velocity=()):
        """Append the sample measured at ``stamp_ns``."""
        if self._stamp_ns is None:
            self._stamp_ns = stamp_ns
        self._position.extend(position)
        if velocity:
            self._velocity.extend(velocity)
        self.count += 1

    @property
    def ready(self):
        """A whole message's samples are waiting."""
        return self.count >= self.size

    def take(self):
        """The waiting samples, handed over for :meth:`send`; the batch starts anew."""
        taken = (self.count, self._stamp_ns, self._position, self._velocity)
        self._stamp_ns = None
        self._position = array.array('d')
        self._velocity = array.array('d')
        self.count = 0
        return taken

    def send(self, taken):
        """Publish samples taken by :meth:`take` (nothing if none)."""
        count, stamp_ns, position, velocity = taken
        if not count:
            return
        msg = JointState()
        msg.header.stamp = ns_to_stamp(stamp_ns)
        msg.name = self.names * count
        msg.position = position
        if len(velocity):
            msg.velocity = velocity
        self.publisher.publish(msg)
        self.sent += count

    def flush(self):
        """Send the waiting samples now (nothing if none)."""
        self.send(self.take())


class _Request:
    __slots__ = ('action', 'done', 'result', 'error')

    def __init__(self, action):
        self.action = action
        self.done = threading.Event()
        self.result = None
        self.error = None


class ComposedLoop:
    """One fixed-rate loop around a plant node and a controller node (see the module docstring).

    Parameters
    ----------
    period_s : float
        Loop period T, s (down to the 125 us of the PMSM chapter).
    stats : LoopStats, optional
        The loop's statistics (the plant node reports them on /diagnostics); created if omitted.

    Notes
    -----
    The plant node provides ``composed_read(stamp_ns) -> position`` (the measurement of t_k),
    ``composed_write(command, stamp_ns)`` (integrate the period with that command); the controller node
    ``composed_update(stamp_ns, position, now_s, clock_ns) -> command``.  Stamps are plant time: the ROS time of
    the first tick plus one period per tick.
    """

    def __init__(self, period_s, stats=None):
        self.period_s = float(period_s)
        self.stats = stats if stats is not None else LoopStats(self.period_s)
        self.period_ns = int(round(self.period_s * 1e9))
        self.batch_size = batch_size_for(self.period_s)
        self._batches = []
        self._next_batch = 0
        self._requests = collections.deque()
        self._running = False
        self._loop_thread = None
        self.loop = None

    # -- outputs ------------------------------------------------------------------------------------------------
    def batch(self, node, topic, labels):
        """A :class:`SampleBatch` publishing ``topic`` (under ``node``'s namespace) of this loop."""
        batch = SampleBatch(node.create_publisher(Float64MultiArray, topic, PUBLISH_QOS), labels, self.batch_size)
        self._batches.append(batch)
        return batch

    def joint_batch(self, node, topic, names):
        """A :class:`JointStateBatch` publishing ``topic`` of this loop."""
        batch = JointStateBatch(node.create_publisher(JointState, topic, PUBLISH_QOS), names, self.batch_size,
                                self.period_ns)
        self._batches.append(batch)
        return batch

    def _send_one(self):
        """After a tick: send at most one full batch, the topics in turn, so a period carries one publish at most.

        The publish runs in the loop's thread: in a thread of its own it would hold the interpreter lock for the
        publish (rclpy keeps it) at moments the loop cannot choose, which cost more deadlines at 8 kHz than this.
        """
        batches = self._batches
        n = len(batches)
        for i in range(n):
            batch = batches[(self._next_batch + i) % n]
            if batch.ready:
                batch.flush()
                self._next_batch = (self._next_batch + i + 1) % n
                return

    def flush(self):
        """Send every waiting sample (the end of a run)."""
        for batch in self._batches:
            batch.flush()

    # -- requests from callbacks --------------------------------------------------------------------------------
    def at_boundary(self, action, timeout_s=BOUNDARY_TIMEOUT_S):
        """Run ``action()`` between two periods of the loop and return its result (raise what it raised).

        Called from the executor thread (a service or parameter callback).  When the loop is not running, or
        from the loop's own thread, the action runs at once.

        Raises
        ------
        TimeoutError
            If the loop did not reach a period boundary within ``timeout_s``.
        """
        if not self._running or threading.get_ident() == self._loop_thread:
            return action()
        request = _Request(action)
        self._requests.append(request)
        deadline = time.monotonic() + timeout_s
        while not request.done.wait(0.05):
            if not self._running:           # the loop ended meanwhile: nothing else serves requests now
                self._serve_requests()
            elif time.monotonic() > deadline:
                raise TimeoutError(f'the control loop did not reach a period boundary within {timeout_s:g} s')
        if request.error is not None:
            raise request.error
        return request.result

    def _serve_requests(self):
        requests = self._requests
        while requests:
            request = requests.popleft()
            try:
                request.result = request.action()
            except Exception as exc:  # handed back to the callback that asked
                request.error = exc
            request.done.set()

    # -- the loop -----------------------------------------------------------------------------------------------
    def run(self, plant, controller, executor, stop, clock_ns):
        """Run until ``stop`` is set; the executor is spun in a thread of its own meanwhile.

        Parameters
        ----------
        plant, controller : rclpy.node.Node
            The nodes of the loop (see the class notes).
        executor : rclpy.executors.Executor
            Holds both nodes (services, parameters, timers).
        stop : object with ``is_set()``
        clock_ns : callable
            ROS time now, ns (the plant node's clock): the stamp of deadline 0 and the controller's clock.
        """
        on_tick = self.make_tick(plant, controller, clock_ns)
        spinner = threading.Thread(target=self._spin, args=(executor, stop), name='composed-executor', daemon=True)
        self.loop = FixedRateLoop(self.period_s, on_tick, executor=None, stop=stop, stats=self.stats)
        previous_interval = sys.getswitchinterval()
        self._loop_thread = threading.get_ident()
        self._running = True
        spinner.start()
        try:
            sys.setswitchinterval(SWITCH_INTERVAL_S)
            self.loop.run()
        finally:
            sys.setswitchinterval(previous_interval)
            self._running = False
            self._serve_requests()          # answer whatever came in the last period
            spinner.join(timeout=1.0)
            self.flush()

    def make_tick(self, plant, controller, clock_ns):
        """The loop's ``on_tick(k, deadline_ns)``: read -> update -> write, one period of the plant.

        The plant is the clock, as in separate execution: the n-th tick is stamped with the ROS time of the first
        tick plus n periods, whatever deadlines the loop missed on the way, so the closed loop is the discrete
        loop of the batch runs exactly and a missed deadline costs wall-clock time (``realtime_factor``), not a
        longer period.  Tests call it directly to step the loop without a clock.
        """
        period = self.period_ns
        origin = []                                     # (ROS time of the first tick, its monotonic time)
        ticks = [0]
        read, update, write = plant.composed_read, controller.composed_update, plant.composed_write
        serve, send = self._serve_requests, self._send_one
        requests = self._requests
        monotonic_ns = time.monotonic_ns

        def on_tick(k, deadline_ns):
            if not origin:
                mono = monotonic_ns()
                origin.append((clock_ns(), mono))
            ros0, mono0 = origin[0]
            if requests:
                serve()
            stamp = ros0 + ticks[0] * period
            ticks[0] += 1
            position = read(stamp)
            now = monotonic_ns()
            command = update(stamp, position, now * 1e-9, ros0 + (now - mono0))
            write(command, stamp)
            send()

        return on_tick

    def _spin(self, executor, stop):
        """The executor thread: callbacks on the CPUs the loop does not use."""
        _leave_loop_cpu()
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)


def _leave_loop_cpu():
    """Keep the calling thread off the CPU that :class:`FixedRateLoop` pins the loop to (the last one)."""
    try:
        cpus = os.sched_getaffinity(0)
        if len(cpus) > 1:
            os.sched_setaffinity(0, cpus - {max(cpus)})
    except (AttributeError, OSError):
        pass
