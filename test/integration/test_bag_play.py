"""``robust-control bag record`` and ``bag play`` over DDS between real processes.

A publisher process (this file run as a script) sends numbered messages on two topics; ``bag record`` takes
them into a bag; ``bag play`` republishes that bag into a second ``bag record``.  The second bag must hold the
same serialized bytes in the same order per topic, with the QoS the original publishers offered.  Every wait is
a poll with a generous bound (a busy machine is slow, never wrong); nothing asserts a duration.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from robust_control_ros.bags import bag_topics, inspect_bag

DOMAIN_ID = 59
THIS = Path(__file__).resolve()
N = 200            # messages per topic
WAIT_S = 60.0      # upper bound of any wait (never asserted)
VOLATILE, LATCHED = '/rt/array', '/rt/latched'

pytestmark = pytest.mark.slow


def _env():
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(DOMAIN_ID), PYTHONUNBUFFERED='1',
               RCUTILS_COLORIZED_OUTPUT='0')
    return env


def _bag_cli(*args):
    return subprocess.Popen([sys.executable, '-m', 'robust_control_ros.cli', 'bag', *args], env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(condition, what, procs):
    deadline = time.monotonic() + WAIT_S
    while not condition():
        for proc in procs:
            if proc.poll() is not None:
                out, err = proc.communicate()
                pytest.fail(f'{proc.args[2:5]} ended (status {proc.returncode}) while waiting for {what}:\n'
                            f'{out}\n{err}')
        if time.monotonic() > deadline:
            pytest.fail(f'timed out waiting for {what}')
        time.sleep(0.05)


def _finish(proc, sig=None):
    if proc.poll() is None and sig is not None:
        proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=WAIT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, out, err


def _reap(*procs):
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def _raw(bag):
    out = {}
    with Reader(bag) as reader:
        for connection, _, raw in reader.messages():
            out.setdefault(connection.topic, []).append(bytes(raw))
    return out


def _durability(bag):
    with Reader(bag) as reader:
        return {c.topic: {q.durability.name for q in c.ext.offered_qos_profiles} for c in reader.connections}


def test_played_bag_recorded_again_holds_the_same_messages(tmp_path):
    first, second, marker = tmp_path / 'first', tmp_path / 'second', tmp_path / 'published'
    recorder = _bag_cli('record', VOLATILE, LATCHED, '-o', str(first))
    publisher = subprocess.Popen([sys.executable, str(THIS), str(marker)], env=_env(),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(marker.exists, 'the publisher to finish', [recorder, publisher])
        assert _finish(publisher)[0] == 0
        status, _, err = _finish(recorder, signal.SIGINT)
    finally:
        _reap(recorder, publisher)
    assert status == 0, err
    assert 'Traceback' not in err
    assert bag_topics(first) == {VOLATILE: ('std_msgs/msg/Float64MultiArray', N),
                                 LATCHED: ('sensor_msgs/msg/JointState', N)}

    recorder = _bag_cli('record', VOLATILE, LATCHED, '/clock', '-o', str(second))
    player = None
    try:
        player = _bag_cli('play', str(first), '--clock', '100', '--wait-for-subscribers', str(WAIT_S),
                          '--wait-for-all-acked', str(WAIT_S * 1000))
        status, out, err = _finish(player)
        assert status == 0, err
        assert 'Traceback' not in err and f'played {2 * N} messages' in err
        status, _, err = _finish(recorder, signal.SIGINT)
    finally:
        _reap(recorder, *([player] if player else []))
    assert status == 0, err

    original, replayed = _raw(first), _raw(second)
    assert replayed[VOLATILE] == original[VOLATILE]
    assert replayed[LATCHED] == original[LATCHED]
    assert _durability(second) == {VOLATILE: {'VOLATILE'}, LATCHED: {'TRANSIENT_LOCAL'},
                                   '/clock': {'VOLATILE'}}
    # /clock ran on the bag's time
    state = inspect_bag(first)
    clock = inspect_bag(second)
    assert any(t.name == '/clock' and t.count >= 1 for t in clock.topics)
    from robust_control_ros.bags import read_bag
    stamps = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in read_bag(second, ['/clock'])['/clock']]
    assert stamps == sorted(stamps)
    assert state.start_ns <= stamps[0] and stamps[-1] <= state.end_ns + 10**9

    # one topic, from the middle of the bag, four times as fast, timed by header stamps
    third = tmp_path / 'third'
    offset = f'{(state.end_ns - state.start_ns) / 2e9:.6f}'
    recorder = _bag_cli('record', VOLATILE, LATCHED, '-o', str(third))
    player = None
    try:
        player = _bag_cli('play', str(first), '--topics', LATCHED, '--start-offset', offset, '--rate', '4',
                          '--header-stamps', '--wait-for-subscribers', str(WAIT_S),
                          '--wait-for-all-acked', str(WAIT_S * 1000))
        status, _, err = _finish(player)
        assert status == 0, err
        status, _, err = _finish(recorder, signal.SIGINT)
    finally:
        _reap(recorder, *([player] if player else []))
    assert status == 0, err
    with Reader(first) as reader:
        start = reader.start_time + int(float(offset) * 1e9)
        expected = [bytes(raw) for c, t, raw in reader.messages() if c.topic == LATCHED and t >= start]
    assert 0 < len(expected) < N
    assert _raw(third) == {LATCHED: expected}


def test_record_stops_by_itself_after_max_duration_and_survives_two_quick_ctrl_c(tmp_path):
    timed = tmp_path / 'timed'
    status, out, err = _finish(_bag_cli('record', '-a', '-o', str(timed), '--max-duration', '1'))
    assert status == 0, err
    assert 'max_duration_s (1 s) reached' in err and 'bag closed' in err
    assert inspect_bag(timed).healthy

    twice = tmp_path / 'twice'
    recorder = _bag_cli('record', '-a', '-o', str(twice))
    try:
        _wait_for(lambda: (twice / 'twice.mcap').exists(), 'the bag file', [recorder])
        time.sleep(0.5)
        recorder.send_signal(signal.SIGINT)
        time.sleep(0.05)
        status, _, err = _finish(recorder, signal.SIGINT)
    finally:
        _reap(recorder)
    assert status == 0, err
    assert 'Traceback' not in err
    assert inspect_bag(twice).healthy


# -- publisher process ------------------------------------------------------------------------------

def _publish(marker):
    import rclpy
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = Node('test_bag_play_publisher')
    array = node.create_publisher(Float64MultiArray, VOLATILE, QoSProfile(
        depth=N, reliability=ReliabilityPolicy.RELIABLE))
    latched = node.create_publisher(JointState, LATCHED, QoSProfile(
        depth=N, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    pubs = [array, latched]
    deadline = time.monotonic() + WAIT_S
    while not all(p.get_subscription_count() >= 1 for p in pubs):
        if time.monotonic() > deadline:
            sys.exit('no recorder subscribed')
        time.sleep(0.02)
    for i in range(N):
        array.publish(Float64MultiArray(data=[float(i), 0.5 * i]))
        msg = JointState(name=['q'], position=[0.01 * i])
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1000, 2_000_000 * i
        latched.publish(msg)
        time.sleep(0.002)
    for p in pubs:
        if not p.wait_for_all_acked(Duration(seconds=WAIT_S)):
            sys.exit(f'{p.topic_name}: messages not acknowledged')
    Path(marker).write_text('done')
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    _publish(sys.argv[1])
