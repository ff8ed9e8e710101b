"""Fixtures for tests that run nodes as separate processes over DDS on this host only."""
import os
import signal
import subprocess
import sys
import time

import pytest

#: Domain ids 50–59 belong to these tests (other test folders use other ranges).
DOMAIN_ID = '53'


@pytest.fixture
def ros_env(monkeypatch):
    """DDS confined to localhost on a test domain, for this process and the node processes."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', DOMAIN_ID)
    monkeypatch.setenv('PYTHONUNBUFFERED', '1')
    return dict(os.environ)


class NodeProcess:
    """A node executable in its own process; output captured for assertions."""

    def __init__(self, module, args, env):
        self.process = subprocess.Popen([sys.executable, '-m', module, '--ros-args', *args], env=env,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def stop(self, sig=signal.SIGINT, timeout=15.0):
        if self.process.poll() is None:
            self.process.send_signal(sig)
        try:
            out, err = self.process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            out, err = self.process.communicate()
        return self.process.returncode, out, err


@pytest.fixture
def start_node(ros_env):
    started = []

    def start(module, *args):
        node = NodeProcess(module, list(args), ros_env)
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()


@pytest.fixture
def probe(ros_env, ros_context):
    """An in-process rclpy node with its own context for publishing/subscribing in tests."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = ros_context
    node = rclpy.create_node('test_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin_until(predicate, timeout=20.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            executor.spin_once(timeout_sec=0.02)
        return predicate()

    node.spin_until = spin_until
    node.executor_ = executor
    yield node
    executor.shutdown()
    node.destroy_node()


@pytest.fixture
def late_start_requests(monkeypatch):
    """``delay(seconds)``: every service request of this process leaves that late (the runner's start requests),
    as on a loaded machine where a request reaches its node many periods after it was sent."""
    import rclpy.client
    call_async = rclpy.client.Client.call_async

    def delay(seconds):
        def late_call(self, request):
            time.sleep(seconds)
            return call_async(self, request)
        monkeypatch.setattr(rclpy.client.Client, 'call_async', late_call)
    return delay


LATE_READER_SITECUSTOMIZE = '''
import os, sys
if os.environ.get('LATE_READER_NODE', '?') in ' '.join(sys.orig_argv):
    import rclpy.node
    create = rclpy.node.Node.create_subscription

    def create_late(self, msg_type, topic, callback, qos_profile, **kwargs):
        if topic != os.environ['LATE_READER_TOPIC']:
            return create(self, msg_type, topic, callback, qos_profile, **kwargs)
        def now():
            timer.cancel()
            create(self, msg_type, topic, callback, qos_profile, **kwargs)
        timer = self.create_timer(float(os.environ['LATE_READER_DELAY_S']), now)

    rclpy.node.Node.create_subscription = create_late
'''


@pytest.fixture
def late_reader(tmp_path):
    """``env_with(env, node, topic, seconds)``: ``env`` in which the node process ``node`` creates its
    subscription to ``topic`` that late, as when DDS matches one reader seconds after the others on a loaded
    machine (a ``sitecustomize`` on the child's PYTHONPATH wraps ``Node.create_subscription``)."""
    site = tmp_path / 'late_reader_site'
    site.mkdir()
    (site / 'sitecustomize.py').write_text(LATE_READER_SITECUSTOMIZE)

    def env_with(env, node, topic, seconds):
        path = os.pathsep.join(p for p in (str(site), env.get('PYTHONPATH', '')) if p)
        return dict(env, PYTHONPATH=path, LATE_READER_NODE=node, LATE_READER_TOPIC=topic,
                    LATE_READER_DELAY_S=str(seconds))
    return env_with


SLOW_BOARD_SITECUSTOMIZE = '''
import os, sys, time
if 'can_bridge' in ' '.join(sys.orig_argv):
    from robust_control_ros.can import sim_board
    answer = sim_board.SimulatedBoard._on_message
    every, delay = int(os.environ['SLOW_BOARD_EVERY']), float(os.environ['SLOW_BOARD_DELAY_S'])

    def answer_late(self, msg):
        if self.cycles % every == every - 1:
            time.sleep(delay)
        answer(self, msg)

    sim_board.SimulatedBoard._on_message = answer_late
'''


@pytest.fixture
def slow_board(tmp_path):
    """``env_with(env, every, seconds)``: ``env`` in which the simulated DBC board of a ``can_bridge`` process
    answers every ``every``-th command frame that late, as when the bridge's process is busy on a loaded machine
    (a ``sitecustomize`` on the child's PYTHONPATH wraps ``SimulatedBoard._on_message``)."""
    site = tmp_path / 'slow_board_site'
    site.mkdir()
    (site / 'sitecustomize.py').write_text(SLOW_BOARD_SITECUSTOMIZE)

    def env_with(env, every, seconds):
        path = os.pathsep.join(p for p in (str(site), env.get('PYTHONPATH', '')) if p)
        return dict(env, PYTHONPATH=path, SLOW_BOARD_EVERY=str(every), SLOW_BOARD_DELAY_S=str(seconds))
    return env_with
