"""The composed loop with its real nodes in this process, stepped tick by tick (no clock, no DDS traffic).

What the loop publishes is caught at the batches' publishers: every sample is there, in batches of the
documented layout, and the closed loop is the batch run's.  Requests from callbacks run at period boundaries.
"""
import threading

import numpy as np
import pytest
import rclpy

from robust_control_ros.pmsm import topics
from robust_control_ros.pmsm.simulate import run
from robust_control_ros.records import labelled_rows
from robust_control_ros.ros.composed import SampleBatch, batch_size_for
from robust_control_ros.scenario import load_scenario

DOMAIN_ID = 67


class _Catch:
    def __init__(self):
        self.messages = []

    def publish(self, msg):
        self.messages.append(msg)


@pytest.fixture
def composed_nodes(monkeypatch):
    """ControlLoop's nodes for pmsm_s1_8khz on rclpy's default context, their publishers caught."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(DOMAIN_ID))
    rclpy.init(args=['test', '--ros-args', '-r', '__ns:=/pmsm', '-p', 'scenario:=pmsm_s1_8khz'])
    from robust_control_ros.nodes.control_loop import ControlLoop
    host = ControlLoop()
    caught = {}
    for batch in host.composed._batches:
        caught[batch.publisher.topic_name] = batch.publisher = _Catch()
    try:
        yield host, caught
    finally:
        for node in (host, *host.hosted_nodes):
            node.destroy_node()
        rclpy.try_shutdown()


def test_the_loop_publishes_every_sample_in_batches_and_is_the_batch_loop(composed_nodes):
    host, caught = composed_nodes
    loop = host.composed
    assert loop.batch_size == batch_size_for(125e-6) == 80
    assert set(caught) == {'/pmsm/joint_states', '/pmsm/plant_state', '/pmsm/commands', '/pmsm/controller_state'}
    tick = loop.make_tick(host.plant, host.controller, lambda: 10**18)
    host.controller.on_start(None, type('R', (), {})())      # the service callback, outside a run: at once
    n = 1000
    for k in range(n):
        tick(k, 0)
    loop.flush()
    rows = {topic: labelled_rows([(0, m) for m in catch.messages]) for topic, catch in caught.items()
            if topic != '/pmsm/joint_states'}
    assert all(len(r) == n for r in rows.values()), {t: len(r) for t, r in rows.items()}
    first = caught['/pmsm/controller_state'].messages[0]
    assert first.layout.dim[0].label == 'samples' and first.layout.dim[1].label == ','.join(
        topics.CONTROLLER_STATE_LABELS)
    joint = caught['/pmsm/joint_states'].messages
    assert sum(len(m.position) for m in joint) == 3 * n
    assert list(joint[0].name) == list(topics.JOINT_NAMES) * (len(joint[0].position) // 3)
    stamps = [r['stamp'] for r in rows['/pmsm/plant_state']]
    assert np.allclose(np.diff(stamps), 125e-6, atol=1e-6), 'one period of plant time per tick'
    batch = run(load_scenario('pmsm_s1_8khz').detail, duration=n * 125e-6)
    theta = np.array([r['theta'] for r in rows['/pmsm/controller_state']])
    assert np.array_equal(theta, batch.theta)


def test_a_request_from_a_callback_waits_for_the_period_boundary(composed_nodes):
    host, _ = composed_nodes
    loop = host.composed
    tick = loop.make_tick(host.plant, host.controller, lambda: 10**18)
    loop._running, loop._loop_thread = True, -1            # as while run() runs in another thread
    order = []
    answer = {}

    def callback():
        answer['start'] = loop.at_boundary(lambda: (order.append('start'), host.controller.core.start())[1])

    thread = threading.Thread(target=callback)
    thread.start()
    while not loop._requests:
        pass
    assert not host.controller.core.active and 'start' not in answer     # nothing happened between boundaries
    order.append('tick')
    tick(0, 0)
    thread.join(5.0)
    assert order == ['tick', 'start'] or order == ['start', 'tick']
    assert answer['start'][0] is True
    tick(1, 0)
    assert host.controller.core.active
    loop._running = False


def test_a_batch_of_one_is_the_plain_labelled_vector():
    catch = _Catch()
    batch = SampleBatch(catch, ('u_d', 'u_q'), 1)
    batch.add((1.0, 2.0))
    assert batch.ready
    batch.flush()
    msg = catch.messages[0]
    assert [d.label for d in msg.layout.dim] == ['u_d,u_q'] and list(msg.data) == [1.0, 2.0]
    batch.flush()
    assert len(catch.messages) == 1, 'nothing waiting: nothing sent'
