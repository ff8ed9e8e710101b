"""The composed loop's two halves in this process, without DDS: the loop process's worker stepped tick by tick,
and the frames it sends read back by the ROS side into (caught) publishers, statistics and replies.

Every sample arrives, in batches of the documented layout, and the closed loop is the batch run's; a request
is applied between two ticks and answered; faults reach the node's diagnostics.
"""
import pickle
import threading

import numpy as np

from robust_control_ros.pmsm import topics
from robust_control_ros.pmsm.simulate import run
from robust_control_ros.records import labelled_rows
from robust_control_ros.ros.composed import ComposedLoop, JointStateBatch, SampleBatch, batch_size_for
from robust_control_ros.ros.loop_worker import LoopWorker, samples_of
from robust_control_ros.scenario import load_scenario

T0_NS = 10**18


class _Catch:
    def __init__(self):
        self.messages = []

    def publish(self, msg):
        self.messages.append(msg)


class _Reporter:
    def __init__(self):
        self.faults = []

    def fault(self, key, text, level=None):
        self.faults.append((key, level))


def _halves(name='pmsm_s1_8khz'):
    scenario = load_scenario(name)
    values = scenario.node_parameters()
    period = scenario.ros['tau']
    loop = ComposedLoop(period)
    caught = {}
    for topic, labels in (('plant_state', topics.PLANT_STATE_LABELS), ('commands', topics.COMMAND_LABELS),
                          ('controller_state', topics.CONTROLLER_STATE_LABELS)):
        caught[topic] = _Catch()
        loop._outputs[topic] = SampleBatch(caught[topic], labels, loop.batch_size)
    caught['joint_states'] = _Catch()
    loop._outputs['joint_states'] = JointStateBatch(caught['joint_states'], topics.JOINT_NAMES)
    frames = []
    spec = {'system': 'pmsm', 'plant': values['plant_simulator'], 'controller': values['pmsm_hosm_controller'],
            'clock_offset_ns': T0_NS, 'period_s': period, 'batch_size': loop.batch_size}
    worker = LoopWorker(spec, frames.append)
    loop._topics = [name for name, _ in worker.topics]
    return scenario, loop, worker, frames, caught


def _deliver(loop, frames):
    for frame in frames:
        loop._frame(frame, None)
    frames.clear()


def test_every_sample_arrives_in_batches_and_the_loop_is_the_batch_loop():
    scenario, loop, worker, frames, caught = _halves()
    assert loop.batch_size == batch_size_for(125e-6) == 80
    worker.controller.start()
    n = 1000
    for k in range(n):
        worker.tick(k, 0)
        worker.stats.record(k, k, k + 1)
    worker.flush()
    _deliver(loop, frames)
    rows = {topic: labelled_rows([(0, m) for m in catch.messages]) for topic, catch in caught.items()
            if topic != 'joint_states'}
    assert {topic: len(r) for topic, r in rows.items()} == dict.fromkeys(rows, n)
    first = caught['controller_state'].messages[0]
    assert first.layout.dim[0].label == 'samples' and first.layout.dim[0].size == 80
    assert first.layout.dim[1].label == ','.join(topics.CONTROLLER_STATE_LABELS)
    joint = caught['joint_states'].messages
    assert sum(len(m.position) for m in joint) == 3 * n
    assert list(joint[0].name) == list(topics.JOINT_NAMES) * 80
    stamps = [r['stamp'] for r in rows['plant_state']]
    assert np.allclose(np.diff(stamps), 125e-6, atol=1e-6), 'one period of plant time per tick'
    batch = run(scenario.detail, duration=n * 125e-6)
    theta = np.array([r['theta'] for r in rows['controller_state']])
    assert np.array_equal(theta, batch.theta)
    assert loop.stats.ticks == n, 'every tick timing reaches the ROS side'
    # what publishing and the loop's own output cost, as shares of the period, reach the loop's statistics
    assert worker.output_ns > 0
    worker.send_status()
    _deliver(loop, frames)
    snapshot = loop.stats.snapshot()
    assert snapshot['output_share'] == round(worker.output_ns / (n * 125_000), 5) > 0.0
    assert snapshot['publish_share'] > 0.0


def test_a_request_is_applied_between_ticks_and_answered():
    _, loop, worker, frames, _ = _halves()
    sent = []
    loop._connection = type('C', (), {'send': lambda self, m: sent.append(m)})()
    answer = {}
    thread = threading.Thread(target=lambda: answer.setdefault('start', loop.call('controller', 'start')))
    thread.start()
    while not sent:
        pass
    worker.tick(0, 0)
    assert not worker.controller.active and 'start' not in answer      # not before the boundary
    worker.serve(sent[0])
    _deliver(loop, [f for f in frames if f[:1] == b'P'])
    thread.join(5.0)
    assert answer['start'][0] is True
    worker.tick(1, 0)
    assert worker.controller.active


