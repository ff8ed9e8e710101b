"""Bag recording over DDS between real processes, and bag reading without ROS.

The recorder runs as the ``bag_recorder`` node in its own process; publishers run this file as
a script (``python test_bag.py <mode> <marker> ...``) so that the values they publish and the
values the tests expect come from the same functions below.  A publisher writes a marker file
once its reliable publishers report every message acknowledged by the recorder; the tests poll
that marker before they signal the recorder.
"""
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.duration import Infinite
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import QosReliability
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from robust_control_ros.bags import BagError, bag_topics, read_bag, salvage_bag
from robust_control_ros.ros.bag import bag_qos, subscription_qos

THIS = Path(__file__).resolve()
K = 10           # messages per topic in the contents test
N = 200          # numbered messages that must survive SIGINT / SIGKILL
WAIT_S = 60.0    # upper bound for anything the tests wait for (never asserted)

ARRAY, JOINTS, DIAG = '/t/array', '/t/joint_states', '/diagnostics'
IGNORED, COUNT = '/t/ignored', '/count'


# -- what the publishers send, and what the bag must hold -----------------------------------

def array_fields(i):
    return {'data': [float(i), 0.5 * i, -float(i)], 'label': 'u', 'size': 3, 'stride': 3}


def joint_fields(i):
    return {'sec': 100 + i, 'nanosec': 1000 * i, 'frame_id': 'base', 'name': ['lever', 'spring'],
            'position': [0.1 * i, 0.2 * i], 'velocity': [float(i), -float(i)], 'effort': []}


def diag_fields(i):
    return {'sec': 200 + i, 'level': 1, 'name': 'loop', 'message': f'tick {i}',
            'hardware_id': 'sim', 'values': [('i', str(i))]}


def recorded_array(m):
    dim = m.layout.dim[0]
    return {'data': m.data.tolist(), 'label': dim.label, 'size': dim.size, 'stride': dim.stride}


def recorded_joint(m):
    return {'sec': m.header.stamp.sec, 'nanosec': m.header.stamp.nanosec,
            'frame_id': m.header.frame_id, 'name': list(m.name), 'position': m.position.tolist(),
            'velocity': m.velocity.tolist(), 'effort': m.effort.tolist()}


def recorded_diag(m):
    s = m.status[0]
    return {'sec': m.header.stamp.sec, 'level': int(s.level), 'name': s.name, 'message': s.message,
            'hardware_id': s.hardware_id, 'values': [(kv.key, kv.value) for kv in s.values]}


# -- process helpers ------------------------------------------------------------------------

def _env(domain_id):
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain_id),
               PYTHONUNBUFFERED='1', RCUTILS_COLORIZED_OUTPUT='0')
    return env


def _recorder(bag, domain_id, *params):
    args = [sys.executable, '-m', 'robust_control_ros.nodes.bag_recorder', '--ros-args',
            '-p', f'output:={bag}']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, env=_env(domain_id), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _publisher(mode, marker, domain_id):
    return subprocess.Popen([sys.executable, str(THIS), mode, str(marker)], env=_env(domain_id),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(condition, what, procs):
    deadline = time.monotonic() + WAIT_S
    while not condition():
        for proc in procs:
            if proc.poll() is not None:
                out, err = proc.communicate()
                pytest.fail(f'process {proc.args[1:3]} ended (status {proc.returncode}) while '
                            f'waiting for {what}:\n{out}\n{err}')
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


# -- tests without DDS ----------------------------------------------------------------------

def _profile(reliability, durability=DurabilityPolicy.VOLATILE):
    return QoSProfile(depth=10, reliability=reliability, durability=durability)


def test_subscription_qos_reliable_only_when_every_publisher_is_reliable():
    reliable = _profile(ReliabilityPolicy.RELIABLE)
    best_effort = _profile(ReliabilityPolicy.BEST_EFFORT)
    assert subscription_qos([reliable, reliable], 7).reliability == ReliabilityPolicy.RELIABLE
    mixed = subscription_qos([reliable, best_effort], 7)
    assert mixed.reliability == ReliabilityPolicy.BEST_EFFORT
    assert subscription_qos([best_effort], 7).reliability == ReliabilityPolicy.BEST_EFFORT
    assert subscription_qos([], 7).reliability == ReliabilityPolicy.BEST_EFFORT
    assert subscription_qos([reliable], 7).depth == 7


def test_subscription_qos_transient_local_only_when_every_publisher_is_latched():
    latched = _profile(ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)
    volatile = _profile(ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)
    assert subscription_qos([latched]).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert subscription_qos([latched, volatile]).durability == DurabilityPolicy.VOLATILE


def test_offered_qos_infinite_duration_is_stored_as_rmw_infinite():
    qos = bag_qos(QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
                             deadline=Infinite))
    assert qos.reliability == QosReliability.BEST_EFFORT
    assert qos.depth == 5
    assert (qos.deadline.sec, qos.deadline.nsec) == (9223372036, 854775807)


