"""The process that runs a composed loop: plant and controller cores, one fixed-rate loop, no rclpy.

:class:`robust_control_ros.ros.composed.ComposedLoop` starts it (``multiprocessing``, spawned) and keeps the ROS
side: the nodes, their services, parameters and publishers.  Two processes because Python runs one thread of a
process at a time: an rclpy publish holds the interpreter for 15-200 us, and at 8 kHz every such publish in the
loop's process delayed a tick past its deadline.  Here the loop shares its interpreter with nothing.

Frames to the parent go through a pipe of their own that the loop writes without ever waiting
(:class:`FrameWriter`: what the pipe cannot take now waits in memory for the next tick, so a parent that
falls behind for a moment never stalls the loop).  Each frame is its length (u32) and a body that starts
with one kind byte:

* ``S`` samples: topic index (u8), sample count (u32), the first sample's stamp (i64 ns), then float64 values,
  sample after sample (:data:`TOPICS` gives index -> topic and width); batches that complete in the same tick
  leave one per tick, in topic order, and before any later frame of another kind;
* ``T`` tick timing: (deadline, wake, done) int64 ns triples, for the parent's :class:`LoopStats` mirror
  (every :data:`TIMING_EVERY_S`);
* ``P`` a pickled tuple: ``('info', {...})`` the loop's wait policy, ``SCHED_FIFO`` and CPU; ``('fault', node,
  key, text, error)``; ``('reply', id, ok, value)`` for a request; ``('reset', node)`` a plant reset took effect;
  ``('output', ns, ticks)`` the time the loop has spent handing its outputs to the pipe over its ticks so far.

Requests from the parent (``Connection.send`` on a second pipe): ``(id, node, method, args)``, applied between
two ticks (the loop looks every :data:`REQUEST_POLL_TICKS` ticks), or ``None`` to end the loop.
"""
import array
import collections
import ctypes
import os
import pickle
import signal
import struct
import time

from robust_control_ros.errors import CommandError
from robust_control_ros.ros.timing import FixedRateLoop, LoopStats

__all__ = ['REQUEST_POLL_TICKS', 'TIMING_EVERY_S', 'SAMPLES_HEADER', 'FRAME_LENGTH', 'PIPE_BYTES', 'widen_pipe',
           'FrameWriter', 'read_frames', 'samples_of', 'topic_samples', 'SteppedClock', 'run_stepped', 'build_cores',
           'LoopWorker', 'worker_main']

#: The loop looks for requests every this many ticks (1 ms at 8 kHz): a request takes effect at a period boundary.
REQUEST_POLL_TICKS = 8
#: Tick timing is sent this often, s.
TIMING_EVERY_S = 0.2
#: Header of a samples frame: kind, topic index, sample count, first stamp (ns).
SAMPLES_HEADER = struct.Struct('<cBIq')


#: Length prefix of a frame.
FRAME_LENGTH = struct.Struct('<I')
#: Pipe capacity asked for, bytes (Linux F_SETPIPE_SZ; 2 s of 8 kHz output).
PIPE_BYTES = 1 << 20
_F_SETPIPE_SZ = 1031


def widen_pipe(fd):
    """Ask Linux for a :data:`PIPE_BYTES` pipe behind ``fd`` (silently keep the default where refused)."""
    try:
        import fcntl
        fcntl.fcntl(fd, _F_SETPIPE_SZ, PIPE_BYTES)
    except (ImportError, OSError):
        pass


