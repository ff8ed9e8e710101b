"""The live view over real DDS and a real WebSocket: a Foxglove client receives the namespace's messages.

The client speaks the Foxglove WebSocket protocol as the Foxglove app does: serverInfo, advertise, subscribe,
then binary message-data frames (opcode 0x01, subscription id u32, log time u64 ns, the CDR payload), which
are decoded here with rclpy into real messages.
"""
import json
import os
import queue
import re
import struct
import subprocess
import sys
import threading
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.serialization import deserialize_message
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from websockets.sync.client import connect

from robust_control_ros.barrier import topics
from robust_control_ros.errors import ConfigError
from robust_control_ros.records import multiarray_rows
from robust_control_ros.ros.live_view import live_view_command

DOMAIN_ID = 77
NAMESPACE = '/lv_test'
#: The subprotocol the foxglove-sdk server speaks (its v1 protocol; the app offers it).
SUBPROTOCOL = 'foxglove.sdk.v1'
LABELS = ('stamp', 'theta_m', 'i_mean')
TIMEOUT_S = 90.0


class LiveViewProcess:
    """The ``live_view`` node in its own process, its output read line by line."""

    def __init__(self, namespace, port):
        env = {**os.environ, 'PYTHONUNBUFFERED': '1'}
        self.process = subprocess.Popen(live_view_command(namespace, port), env=env, text=True,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.lines = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.process.stdout:
            self.lines.put(line.rstrip('\n'))

    def url(self, timeout=TIMEOUT_S):
        """The address the node prints once its server listens."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                if self.process.poll() is not None:
                    break
                continue
            if line.startswith('live view: '):
                return line[len('live view: '):]
        raise AssertionError(f'no "live view:" line; exit status {self.process.poll()}, '
                             f'stderr: {self.stop()[1]}')

    def stop(self, timeout=30.0):
        if self.process.poll() is None:
            self.process.send_signal(2)
        try:
            _, err = self.process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            _, err = self.process.communicate()
        return self.process.returncode, err


@pytest.fixture
def live_view(ros_context):
    started = []

    def start(namespace=NAMESPACE, port=0):
        view = LiveViewProcess(namespace, port)
        started.append(view)
        return view

    yield start
    for view in started:
        view.stop()


@pytest.fixture
def publishers(ros_context):
    """Publishes, every 20 ms from a thread, a labelled array and joint states in the namespace, an array
    outside it and a diagnostics array: ``start()`` begins, the fixture's teardown ends it."""
    import rclpy
    node = rclpy.create_node('live_view_test_publisher', context=ros_context)
    state = node.create_publisher(Float64MultiArray, f'{NAMESPACE}/plant_state', 10)
    joints = node.create_publisher(JointState, f'{NAMESPACE}/joint_states', 10)
    elsewhere = node.create_publisher(Float64MultiArray, '/elsewhere/plant_state', 10)
    diagnostics = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
    stop = threading.Event()

    def publish():
        k = 0
        while not stop.wait(0.02):
            msg = Float64MultiArray()
            msg.layout.dim = [MultiArrayDimension(label=','.join(LABELS), size=3, stride=3)]
            msg.data = [float(k), 0.5 * k, -2.0 * k]
            state.publish(msg)
            elsewhere.publish(msg)
            js = JointState(name=['motor', 'bar'], position=[0.1 * k, 0.01 * k])
            joints.publish(js)
            if k % 10 == 0:
                diagnostics.publish(DiagnosticArray(status=[DiagnosticStatus(name='live_view_test: probe')]))
            k += 1

    thread = threading.Thread(target=publish, daemon=True)
    yield thread.start
    stop.set()
    if thread.is_alive():
        thread.join(timeout=5.0)
    node.destroy_node()


class FoxgloveClient:
    """A minimal client of the Foxglove WebSocket protocol on an open ``websockets`` connection."""

    def __init__(self, ws):
        self.ws = ws
        self.server_info = None
        self.channels = {}          # topic -> advertised channel
        self.frames = []            # (subscription id, log time ns, payload)
        self.statuses = []          # the server's status messages (warnings, errors)
        self.subscriptions = {}     # subscription id -> topic
        self._retried = set()

    def receive_until(self, done, timeout=TIMEOUT_S):
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            try:
                message = self.ws.recv(timeout=max(0.1, deadline - time.monotonic()))
            except TimeoutError:
                break
            if isinstance(message, bytes):
                if message[0] == 0x01:       # message data
                    subscription, log_time = struct.unpack_from('<IQ', message, 1)
                    self.frames.append((subscription, log_time, message[13:]))
                continue
            op = json.loads(message)
            if op['op'] == 'serverInfo':
                self.server_info = op
            elif op['op'] == 'advertise':
                self.channels.update({channel['topic']: channel for channel in op['channels']})
            elif op['op'] == 'status':
                self.statuses.append(op)
                self._subscribe_again(op['message'])
        return done()

    def _subscribe_again(self, message):
        """The SDK server (0.30.3) can advertise a channel a moment before it accepts subscriptions to it: a
        subscribe sent at once is then refused with "Unknown channel ID: <id>".  Send it again, once."""
        match = re.fullmatch(r'Unknown channel ID: (\d+)', message)
        if not match:
            return
        for subscription_id, topic in list(self.subscriptions.items()):
            if self.channels[topic]['id'] == int(match[1]) and subscription_id not in self._retried:
                self._retried.add(subscription_id)
                time.sleep(0.2)
                self.subscribe(subscription_id, topic)

    def subscribe(self, subscription_id, topic):
        self.subscriptions[subscription_id] = topic
        channel = self.channels[topic]
        self.ws.send(json.dumps({'op': 'subscribe',
                                 'subscriptions': [{'id': subscription_id, 'channelId': channel['id']}]}))

    def payloads(self, subscription_id):
        return [payload for sid, _, payload in self.frames if sid == subscription_id]


def _connect(url):
    return connect(url, subprotocols=[SUBPROTOCOL], open_timeout=TIMEOUT_S, proxy=None, max_size=None)


def test_client_decodes_the_labelled_arrays_and_joint_states_of_the_namespace(live_view, publishers):
    view = live_view()
    url = view.url()
    assert url.startswith('ws://127.0.0.1:')
    publishers()       # the topics appear after the view is up: picked up by its graph poll
    with _connect(url) as ws:
        client = FoxgloveClient(ws)
        assert client.receive_until(lambda: client.server_info is not None and {
            f'{NAMESPACE}/plant_state', f'{NAMESPACE}/joint_states', '/diagnostics'} <= set(client.channels))
        state = client.channels[f'{NAMESPACE}/plant_state']
        assert (state['encoding'], state['schemaEncoding'], state['schemaName']) == (
            'cdr', 'ros2msg', 'std_msgs/msg/Float64MultiArray')
        # the full definition: the nested layout types are in the schema text
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(state['schema'], 'std_msgs/msg/Float64MultiArray'))
        assert {'std_msgs/msg/MultiArrayLayout', 'std_msgs/msg/MultiArrayDimension'} <= set(store.fielddefs)
        assert client.channels[f'{NAMESPACE}/joint_states']['schemaName'] == 'sensor_msgs/msg/JointState'
        assert client.channels['/diagnostics']['schemaName'] == 'diagnostic_msgs/msg/DiagnosticArray'
        assert '/elsewhere/plant_state' not in client.channels

        client.subscribe(1, f'{NAMESPACE}/plant_state')
        client.subscribe(2, f'{NAMESPACE}/joint_states')
        assert client.receive_until(lambda: len(client.payloads(1)) >= 5 and len(client.payloads(2)) >= 5)
    stamps = []
    for payload in client.payloads(1):
        labels, rows = multiarray_rows(deserialize_message(payload, Float64MultiArray))
        assert tuple(labels) == LABELS
        (k, theta_m, i_mean), = rows
        assert (theta_m, i_mean) == (0.5 * k, -2.0 * k)
        stamps.append(k)
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    for payload in client.payloads(2):
        msg = deserialize_message(payload, JointState)
        assert list(msg.name) == ['motor', 'bar']
        assert msg.position[1] == pytest.approx(0.1 * msg.position[0])
    log_times = [t for sid, t, _ in client.frames if sid == 1]
    assert log_times == sorted(log_times) and log_times[0] > 0
    assert view.stop()[0] == 0


