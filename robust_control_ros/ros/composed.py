"""The composed control loop: a scenario's plant and controller in one fixed-rate loop, with no DDS hop inside it.

In separate execution every period crosses DDS twice between processes (measurement, then command), which holds
real time only up to a few hundred hertz.  Here, as in a ros2_control controller manager, one loop calls, each
period: read (the plant's measurement of t_k) -> update (the controller's law) -> write (the plant integrates
[t_k, t_k + T) with that command).

The loop runs in a process of its own with the plain cores (:mod:`robust_control_ros.ros.loop_worker`, no rclpy),
beside the ``control_loop`` process that hosts the nodes: Python runs one thread of a process at a time, and an
rclpy publish, a service or a diagnostics report in the loop's process held it for 15-200 us, several 8 kHz
periods.  The nodes keep their names, services, parameters and topics:

* outputs: the loop sends every sample through a pipe, ``batch_size`` per frame; this process publishes them in
  batches of the same size (:class:`SampleBatch`, :class:`JointStateBatch`; docs/interfaces.md, "Batched
  samples"), so nothing is dropped;
* services and parameters: a callback hands its change to the loop (:meth:`ComposedLoop.call`), which applies it
  between two ticks and answers with the result, so a start, a stop or a gain change takes effect at a period
  boundary and never in the middle of an update;
* timing and faults: every tick's (deadline, wake, done) comes back into the nodes' :class:`LoopStats`, every
  fault into their /diagnostics.

The plant simulator is the clock, as in separate execution: each tick integrates one period and is stamped with
plant time, so a missed deadline delays the plant (``realtime_factor`` below 1) and never lengthens a period.
"""
import array
import math
import os
import pickle
import threading
import time

import numpy as np

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from robust_control_ros.records import SAMPLES_LABEL
from robust_control_ros.ros.conversions import ns_to_stamp
from robust_control_ros.ros.diagnostics import ERROR, WARN
from robust_control_ros.ros.loop_worker import samples_of
from robust_control_ros.ros.qos import PUBLISH_QOS
from robust_control_ros.ros.timing import LoopStats

__all__ = ['MAX_MESSAGE_RATE_HZ', 'BOUNDARY_TIMEOUT_S', 'STARTUP_TIMEOUT_S', 'batch_size_for', 'SampleBatch',
           'JointStateBatch', 'ComposedLoop', 'call_core', 'request_plant_reset', 'answer_plant_reset', 'OffTheLoopCpu']

#: Messages per second and topic a composed loop aims at: above it samples travel in batches.
MAX_MESSAGE_RATE_HZ = 100.0
#: How long a service or parameter callback waits for the loop to answer its request, s.
BOUNDARY_TIMEOUT_S = 2.0
#: How long a request made before the loop process runs waits for it to start (a spawned interpreter that
#: imports numpy and the cores: seconds on a busy machine), s, before its own :data:`BOUNDARY_TIMEOUT_S`.
STARTUP_TIMEOUT_S = 60.0


def batch_size_for(period_s):
    """Samples per message at the loop period ``period_s``: 1 up to :data:`MAX_MESSAGE_RATE_HZ`, then more."""
    return max(1, int(math.ceil(1.0 / (float(period_s) * MAX_MESSAGE_RATE_HZ) - 1e-9)))