class FrameWriter:
    """Length-prefixed frames to a pipe's write end, never blocking the caller.

    Parameters
    ----------
    end : multiprocessing.connection.Connection
        The write end of a one-way pipe; its descriptor is written raw and set non-blocking here.
    """

    def __init__(self, end):
        self.end = end
        self.fd = end.fileno()
        os.set_blocking(self.fd, False)
        widen_pipe(self.fd)
        self._pending = bytearray()
        self.deferred = 0           # frames that had to wait for room in the pipe

    def __call__(self, body):
        """Queue one frame and write what the pipe takes now.

        With nothing waiting, the length and the body go to the pipe in one ``writev`` straight from the
        caller's buffers (no copy here); only what the pipe does not take is kept for later.
        """
        head = FRAME_LENGTH.pack(len(body))
        if self._pending:
            self.deferred += 1
            self._pending += head
            self._pending += body
            self.drain()
            return
        try:
            written = os.writev(self.fd, (head, body))
        except BlockingIOError:
            written = 0
        if written < len(head):
            self._pending += head[written:]
            self._pending += body
        elif written < len(head) + len(body):
            self._pending += memoryview(body)[written - len(head):]

    def drain(self):
        """Write what the pipe takes now; True when nothing waits any more."""
        while self._pending:
            try:
                n = os.write(self.fd, self._pending)
            except BlockingIOError:
                return False
            del self._pending[:n]
        return True

    def close(self, timeout_s=5.0):
        """Write everything still waiting (blocking up to ``timeout_s``), then close the pipe."""
        deadline = time.monotonic() + timeout_s
        while not self.drain() and time.monotonic() < deadline:
            time.sleep(0.001)
        self.end.close()


def read_frames(fd, on_frame, keep_going):
    """The parent's side of :class:`FrameWriter`: call ``on_frame(body)`` for each frame until the pipe closes.

    ``keep_going()`` is asked whenever no data came for 50 ms; reading ends when it says False.
    """
    import select
    widen_pipe(fd)
    buffer = bytearray()
    while True:
        ready, _, _ = select.select([fd], [], [], 0.05)
        if not ready:
            if not keep_going():
                return
            continue
        chunk = os.read(fd, PIPE_BYTES)
        if not chunk:
            return
        buffer += chunk
        while len(buffer) >= FRAME_LENGTH.size:
            (length,) = FRAME_LENGTH.unpack_from(buffer)
            if len(buffer) < FRAME_LENGTH.size + length:
                break
            body = bytes(buffer[FRAME_LENGTH.size:FRAME_LENGTH.size + length])
            del buffer[:FRAME_LENGTH.size + length]
            if on_frame(body):
                return


def samples_of(frame):
    """``(topic index, sample count, first stamp ns, values)`` of an ``S`` frame; ``values`` an ``array('d')``."""
    _, index, count, stamp_ns = SAMPLES_HEADER.unpack_from(frame)
    values = array.array('d')
    values.frombytes(frame[SAMPLES_HEADER.size:])
    return index, count, stamp_ns, values


def topic_samples(frames, names):
    """The samples of a loop's ``S`` frames, in order: ``(topic name, first stamp ns, [values of one sample])``
    per sample; ``names`` is the loop's topic order (``[name for name, _ in worker.topics]``)."""
    for frame in frames:
        if frame[:1] != b'S':
            continue
        index, count, stamp_ns, values = samples_of(frame)
        width = len(values) // count
        for i in range(count):
            yield names[index], stamp_ns, list(values[i * width:(i + 1) * width])


class SteppedClock:
    """Monotonic time, ns, that advances one period per tick (:func:`run_stepped`): a :class:`LoopWorker` run as
    fast as it computes, offline, its controller seeing every measurement on time.

    Parameters
    ----------
    period_s : float
        The loop period, s.
    start_ns : int, optional
        The clock's first reading, ns.
    """

    def __init__(self, period_s, start_ns=10**12):
        self.now = int(start_ns)
        self.step = int(round(float(period_s) * 1e9))

    def __call__(self):
        return self.now


def run_stepped(worker, clock, ticks, requests=None):
    """Run ``ticks`` periods of ``worker`` on ``clock`` (the worker's :class:`SteppedClock`), no wall clock.

    ``requests`` maps a tick index to the requests ``(id, node, method, args)`` served just before that tick, as
    the loop process serves them between two ticks.
    """
    requests = requests or {}
    for k in range(ticks):
        for request in requests.get(k, ()):
            worker.serve(request)
        worker.tick(k, 0)
        clock.now += clock.step


