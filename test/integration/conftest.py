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


#: The longest reply wait and watchdog times a scenario's ``ros:`` section allows, s.  Tests of a lock-step loop's
#: mathematics over DDS use them: on a busy machine the loop then runs slower instead of holding a late reply.
PATIENT_ROS = {'command_wait': 1.0, 'command_timeout': 3.0, 'measurement_timeout': 3.0}


def patient_scenario(name, tmp_path, **changes):
    """Path of the shipped scenario ``name`` with the ``PATIENT_ROS`` times in its ``ros:`` section.

    ``changes`` replace top-level keys; ``cases`` and ``criteria`` may also be callables filtering the lists.
    """
    import yaml
    from robust_control_ros.resources import config_path
    raw = yaml.safe_load(config_path('scenarios', f'{name}.yaml').read_text())
    for key, value in changes.items():
        raw[key] = [item for item in raw[key] if value(item)] if callable(value) else value
    raw['ros'] = {**(raw.get('ros') or {}), **PATIENT_ROS}
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


def start_run_until_recording(args, env, timeout_s=90.0):
    """``robust-control <args>`` as a process, returned once it says it records (its stderr up to then too)."""
    process = subprocess.Popen([sys.executable, '-m', 'robust_control_ros.cli', *args], env=env,
                               stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout_s
    seen = ''
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        seen += line
        if 'recording to' in line or not line:
            break
    assert 'recording to' in seen, seen
    return process, seen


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


def _site_env(site_dir, source):
    """``with_site(env, **variables)``: ``env`` with ``source`` as the ``sitecustomize`` of the child processes
    (written into ``site_dir``, put first on their PYTHONPATH) and the variables it reads."""
    site_dir.mkdir()
    (site_dir / 'sitecustomize.py').write_text(source)

    def with_site(env, **variables):
        path = os.pathsep.join(p for p in (str(site_dir), env.get('PYTHONPATH', '')) if p)
        return dict(env, PYTHONPATH=path, **variables)
    return with_site


@pytest.fixture
def late_reader(tmp_path):
    """``env_with(env, node, topic, seconds)``: ``env`` in which the node process ``node`` creates its
    subscription to ``topic`` that late, as when DDS matches one reader seconds after the others on a loaded
    machine (a ``sitecustomize`` on the child's PYTHONPATH wraps ``Node.create_subscription``)."""
    with_site = _site_env(tmp_path / 'late_reader_site', LATE_READER_SITECUSTOMIZE)

    def env_with(env, node, topic, seconds):
        return with_site(env, LATE_READER_NODE=node, LATE_READER_TOPIC=topic, LATE_READER_DELAY_S=str(seconds))
    return env_with


SLOW_CALL_SITECUSTOMIZE = '''
import importlib, itertools, os, sys, time
if os.environ.get('SLOW_CALL_NODE', '?') in ' '.join(sys.orig_argv):
    module, _, qualname = os.environ['SLOW_CALL_TARGET'].partition(':')
    owner_name, _, method = qualname.rpartition('.')
    owner = getattr(importlib.import_module(module), owner_name)
    call = getattr(owner, method)
    every, delay = int(os.environ['SLOW_CALL_EVERY']), float(os.environ['SLOW_CALL_DELAY_S'])
    calls = itertools.count(1)

    def slow(*args, **kwargs):
        if next(calls) % every == 0:
            time.sleep(delay)
        return call(*args, **kwargs)

    setattr(owner, method, slow)
'''


@pytest.fixture
def slow_call(tmp_path):
    """``env_with(env, node, target, every, seconds)``: ``env`` in which, in the node process ``node``, every
    ``every``-th call of ``target`` (``"module:Class.method"``) starts that late, as when a process is busy on
    a loaded machine (a ``sitecustomize`` on the child's PYTHONPATH wraps the method)."""
    with_site = _site_env(tmp_path / 'slow_call_site', SLOW_CALL_SITECUSTOMIZE)

    def env_with(env, node, target, every, seconds):
        return with_site(env, SLOW_CALL_NODE=node, SLOW_CALL_TARGET=target, SLOW_CALL_EVERY=str(every),
                         SLOW_CALL_DELAY_S=str(seconds))
    return env_with