class SampleBatch:
    """The samples of one labelled ``Float64MultiArray`` topic, published as the loop sends them (``size`` per
    message).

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

    def send(self, taken):
        """Publish ``(count, data)``: ``count`` samples of ``width`` numbers each, as the loop sent them."""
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


class JointStateBatch:
    """The samples of a ``sensor_msgs/JointState`` topic, published as the loop sends them.

    Parameters
    ----------
    publisher : rclpy.publisher.Publisher
    names : sequence of str
        The joints of one sample.
    fields : tuple of str, optional
        What a sample holds per joint, of ``position``, ``velocity``, ``effort`` (default position only).

    Notes
    -----
    A batch of n samples repeats ``name`` n times, sample after sample, with each field in the same order;
    ``header.stamp`` is the first sample's, sample i is at ``header.stamp + i·T`` (T the loop period); a batch of
    one is the message of separate execution.  A sample as the loop sends it is the fields one after the other
    (all positions, then all velocities, ...).
    """

    stamped = True      # send() takes the first sample's stamp too

    def __init__(self, publisher, names, fields=('position',)):
        self.publisher = publisher
        self.names = list(names)
        self.fields = tuple(fields)
        self.width = len(self.names) * len(self.fields)

    def send(self, taken):
        """Publish ``(count, first stamp ns, values)``: ``count`` samples of ``width`` numbers each."""
        count, stamp_ns, values = taken
        if not count:
            return
        msg = JointState()
        msg.header.stamp = ns_to_stamp(stamp_ns)
        msg.name = self.names * count
        block = np.frombuffer(values, dtype=np.float64).reshape(count, len(self.fields), len(self.names))
        for index, field in enumerate(self.fields):
            out = array.array('d')
            out.frombytes(np.ascontiguousarray(block[:, index, :]).tobytes())
            setattr(msg, field, out)
        self.publisher.publish(msg)


class _Request:
    __slots__ = ('done', 'ok', 'value')

    def __init__(self):
        self.done = threading.Event()
        self.ok = False
        self.value = None


class ComposedLoop:
    """The ROS side of a composed loop: the nodes' batched outputs, their requests, and the loop process.

    Parameters
    ----------
    period_s : float
        Loop period T, s (down to the 125 us of the PMSM chapter).
    stats : LoopStats, optional
        The loop's statistics, fed from the loop process tick by tick (the nodes report them on /diagnostics).

    Notes
    -----
    The loop itself runs in a process of its own (:mod:`robust_control_ros.ros.loop_worker`, no rclpy), built
    from the nodes' parameters: the plant's measurement -> the controller's update -> the plant's step, each
    period.  This process publishes what it sends (:meth:`batch`, :meth:`joint_batch`), forwards service and
    parameter requests (:meth:`call`: applied between two ticks, answered with the result) and reports the
    loop's faults through the nodes' diagnostics.
    """

    def __init__(self, period_s, stats=None):
        self.period_s = float(period_s)
        self.stats = stats if stats is not None else LoopStats(self.period_s)
        self.period_ns = int(round(self.period_s * 1e9))
        self.batch_size = batch_size_for(self.period_s)
        self._outputs = {}                  # topic -> batch (its send() publishes what the loop sent)
        self._labels = {}                   # topic -> the entry labels of a labelled batch
        self._observers = {}                # topic -> callbacks fed every sample in this process (an estimator)
        self._reporters = {}                # 'plant' / 'controller' -> the node's DiagnosticsReporter
        self._on_reset = None
        self._on_status = {}
        self._requests = {}
        self._queued = []                   # requests made before the loop process runs
        self._next_id = 0
        self._lock = threading.Lock()
        self._connection = None
        self._running = threading.Event()   # the loop process has said it is ready
        self._topics = []
        self.info = {}
        self.deferred_frames = 0
        self._publish_ns = 0                # time this process spent publishing the loop's samples

    # -- outputs ------------------------------------------------------------------------------------------------
    def batch(self, node, topic, labels):
        """A :class:`SampleBatch` that publishes what the loop sends on ``topic`` (under ``node``'s namespace)."""
        batch = SampleBatch(node.create_publisher(Float64MultiArray, topic, PUBLISH_QOS), labels, self.batch_size)
        self._outputs[topic] = batch
        self._labels[topic] = tuple(labels)
        return batch

    def observe(self, topic, callback):
        """Hand every sample the loop sends on the labelled ``topic`` to ``callback(labels, count, values)`` in this
        process too, in the loop's order, after it is published (the parameter estimator of an identification
        run: no DDS hop, no sample lost).  ``values`` holds ``count`` samples of ``len(labels)`` numbers."""
        self._observers.setdefault(topic, []).append(callback)

    def joint_batch(self, node, topic, names, fields=('position',)):
        """A :class:`JointStateBatch` that publishes what the loop sends on ``topic``."""
        batch = JointStateBatch(node.create_publisher(JointState, topic, PUBLISH_QOS), names, fields)
        self._outputs[topic] = batch
        return batch

    def add_output(self, topic, batch):
        """Publish what the loop sends on ``topic`` with ``batch`` (an object with ``send``; ``stamped`` True if it
        takes ``(count, first stamp ns, values)`` rather than ``(count, values)``)."""
        self._outputs[topic] = batch
        return batch

    def attach(self, role, diagnostics, on_reset=None, on_status=None):
        """Report the loop's faults of ``role`` (``'plant'``, ``'controller'``, ``'tracker'``) on that node's
        ``diagnostics``.

        ``on_reset()`` is called when a plant reset took effect; ``on_status(values)`` with what the core
        reports besides faults (a dict, a few times a second).
        """
        self._reporters[role] = diagnostics
        if on_reset is not None:
            self._on_reset = on_reset
        if on_status is not None:
            self._on_status[role] = on_status

    # -- requests from callbacks --------------------------------------------------------------------------------
    def call(self, role, method, *args, timeout_s=BOUNDARY_TIMEOUT_S):
        """Call ``method(*args)`` of the loop's ``role`` core between two ticks; its result (raise what it raised).

        Called from a service or parameter callback.  Before the loop process runs the request waits for it
        (:data:`STARTUP_TIMEOUT_S` at most), then ``timeout_s`` for the answer.

        Raises
        ------
        TimeoutError
            If the loop did not answer within ``timeout_s``.
        RuntimeError
            With the core's error message, if the method raised.
        """
        request = _Request()
        with self._lock:
            self._next_id += 1
            request_id = self._next_id
            self._requests[request_id] = request
            message = (request_id, role, method, args)
            queued = self._connection is None
            if queued:
                self._queued.append(message)
            else:
                self._connection.send(message)
        if queued:
            self._running.wait(STARTUP_TIMEOUT_S)
        if not request.done.wait(timeout_s):
            self._requests.pop(request_id, None)
            raise TimeoutError(f'the control loop did not answer within {timeout_s:g} s')
        if not request.ok:
            raise RuntimeError(request.value)
        return request.value

    # -- the loop -----------------------------------------------------------------------------------------------
    def run(self, spec, executor, stop):
        """Start the loop process with ``spec`` and serve it until ``stop`` is set and it has ended.

        Parameters
        ----------
        spec : dict
            ``system``, ``plant`` and ``controller`` (the nodes' flat parameter values) and ``clock_offset_ns``
            (ROS time minus monotonic time); the period and batch size are added here.
        executor : rclpy.executors.Executor
            Holds the nodes; spun in a thread of its own on the CPUs the loop does not use.
        stop : object with ``is_set()``
        """
        import multiprocessing
        from robust_control_ros.ros.loop_worker import read_frames, worker_main

        spec = dict(spec, period_s=self.period_s, batch_size=self.batch_size)
        context = multiprocessing.get_context('spawn')
        mine, theirs = context.Pipe(duplex=True)                # requests down, nothing up
        frames_in, frames_out = context.Pipe(duplex=False)      # frames up, written raw (FrameWriter)
        process = context.Process(target=worker_main, args=(theirs, frames_out, spec), name='control-loop',
                                  daemon=True)
        spinner = threading.Thread(target=self._spin, args=(executor, stop), name='composed-executor', daemon=True)
        spinner.start()
        try:
            process.start()
        finally:
            frames_out.close()
            theirs.close()
        _leave_loop_cpu()
        self._loop_connection = mine
        state = {'stopping': False, 'done': False}

        def keep_going():
            if stop.is_set() and not state['stopping'] and self._connection is not None:
                state['stopping'] = True
                with self._lock:
                    mine.send(None)
            return process.is_alive()

        def on_frame(frame):
            if stop.is_set() and not state['stopping'] and self._connection is not None:
                keep_going()
            state['done'] = self._frame(frame, mine)
            return state['done']

        try:
            read_frames(frames_in.fileno(), on_frame, keep_going)
        finally:
            frames_in.close()
            with self._lock:
                self._connection = None
            for request in list(self._requests.values()):      # nobody will answer these any more
                request.value = 'the control loop has ended'
                request.done.set()
            self._running.set()                                 # nor wait for a loop that is gone
            process.join(5.0)
            if process.is_alive():
                process.terminate()
            spinner.join(1.0)
        if process.exitcode not in (0, None) and not stop.is_set():
            raise RuntimeError(f'the control loop process ended with status {process.exitcode}')

    def _frame(self, frame, connection):
        """Handle one frame of the loop process; True once it said it is done."""
        kind = frame[:1]
        if kind == b'S':
            index, count, stamp_ns, values = samples_of(frame)
            topic = self._topics[index]
            batch = self._outputs.get(topic)
            started = time.perf_counter_ns()
            if getattr(batch, 'stamped', False):
                batch.send((count, stamp_ns, values))
            elif batch is not None:
                batch.send((count, values))
            self._publish_ns += time.perf_counter_ns() - started
            for observer in self._observers.get(topic, ()):
                observer(self._labels[topic], count, values)
            return False
        if kind == b'T':
            ticks = array.array('q')
            ticks.frombytes(frame[1:])
            record = self.stats.record
            for i in range(0, len(ticks), 3):
                record(ticks[i], ticks[i + 1], ticks[i + 2])
            if self.stats.ticks:
                self.stats.set_info('publish_share', round(self._publish_ns / (self.stats.ticks * self.period_ns), 5))
            return False
        message = pickle.loads(frame[1:])
        what = message[0]
        if what == 'ready':
            self._topics = list(message[1])
            with self._lock:
                self._connection = connection
                for queued in self._queued:
                    connection.send(queued)
                self._queued = []
            self._running.set()
        elif what == 'info':
            self.info = dict(message[1])
            origin = self.info.pop('origin_ns', None)
            if origin is not None:
                self.stats.start(origin)
            for key, value in self.info.items():
                self.stats.set_info(key, value)
        elif what == 'fault':
            _, role, key, text, error = message
            reporter = self._reporters.get(role)
            if reporter is not None:
                reporter.fault(key, text, level=ERROR if error else WARN)
        elif what == 'reply':
            _, request_id, ok, value = message
            request = self._requests.pop(request_id, None)
            if request is not None:
                request.ok, request.value = ok, value
                request.done.set()
        elif what == 'reset' and self._on_reset is not None:
            self._on_reset()
        elif what == 'output':
            output_ns, ticks = message[1], message[2]
            if ticks:
                self.stats.set_info('output_share', round(output_ns / (ticks * self.period_ns), 5))
        elif what == 'status' and message[1] in self._on_status:
            self._on_status[message[1]](message[2])
        elif what == 'done':
            self.deferred_frames = message[2] if len(message) > 2 else 0
            return True
        return False

    def _spin(self, executor, stop):
        """The executor thread: callbacks on the CPUs the loop does not use."""
        _leave_loop_cpu()
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)