def test_read_bag_of_a_bag_written_without_ros(tmp_path):
    store = get_typestore(Stores.ROS2_KILTED)
    Array = store.types['std_msgs/msg/Float64MultiArray']
    Layout = store.types['std_msgs/msg/MultiArrayLayout']
    bag = tmp_path / 'plain'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection(ARRAY, Array.__msgtype__, typestore=store)
        for i in range(3):
            msg = Array(layout=Layout(dim=[], data_offset=0), data=np.array([float(i)]))
            writer.write(conn, 1000 + i, store.serialize_cdr(msg, Array.__msgtype__))
    assert bag_topics(bag) == {ARRAY: ('std_msgs/msg/Float64MultiArray', 3)}
    assert [(t, m.data.tolist()) for t, m in read_bag(bag)[ARRAY]] == [
        (1000, [0.0]), (1001, [1.0]), (1002, [2.0])]
    with pytest.raises(KeyError, match='/missing'):
        read_bag(bag, topics=['/missing'])


def _offered(reliability, durability='VOLATILE', lifespan=(9223372036, 854775807)):
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosTime
    infinite = QosTime(9223372036, 854775807)
    return Qos(QosHistory.UNKNOWN, 0, getattr(QosReliability, reliability), getattr(QosDurability, durability),
               infinite, QosTime(*lifespan), QosLiveliness.AUTOMATIC, infinite, False)


def test_playback_qos_follows_the_recorded_offers():
    from rclpy.duration import Duration
    from robust_control_ros.ros.bag_player import playback_qos
    assert playback_qos([_offered('BEST_EFFORT')] * 2).reliability == ReliabilityPolicy.BEST_EFFORT
    mixed = playback_qos([_offered('BEST_EFFORT'), _offered('RELIABLE')])
    assert mixed.reliability == ReliabilityPolicy.RELIABLE    # serves both kinds of subscriber
    assert playback_qos([]).reliability == ReliabilityPolicy.RELIABLE
    latched = playback_qos([_offered('RELIABLE', 'TRANSIENT_LOCAL')])
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert playback_qos([_offered('RELIABLE', 'TRANSIENT_LOCAL'), _offered('RELIABLE')]).durability == \
        DurabilityPolicy.VOLATILE
    assert playback_qos([_offered('RELIABLE')], depth=500).depth == 500   # discovery reports no depth
    assert playback_qos([_offered('RELIABLE', lifespan=(2, 0))]).lifespan == Duration(seconds=2)


def test_header_stamp_reader_reads_the_stamp_of_stamped_types_only():
    from robust_control_ros.ros.bag_player import header_stamp_reader
    store = get_typestore(Stores.ROS2_KILTED)
    Joint = store.types['sensor_msgs/msg/JointState']
    Header = store.types['std_msgs/msg/Header']
    Stamp = store.types['builtin_interfaces/msg/Time']
    msg = Joint(header=Header(stamp=Stamp(sec=12, nanosec=345), frame_id='x'), name=[],
                position=np.array([]), velocity=np.array([]), effort=np.array([]))
    for serialize in (store.serialize_cdr, lambda m, t: store.serialize_cdr(m, t, little_endian=False)):
        raw = bytes(serialize(msg, Joint.__msgtype__))
        assert header_stamp_reader(store, Joint.__msgtype__)(raw) == 12 * 10**9 + 345
    assert header_stamp_reader(store, 'std_msgs/msg/Float64MultiArray') is None


# -- tests over DDS -------------------------------------------------------------------------