def test_a_port_in_use_is_refused_with_one_line_and_exit_status_2(live_view):
    first = live_view()
    port = int(first.url().rsplit(':', 1)[1])
    second = live_view(port=port)
    second.process.wait(timeout=TIMEOUT_S)
    status, err = second.stop()
    assert status == 2
    errors = [line for line in err.splitlines() if 'configuration error' in line]
    assert len(errors) == 1 and f'127.0.0.1:{port} is in use' in errors[0] and 'port' in errors[0]
    assert first.process.poll() is None     # the first view is unharmed


def test_the_barrier_plant_simulator_streams_plant_state_with_its_labels(live_view, tmp_path):
    """A real plant_simulator of the barrier (no controller: it holds duty 0 and keeps its period)."""
    env = {**os.environ, 'PYTHONUNBUFFERED': '1'}
    log = tmp_path / 'plant_simulator.log'
    with open(log, 'wb') as out:
        plant = subprocess.Popen([sys.executable, '-m', 'robust_control_ros.nodes.plant_simulator', '--ros-args',
                                  '-r', '__ns:=/lv_barrier', '-p', 'plant.command_timeout:=1.0'],
                                 env=env, stdout=out, stderr=subprocess.STDOUT)

    def why():
        return f'plant exit status {plant.poll()}, output: {log.read_text()[-2000:]}'
    try:
        url = live_view('/lv_barrier').url()
        with _connect(url) as ws:
            client = FoxgloveClient(ws)
            assert client.receive_until(lambda: {'/lv_barrier/plant_state', '/lv_barrier/joint_states'}
                                        <= set(client.channels)), f'advertised {sorted(client.channels)}; {why()}'
            client.subscribe(7, '/lv_barrier/plant_state')
            client.subscribe(8, '/lv_barrier/joint_states')
            assert client.receive_until(lambda: len(client.payloads(7)) >= 3 and len(client.payloads(8)) >= 3), (
                f'{len(client.payloads(7))} plant_state, {len(client.payloads(8))} joint_states; channels '
                f'{ {t: c["id"] for t, c in client.channels.items()} }, server status {client.statuses}; {why()}')
    finally:
        plant.send_signal(2)
        try:
            plant.wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            plant.kill()
            plant.wait()
    times = []
    for payload in client.payloads(7):
        labels, rows = multiarray_rows(deserialize_message(payload, Float64MultiArray))
        assert tuple(labels) == topics.PLANT_STATE_LABELS
        row = dict(zip(labels, rows[0]))
        assert row['delta'] == 0.0
        times.append(row['t'])
    assert all(b > a for a, b in zip(times, times[1:]))
    for payload in client.payloads(8):
        assert tuple(deserialize_message(payload, JointState).name) == topics.JOINT_NAMES