class _ShippedStats(LoopStats):
    """The loop's statistics as the loop process keeps them: raw (deadline, wake, done) triples for the parent.

    The parent's :class:`LoopStats` mirror computes every figure from the triples (:func:`worker_main` ships
    them every :data:`TIMING_EVERY_S`), so the loop process does not compute them a second time after each
    tick: it keeps the triples and the loop's info (wait policy, ``SCHED_FIFO``, CPU, first deadline).
    """

    def __init__(self, period_s):
        super().__init__(period_s)
        self.pending = array.array('q')
        self.info = {}

    def set_info(self, key, value):
        super().set_info(key, value)
        self.info[key] = value

    def start(self, first_deadline_ns):
        super().start(first_deadline_ns)
        self.info['origin_ns'] = int(first_deadline_ns)

    def record(self, deadline_ns, wake_ns, done_ns):
        """Keep one tick's times for the parent (whose mirror counts overruns; None here)."""
        self.pending.extend((deadline_ns, wake_ns, done_ns))


class _Stop:
    def __init__(self):
        self.flag = False

    def is_set(self):
        return self.flag


class _Cores:
    """The plant and controller cores of one system, and how a measurement goes from one to the other."""

    def __init__(self, plant, controller, topics, safe, read):
        self.plant, self.controller, self.topics, self.safe, self.read = plant, controller, topics, safe, read


def _can_plant(spec, plant_report):
    """The CAN bridge and its devices as the plant (:class:`robust_control_ros.ros.can_loop.CanLoopPlant`): the
    plant, its safe command and the ``read`` of :func:`build_cores`."""
    from robust_control_ros.ros.can_loop import CanLoopPlant
    plant = CanLoopPlant(spec['plant'], plant_report, spec['clock_offset_ns'], spec.get('bus_config'))

    def read(stamp_ns):
        feedback, stamp_ns, reset = plant.measure(stamp_ns)
        return plant.model.joint_row(feedback), plant.model.controller_input(feedback), reset, stamp_ns
    return plant, plant.safe, read