def test_counts_follow_received_messages_and_close_is_idempotent(tmp_path, monkeypatch):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from robust_control_ros.ros.bag import BagRecorder

    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', '74')
    context = Context()
    rclpy.init(args=[], context=context, domain_id=74)
    try:
        node = Node('test_bag_recorder', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        pub = node.create_publisher(Float64MultiArray, COUNT, QoSProfile(
            depth=K, reliability=ReliabilityPolicy.RELIABLE))
        recorder = BagRecorder(node, tmp_path / 'bag', topics=[COUNT])
        with pytest.raises(FileExistsError):
            BagRecorder(node, tmp_path / 'bag')
        deadline = time.monotonic() + WAIT_S
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        for i in range(K):
            pub.publish(Float64MultiArray(data=[float(i)]))
        while recorder.counts.get(COUNT, 0) < K and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert recorder.counts == {COUNT: K}
        recorder.close()
        assert recorder.closed
        recorder.close()
        pub.publish(Float64MultiArray(data=[float(K)]))
        executor.spin_once(timeout_sec=0.05)
        assert recorder.counts == {COUNT: K}
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert bag_topics(tmp_path / 'bag') == {COUNT: ('std_msgs/msg/Float64MultiArray', K)}
    with Reader(tmp_path / 'bag') as reader:
        assert reader.ros_distro == os.environ.get('ROS_DISTRO', 'kilted')   # not rosbags'


@pytest.mark.slow
def test_recorded_contents_equal_published_for_three_message_types(tmp_path):
    bag, marker = tmp_path / 'bag', tmp_path / 'published'
    recorder = _recorder(bag, 70, f"exclude:=['{IGNORED}']")
    publisher = _publisher('contents', marker, 70)
    try:
        _wait_for(marker.exists, 'the publisher to finish', [recorder, publisher])
        assert _finish(publisher)[0] == 0
        stop_ns = time.time_ns()
        status, _, err = _finish(recorder, signal.SIGINT)
    finally:
        _reap(recorder, publisher)
    assert status == 0, err
    assert 'Traceback' not in err

    topics = bag_topics(bag)
    assert set(topics) == {ARRAY, JOINTS, DIAG}
    assert topics[ARRAY] == ('std_msgs/msg/Float64MultiArray', K)
    assert topics[JOINTS] == ('sensor_msgs/msg/JointState', K)
    content = read_bag(bag)
    # /diagnostics also carries the recorder's own status (it reports its counts there): set it apart
    own = [m for _, m in content[DIAG] if m.status[0].name.startswith('bag_recorder')]
    content[DIAG] = [(t, m) for t, m in content[DIAG] if not m.status[0].name.startswith('bag_recorder')]
    assert topics[DIAG][1] == K + len(own)
    assert [recorded_array(m) for _, m in content[ARRAY]] == [array_fields(i) for i in range(K)]
    assert [recorded_joint(m) for _, m in content[JOINTS]] == [joint_fields(i) for i in range(K)]
    assert [recorded_diag(m) for _, m in content[DIAG]] == [diag_fields(i) for i in range(K)]

    # log times are receive times on the (system) ROS clock
    start_ns = int(marker.read_text())
    for topic, messages in content.items():
        stamps = [t for t, _ in messages]
        assert stamps == sorted(stamps), topic
        assert start_ns <= stamps[0] and stamps[-1] <= stop_ns, topic

    # the best-effort publisher was matched, and each topic carries its publisher's QoS
    with Reader(bag) as reader:
        offered = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert [q.reliability for q in offered[JOINTS]] == [QosReliability.BEST_EFFORT]
    assert [q.reliability for q in offered[ARRAY]] == [QosReliability.RELIABLE]


@pytest.mark.slow
def test_sigint_keeps_every_message_published_before_the_signal(tmp_path):
    bag, marker = tmp_path / 'bag', tmp_path / 'acked'
    recorder = _recorder(bag, 71, f"topics:=['{COUNT}']")
    publisher = _publisher('count', marker, 71)
    try:
        _wait_for(marker.exists, f'{N} messages acknowledged', [recorder, publisher])
        status, _, err = _finish(recorder, signal.SIGINT)   # the publisher is still publishing
    finally:
        _reap(recorder, publisher)
    assert status == 0, err
    assert 'Traceback' not in err
    assert 'bag closed' in err

    with Reader(bag) as reader:
        (connection,) = reader.connections
        assert connection.topic == COUNT
        assert connection.msgcount >= N
    values = [int(m.data[0]) for _, m in read_bag(bag, topics=[COUNT])[COUNT]]
    assert values == list(range(len(values)))    # in order, no gap, no duplicate
    assert len(values) >= N


def test_existing_output_directory_is_refused(tmp_path):
    existing = tmp_path / 'old_bag'
    existing.mkdir()
    (existing / 'keep.txt').write_text('previous run')
    status, _, err = _finish(_recorder(existing, 72))
    assert status not in (0, None)
    assert 'Traceback' not in err
    assert 'output' in err and 'exists already' in err and str(existing) in err
    assert sorted(p.name for p in existing.iterdir()) == ['keep.txt']
    assert (existing / 'keep.txt').read_text() == 'previous run'


@pytest.mark.slow
def test_data_flushed_before_sigkill_is_salvaged(tmp_path):
    bag, marker = tmp_path / 'bag', tmp_path / 'acked'
    recorder = _recorder(bag, 73, f"topics:=['{COUNT}']", 'chunk_flush_period_s:=0.1')
    publisher = _publisher('count', marker, 73)
    probe = tmp_path / 'probe'

    def flushed_to_disk():
        shutil.rmtree(probe, ignore_errors=True)
        try:
            return bag_topics(salvage_bag(bag, probe)).get(COUNT, (None, 0))[1] >= N
        except BagError:   # no complete chunk on disk yet
            return False

    try:
        _wait_for(marker.exists, f'{N} messages acknowledged', [recorder, publisher])
        _wait_for(flushed_to_disk, f'{N} messages in the bag file', [recorder, publisher])
        recorder.kill()
        recorder.communicate()
    finally:
        _reap(recorder, publisher)
    with pytest.raises(FileNotFoundError):
        Reader(bag)     # no metadata.yaml: the unfinished bag is unreadable as it is
    values = [int(m.data[0]) for _, m in read_bag(salvage_bag(bag))[COUNT]]
    assert values == list(range(len(values)))
    assert len(values) >= N


# -- publisher process ----------------------------------------------------------------------

def _publish(mode, marker):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.duration import Duration
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    def array_msg(f):
        msg = Float64MultiArray(data=f['data'])
        msg.layout.dim = [MultiArrayDimension(
            label=f['label'], size=f['size'], stride=f['stride'])]
        return msg

    def joint_msg(f):
        msg = JointState(name=f['name'], position=f['position'], velocity=f['velocity'],
                         effort=f['effort'])
        msg.header.stamp.sec, msg.header.stamp.nanosec = f['sec'], f['nanosec']
        msg.header.frame_id = f['frame_id']
        return msg

    def diag_msg(f):
        status = DiagnosticStatus(
            level=bytes([f['level']]), name=f['name'], message=f['message'],
            hardware_id=f['hardware_id'],
            values=[KeyValue(key=k, value=v) for k, v in f['values']])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp.sec = f['sec']
        return msg

    def wait_matched(pubs):
        deadline = time.monotonic() + WAIT_S
        while not all(p.get_subscription_count() >= 1 for p in pubs):
            if time.monotonic() > deadline:
                sys.exit(f'no recorder subscribed to {[p.topic_name for p in pubs]}')
            time.sleep(0.02)

    def wait_acked(pubs):
        for p in pubs:
            if not p.wait_for_all_acked(Duration(seconds=WAIT_S)):
                sys.exit(f'{p.topic_name}: messages not acknowledged')

    rclpy.init()
    node = Node('test_bag_publisher')
    reliable = QoSProfile(depth=N, reliability=ReliabilityPolicy.RELIABLE)
    if mode == 'contents':
        array = node.create_publisher(Float64MultiArray, ARRAY, reliable)
        joints = node.create_publisher(
            JointState, JOINTS, QoSProfile(depth=K, reliability=ReliabilityPolicy.BEST_EFFORT))
        latched = QoSProfile(depth=K, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        diag = node.create_publisher(DiagnosticArray, DIAG, latched)
        ignored = node.create_publisher(Float64MultiArray, IGNORED, reliable)
        wait_matched([array, joints, diag])
        start_ns = time.time_ns()
        for i in range(K):
            array.publish(array_msg(array_fields(i)))
            joints.publish(joint_msg(joint_fields(i)))
            diag.publish(diag_msg(diag_fields(i)))
            ignored.publish(array_msg(array_fields(i)))
            time.sleep(0.002)
        wait_acked([array, diag])
        time.sleep(0.3)  # best effort has no acknowledgement: margin for the loopback delivery
        Path(marker).write_text(str(start_ns))
    elif mode == 'count':
        count = node.create_publisher(Float64MultiArray, COUNT, QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        wait_matched([count])
        for i in range(N):
            count.publish(Float64MultiArray(data=[float(i)]))
        wait_acked([count])
        Path(marker).write_text(str(N))
        i, end = N, time.monotonic() + WAIT_S
        while time.monotonic() < end:   # go on until the test ends this process
            count.publish(Float64MultiArray(data=[float(i)]))
            i += 1
            time.sleep(0.005)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    _publish(sys.argv[1], sys.argv[2])