def test_the_runner_command_starts_the_node_in_the_namespace_on_the_port():
    argv = live_view_command('/barrier', 8765)
    assert argv[:3] == [sys.executable, '-m', 'robust_control_ros.nodes.live_view']
    assert argv[3:] == ['--ros-args', '-r', '__ns:=/barrier', '-p', 'port:=8765']


@pytest.mark.parametrize('namespace, port, field', [('barrier', 8765, 'namespace'), ('/barrier', 70000, 'port'),
                                                    ('/barrier', -1, 'port'), ('/barrier', 'x', 'port')])
def test_the_runner_command_refuses_a_bad_namespace_or_port(namespace, port, field):
    with pytest.raises(ConfigError) as info:
        live_view_command(namespace, port)
    assert info.value.field == field


def test_a_run_with_live_streams_its_topics_to_a_client(tmp_path):
    """`robust-control run barrier_open --live PORT`: the runner starts the live view beside the run, says where
    it is, and a client sees the run's plant_state while the bar opens."""
    import socket
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    env = {**os.environ, 'ROS_DOMAIN_ID': str(DOMAIN_ID), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'PYTHONUNBUFFERED': '1'}
    out = tmp_path / 'run'
    run = subprocess.Popen([sys.executable, '-m', 'robust_control_ros.cli', 'run', 'barrier_open', '--out', str(out),
                            '--live', str(port)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        seen = ''
        deadline = time.monotonic() + 120
        while f'live view: ws://127.0.0.1:{port}' not in seen and time.monotonic() < deadline:
            line = run.stderr.readline()
            if not line:
                break
            seen += line
        assert f'live view: ws://127.0.0.1:{port}' in seen, seen
        url = f'ws://127.0.0.1:{port}'
        ws = None
        while ws is None and time.monotonic() < deadline:     # the node opens its server a moment after start
            try:
                ws = _connect(url)
            except OSError:
                time.sleep(0.2)
        assert ws is not None, f'no server at {url}'
        with ws:
            client = FoxgloveClient(ws)
            assert client.receive_until(lambda: '/barrier/plant_state' in client.channels), sorted(client.channels)
            client.subscribe(1, '/barrier/plant_state')
            assert client.receive_until(lambda: len(client.payloads(1)) >= 5), client.statuses
        labels, _ = multiarray_rows(deserialize_message(client.payloads(1)[0], Float64MultiArray))
        assert tuple(labels) == topics.PLANT_STATE_LABELS
        _, err = run.communicate(timeout=180)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode in (0, 3), err            # the run completed (its verdict is the barrier's own matter)
    assert 'Traceback' not in err
    assert (out / 'logs' / 'live_view.log').is_file()