def call_core(composed, core, role, method, *args):
    """``method(*args)`` of a node's core: its own (separate execution), or the composed loop's between two ticks.

    Raises
    ------
    TimeoutError, RuntimeError
        In composed execution, as :meth:`ComposedLoop.call`.
    """
    if composed is None:
        return getattr(core, method)(*args)
    return composed.call(role, method, *args)


def request_plant_reset(composed, core):
    """Ask for a plant reset at the next period (``core.reset_requested``, or the loop's core); an error text or None."""
    if composed is None:
        core.reset_requested = True
        return None
    try:
        composed.call('plant', 'request_reset')
    except (TimeoutError, RuntimeError) as exc:
        return str(exc)
    return None


def answer_plant_reset(response, composed, core, done):
    """A plant model's ``~/reset`` answer (``std_srvs/Trigger``): the reset asked for at the next period
    (:func:`request_plant_reset`), ``done`` saying what it does, or the error that kept it from being asked."""
    error = request_plant_reset(composed, core)
    response.success, response.message = (False, error) if error is not None else (True, done)
    return response


class OffTheLoopCpu:
    """A context in which every thread of this process keeps off the CPU a composed loop pins itself to (the
    last one), restored on exit: the runner that records a composed run, whose recording would otherwise be
    scheduled beside the loop and preempt it for milliseconds.

    Threads started inside the context inherit the narrower set; a process started inside it too, so a runner
    starts the loop's host before it enters (that host's loop process then still finds every CPU).
    """

    def __enter__(self):
        self._cpus = None
        try:
            cpus = os.sched_getaffinity(0)
        except (AttributeError, OSError):
            return self
        if len(cpus) > 1:
            self._cpus = cpus
            self._apply(cpus - {max(cpus)})
        return self

    def __exit__(self, *exc):
        if self._cpus is not None:
            self._apply(self._cpus)
        return False

    @staticmethod
    def _apply(cpus):
        try:
            threads = os.listdir('/proc/self/task')
        except OSError:
            threads = [0]
        for thread in threads:
            try:
                os.sched_setaffinity(int(thread), cpus)
            except OSError:         # a thread that ended meanwhile
                pass


def _leave_loop_cpu():
    """Keep the calling thread off the CPU that :class:`FixedRateLoop` pins the loop process to (the last one).

    Only the threads that do this process's steady work (the executor, the frames' reader) move: with every
    thread of the process, the middleware's included, held on the other CPU, this process fell behind the
    loop's output on the 2-core target machine and the 8 kHz loop missed ten times more deadlines.
    """
    try:
        cpus = os.sched_getaffinity(0)
        if len(cpus) > 1:
            os.sched_setaffinity(0, cpus - {max(cpus)})
    except (AttributeError, OSError):
        pass