def build_cores(spec, report):
    """The cores of ``spec`` (``system``, ``plant`` and ``controller`` node parameters) as a :class:`_Cores`.

    ``topics`` is the frame order ``[(name, width), ...]``; ``read(stamp_ns)`` returns ``(joint_states row,
    controller input, reset, stamp_ns)`` for the current period.  With ``can.config`` among the plant's values the
    plant is the CAN bridge and its devices (:class:`robust_control_ros.ros.can_loop.CanLoopPlant`).
    """
    from robust_control_ros.config_values import unflatten
    plant_values, controller_values = spec['plant'], spec['controller']
    plant_report = lambda key, text: report('plant', key, text, False)         # noqa: E731
    controller_report = lambda key, text, error: report('controller', key, text, error)   # noqa: E731
    system = spec['system']
    if system == 'pmsm':
        from robust_control_ros.pmsm import topics
        from robust_control_ros.pmsm.configure import resolve_controller, resolve_plant, resolve_reference
        from robust_control_ros.pmsm.simulated_plant import SAFE, SimulatedPmsm
        from robust_control_ros.pmsm.supervised import SupervisedPmsmController
        controller = SupervisedPmsmController(
            unflatten(controller_values, 'params'), resolve_controller(unflatten(controller_values, 'controller')),
            resolve_reference(unflatten(controller_values, 'reference')), controller_report)
        plant = SimulatedPmsm(unflatten(plant_values, 'params'), resolve_plant(unflatten(plant_values, 'plant')),
                              plant_report)

        def read(stamp_ns):
            position, reset = plant.measure()
            return position, position, reset, stamp_ns
    elif system == 'ra_pkm':
        import numpy as np
        from robust_control_ros.ra_pkm import topics
        from robust_control_ros.ra_pkm.configure import resolve_controller, resolve_plant, resolve_reference
        from robust_control_ros.ra_pkm.supervised import SupervisedRaPkmController
        watchdog = {key: controller_values[f'watchdog.{key}'] for key in
                    ('measurement_timeout', 'following_error_window', 'following_error_time')}
        controller = SupervisedRaPkmController(
            unflatten(controller_values, 'model'), resolve_controller(unflatten(controller_values, 'controller')),
            resolve_reference(unflatten(controller_values, 'reference')), watchdog, controller_report)
        if 'can.config' in plant_values:
            plant, SAFE, read = _can_plant(spec, plant_report)
        else:
            from robust_control_ros.ra_pkm.simulated_plant import SAFE, SimulatedRaPkm
            plant = SimulatedRaPkm(unflatten(plant_values, 'model'), resolve_plant(unflatten(plant_values, 'plant')),
                                   plant_report)

            def read(stamp_ns):
                (position, velocity, effort), reset = plant.measure()
                return (*position, *velocity, *effort), np.concatenate((position, velocity)), reset, stamp_ns
    elif system == 'barrier':
        from robust_control_ros.barrier import topics
        from robust_control_ros.barrier.configure import resolve_plant
        from robust_control_ros.barrier.params import BarrierParams
        from robust_control_ros.barrier.supervised import SupervisedBarrierController
        controller = SupervisedBarrierController(
            BarrierParams.from_mapping(unflatten(controller_values, 'params'), where='params'), controller_values,
            controller_report)
        if 'can.config' in plant_values:
            plant, SAFE, read = _can_plant(spec, plant_report)
        else:
            from robust_control_ros.barrier.simulated_plant import SAFE, SimulatedBarrier
            plant = SimulatedBarrier(BarrierParams.from_mapping(unflatten(plant_values, 'params'), where='params'),
                                     resolve_plant(unflatten(plant_values, 'plant')))

            def read(stamp_ns):
                position, velocity, effort = plant.measure()
                return (*position, *velocity, *effort), (position[0], velocity[0]), False, stamp_ns
    elif system == 'visual_servo':
        from robust_control_ros.visual_servo import topics
        from robust_control_ros.visual_servo.simulated_plant import (SAFE, SimulatedArmCamera, measurement_topic,
                                                                     measurement_words)
        from robust_control_ros.visual_servo.supervised import TrackedController
        plant = SimulatedArmCamera(plant_values, plant_report)
        controller = TrackedController(spec['tracker'], controller_values, controller_report,
                                       lambda key, text: report('tracker', key, text, False))
        sensor = plant.sensor
        table = [measurement_topic(sensor, plant.camera), ('plant_state', len(topics.PLANT_STATE_LABELS)),
                 ('commands', len(topics.COMMAND_LABELS)),
                 ('controller_state', len(topics.CONTROLLER_STATE_LABELS)),
                 ('phi', len(topics.PHI_NAMES) + 1), ('features', len(topics.FEATURE_LABELS))]

        def read(stamp_ns):
            measurement, reset = plant.measure()
            return measurement_words(measurement, sensor, stamp_ns), measurement, reset, stamp_ns
        return _Cores(plant, controller, table, SAFE, read)
    elif system == 'identification':      # the rig (or the PMSM) and the excitation source; table with excitation_state
        from robust_control_ros.identification.loop_cores import build_identification_cores
        return _Cores(*build_identification_cores(plant_values, controller_values, report))
    else:
        raise ValueError(f'no composed loop for {system!r}')
    table = [('joint_states', len(topics.JOINT_NAMES) * (1 if system == 'pmsm' else 3)),
             ('plant_state', len(topics.PLANT_STATE_LABELS)), ('commands', len(topics.COMMAND_LABELS)),
             ('controller_state', len(topics.CONTROLLER_STATE_LABELS))]
    return _Cores(plant, controller, table, SAFE, read)