def test_a_core_error_comes_back_to_the_caller_and_faults_reach_the_diagnostics():
    _, loop, worker, frames, _ = _halves()
    reporter = _Reporter()
    loop.attach('controller', reporter)
    worker.serve((7, 'controller', 'no_such_method', ()))
    reply = pickle.loads(frames[-1][1:])
    assert reply[:3] == ('reply', 7, False) and 'no_such_method' in reply[3]
    worker.controller.start()
    worker.tick(0, 0)
    frames.clear()
    worker.controller._report('following_error', 'tracking error beyond the window', True)   # the core's sink
    _deliver(loop, frames)
    assert reporter.faults == [('following_error', 2)], 'a latched fault is an ERROR'
    plant_reporter = _Reporter()
    loop.attach('plant', plant_reporter)
    worker.plant._report('plant_diverged', 'PMSM plant diverged')
    _deliver(loop, frames)
    assert plant_reporter.faults == [('plant_diverged', 1)]


def test_a_batch_of_one_is_the_plain_labelled_vector():
    import array
    catch = _Catch()
    batch = SampleBatch(catch, ('u_d', 'u_q'), 1)
    batch.send((1, array.array('d', (1.0, 2.0))))
    msg = catch.messages[0]
    assert [d.label for d in msg.layout.dim] == ['u_d,u_q'] and list(msg.data) == [1.0, 2.0]
    batch.send((0, array.array('d')))
    assert len(catch.messages) == 1, 'nothing waiting: nothing sent'


class _End:
    def __init__(self, fd):
        self.fd = fd

    def fileno(self):
        return self.fd

    def close(self):
        import os
        os.close(self.fd)


def test_the_loop_never_waits_for_a_reader_that_fell_behind_and_nothing_is_lost():
    import os
    from robust_control_ros.ros.loop_worker import FrameWriter, read_frames
    read_end, write_end = os.pipe()
    writer = FrameWriter(_End(write_end))
    bodies = [bytes([i % 251]) * 30_000 for i in range(200)]        # 6 MB: more than any pipe holds
    writing = threading.Thread(target=lambda: [writer(body) for body in bodies], daemon=True)
    writing.start()
    writing.join(60.0)          # nobody reads yet: a writer that waited for room would never end
    assert not writing.is_alive() and writer.deferred > 0, 'frames wait in memory, the writer does not'
    received = []
    reader = threading.Thread(target=read_frames, args=(read_end, lambda b: received.append(b) and False,
                                                         lambda: True))
    reader.start()
    writer.close()
    reader.join(10.0)
    os.close(read_end)
    assert received == bodies


def test_the_batches_that_complete_together_leave_one_per_tick_in_order_before_any_later_frame():
    """All four topics complete their batch of 80 in the same tick: their frames leave one per tick, in topic
    order, each with its 80 samples, and a frame sent meanwhile (a fault) waits until they are out."""
    _, _, worker, frames, _ = _halves()
    worker.controller.start()
    sent_at = []
    for k in range(80 + 1):
        worker.tick(k, 0)
        sent_at.append(len(frames))
    assert sent_at[78] == 0 and sent_at[79] == 1 and sent_at[80] == 2, 'one batch frame per tick'
    worker._report('plant', 'rejected_command', 'a fault between two batch frames', False)
    kinds = [frame[:1] for frame in frames]
    assert kinds == [b'S', b'S', b'S', b'S', b'P'], 'the queued batches first, then the fault'
    indices = [samples_of(frame)[:2] for frame in frames[:4]]
    assert indices == [(0, 80), (1, 80), (2, 80), (3, 80)]
    worker.tick(81, 0)
    worker.flush()
    tail = [samples_of(frame)[:2] for frame in frames if frame[:1] == b'S'][4:]
    assert tail == [(0, 2), (1, 2), (2, 2), (3, 2)], 'flush sends what waits, topic after topic'


def test_a_batch_of_one_per_topic_leaves_in_the_tick_it_completes():
    """With fewer samples per batch than topics (a 100 Hz loop) nothing waits: every tick's frames go out in it."""
    scenario, loop, worker, frames, _ = _halves()
    worker.batch_size = 1
    worker._spread = worker.batch_size >= len(worker.topics)
    worker.controller.start()
    for k in range(3):
        worker.tick(k, 0)
        assert [samples_of(frame)[:2] for frame in frames] == [(i, 1) for i in range(4)] * (k + 1)
