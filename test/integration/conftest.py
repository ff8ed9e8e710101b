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