class LoopWorker:
    """One composed loop: read -> update -> write per tick, outputs framed for the parent.

    Parameters
    ----------
    spec : dict
        ``system``, ``period_s``, ``batch_size``, ``clock_offset_ns`` (ROS time minus monotonic time, ns),
        ``plant`` and ``controller`` (the nodes' flat parameters); ``bus_config`` (optional), the CAN bridge
        node's checked bus configuration.
    send : callable
        ``send(frame_bytes)``: a frame to the parent; its ``drain()``, where it has one, is called after each tick
        (:class:`FrameWriter`).
    clock : callable, optional
        Monotonic time, ns, that the controller's watchdogs and stamp checks read (default
        :func:`time.monotonic_ns`; a test steps it one period per tick to run the loop faster than real time).
    """

    def __init__(self, spec, send, clock=time.monotonic_ns):
        self.send = send
        self._clock = clock
        self._drain = getattr(send, 'drain', lambda: None)
        self.period_s = float(spec['period_s'])
        self.period_ns = int(round(self.period_s * 1e9))
        self.batch_size = int(spec['batch_size'])
        self.clock_offset_ns = int(spec['clock_offset_ns'])
        cores = build_cores(spec, self._report)
        self.plant, self.controller, self.topics, self._read = cores.plant, cores.controller, cores.topics, cores.read
        self.safe = self._last_command = cores.safe
        self._many_rows = getattr(self.plant, 'many_rows', False)    # a CAN plant: its rows as they complete
        self._has_extra = hasattr(self.controller, 'extra')         # the visual servo's tracker outputs
        self.nodes = {'plant': self.plant, 'controller': self.controller}
        self._index = {name: i for i, (name, _) in enumerate(self.topics)}
        # each topic's batch is built in place: the frame header, then sample after sample (float64)
        self._widths = [int(width) for _, width in self.topics]
        self._packs = [struct.Struct(f'<{width}d').pack for width in self._widths]
        self._buffers = [bytearray(SAMPLES_HEADER.size) for _ in self.topics]
        self._counts = [0] * len(self.topics)
        self._first = [0] * len(self.topics)
        self._full = False                  # a topic's batch is complete: framed at the end of the tick
        self._ready = collections.deque()   # framed batches waiting for their tick
        # with at least as many samples per batch as topics, the batches that complete in one tick go out one
        # per tick (the same frames in the same order, a tick or three later) instead of all in one tick
        self._spread = self.batch_size >= len(self.topics)
        self.stats = _ShippedStats(self.period_s)
        self._ticks = 0
        self._ros0 = None
        self.output_ns = 0                  # time spent in _send_ready and the pipe writes, ns

    # -- frames ----------------------------------------------------------------------------------------------
    def _emit(self, body):
        """Send a frame that is not a batch, after the batches framed before it (the stream keeps its order)."""
        if self._ready:
            self._send_framed()
        self.send(body)

    def _report(self, node, key, text, error):
        self._emit(b'P' + pickle.dumps(('fault', node, key, text, error)))

    def _add(self, index, stamp_ns, values):
        """Append one sample of topic ``index``: a tuple of the topic's width packed as float64, anything else as
        ``array('d')`` would take it (a numpy array, an image's words, as it is in memory)."""
        count = self._counts[index]
        if not count:
            self._first[index] = stamp_ns
        if type(values) is tuple and len(values) == self._widths[index]:
            self._buffers[index] += self._packs[index](*values)
        elif hasattr(values, 'tobytes'):
            self._buffers[index] += values.tobytes()
        else:
            self._buffers[index] += array.array('d', values).tobytes()
        count += 1
        self._counts[index] = count
        if count >= self.batch_size:
            self._full = True

    def _framed(self, index):
        """The ``S`` frame of topic ``index``'s samples so far; the topic starts a new batch."""
        buffer = self._buffers[index]
        SAMPLES_HEADER.pack_into(buffer, 0, b'S', index, self._counts[index], self._first[index])
        frame = bytes(buffer)
        del buffer[SAMPLES_HEADER.size:]
        self._counts[index] = 0
        return frame

    def _send_framed(self):
        ready = self._ready
        while ready:
            self.send(ready.popleft())

    def _send_ready(self):
        """Frame every topic's full batch; send one framed batch per tick (all of them without spreading).

        A pipe write each: a few microseconds, no publish here.
        """
        ready = self._ready
        if self._full:
            self._full = False
            size = self.batch_size
            for index, count in enumerate(self._counts):
                if count >= size:
                    ready.append(self._framed(index))
        if ready:
            if self._spread and len(ready) <= len(self._counts):
                self.send(ready.popleft())
            else:
                self._send_framed()

    def send_timing(self):
        """Ship the tick timing recorded since the last frame."""
        if len(self.stats.pending):
            self._emit(b'T' + self.stats.pending.tobytes())
            self.stats.pending = array.array('q')

    def flush(self):
        """Send every waiting sample and the timing (the end of the loop)."""
        self._send_framed()
        for index, count in enumerate(self._counts):
            if count:
                self.send(self._framed(index))
        self.send_timing()

    # -- requests --------------------------------------------------------------------------------------------
    def serve(self, request):
        """Apply one request ``(id, node, method, args)`` and send the reply."""
        request_id, node, method, args = request
        try:
            if method == 'request_reset':
                self.plant.reset_requested = True
                value = True
            else:
                value = getattr(self.nodes[node], method)(*args)
            reply = ('reply', request_id, True, value)
        except Exception as exc:  # handed back to the callback that asked
            reply = ('reply', request_id, False, f'{type(exc).__name__}: {exc}')
        self._emit(b'P' + pickle.dumps(reply))

    # -- the tick --------------------------------------------------------------------------------------------
    def tick(self, k, deadline_ns):
        """One period: the plant's measurement, the controller's answer, the plant's step; outputs queued."""
        now = self._clock()
        if self._ros0 is None:
            self._ros0 = now + self.clock_offset_ns
            self._mono0 = now
        ticks = self._ticks
        self._ticks = ticks + 1
        joints, measurement, reset, stamp = self._read(self._ros0 + ticks * self.period_ns)
        if reset:
            self._emit(b'P' + pickle.dumps(('reset', 'plant')))
        add = self._add
        add(0, stamp, joints)
        controller = self.controller
        answer = controller.sample(stamp, measurement, now * 1e-9, now + self.clock_offset_ns)
        if self._has_extra:
            for topic, values in controller.extra:
                add(self._index[topic], stamp, values)
        if answer is None:
            command = self._last_command
        else:
            command, row = answer
            add(2, stamp, command)
            add(3, stamp, row)
        plant = self.plant
        try:
            command = plant.check_command(command)
        except CommandError as exc:
            self._report('plant', 'rejected_command', f'{exc}; safe command applied', False)
            command = self.safe
        self._last_command = command
        rows = plant.step(command, stamp)
        if self._many_rows:
            for row in rows:
                add(1, stamp, row)
        else:
            add(1, stamp, rows)
        started = time.monotonic_ns()
        self._send_ready()
        self._drain()
        self.output_ns += time.monotonic_ns() - started

    def send_status(self):
        """Ship what the cores report on /diagnostics besides faults (the RA-PKM's mode and prestress), and the
        loop's output cost."""
        self._emit(b'P' + pickle.dumps(('output', self.output_ns, self._ticks)))
        for role, core in self.nodes.items():
            status = getattr(core, 'status', None)
            if status is not None:
                self._emit(b'P' + pickle.dumps(('status', role, status())))


def _die_with_parent():
    """Ctrl-C is the parent's to handle (it stops the loop in order); the loop ends with its parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGTERM)     # PR_SET_PDEATHSIG
    except OSError:
        pass


def worker_main(connection, frames, spec):
    """Entry point of the loop process: build, say ``info``, run until the parent says stop or goes away.

    ``connection`` carries the requests (and nothing else); ``frames`` is the write end of the frames' pipe.
    """
    _die_with_parent()
    writer = FrameWriter(frames)
    worker = LoopWorker(spec, writer)
    stop = _Stop()
    polls = 0
    announced = False
    timing = time.monotonic()
    tick = worker.tick

    def on_tick(k, deadline_ns):
        nonlocal polls, announced, timing
        if not announced:     # the wait policy, SCHED_FIFO and CPU are known once the loop runs
            announced = True
            writer(b'P' + pickle.dumps(('info', dict(worker.stats.info))))
        tick(k, deadline_ns)
        polls += 1
        if polls >= REQUEST_POLL_TICKS:
            polls = 0
            try:
                while connection.poll():
                    request = connection.recv()
                    if request is None:
                        stop.flag = True
                        return
                    worker.serve(request)
            except (EOFError, OSError):     # the parent is gone
                stop.flag = True
                return
            now = time.monotonic()
            if now - timing >= TIMING_EVERY_S:
                timing = now
                worker.send_timing()
                worker.send_status()

    loop = FixedRateLoop(worker.period_s, on_tick, executor=None, stop=stop, stats=worker.stats)
    writer(b'P' + pickle.dumps(('ready', [name for name, _ in worker.topics])))
    try:
        loop.run()
    finally:
        close = getattr(worker.plant, 'close', None)      # a CAN plant quick-stops its devices, closes its bus
        if close is not None:
            try:
                close()
            except Exception as exc:  # the bus may be gone already; the loop is ending
                worker._report('plant', 'close', f'closing the plant failed: {exc}', False)
        try:
            worker.flush()
            writer(b'P' + pickle.dumps(('done', None, writer.deferred)))
            writer.close()
        except OSError:
            pass
        connection.close()
