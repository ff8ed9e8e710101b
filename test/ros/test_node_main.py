"""The start-up warning of every node when others on the network can publish to it (node_main)."""
import pytest

from robust_control_ros.ros.node_main import open_discovery_warning, run_node, warn_open_discovery

VARIABLES = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY', 'ROS_SECURITY_ENABLE')


@pytest.mark.parametrize('env', [
    {},
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'},
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT', 'ROS_SECURITY_ENABLE': 'false'},
    {'ROS_LOCALHOST_ONLY': '0'},
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_LOCALHOST_ONLY': '1'},   # the range is what counts
])
def test_open_discovery_without_security_is_named_in_one_line(env):
    text = open_discovery_warning(env)
    assert text is not None and '\n' not in text
    assert all(name in text for name in VARIABLES)


@pytest.mark.parametrize('env', [
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'},
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'localhost'},
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'},
    {'ROS_LOCALHOST_ONLY': '1'},
    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_SECURITY_ENABLE': 'true'},
])
def test_host_only_discovery_or_security_gives_no_warning(env):
    assert open_discovery_warning(env) is None


class _Logger:
    def __init__(self):
        self.warnings = []

    def warning(self, text):
        self.warnings.append(text)


class _Node:
    def __init__(self):
        self.logger = _Logger()

    def get_logger(self):
        return self.logger


def test_a_node_logs_the_warning_once():
    node = _Node()
    assert warn_open_discovery(node, {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}) is not None
    assert len(node.logger.warnings) == 1 and 'ROS_SECURITY_ENABLE' in node.logger.warnings[0]
    assert warn_open_discovery(_Node(), {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}) is None


def test_run_node_warns_at_start_on_open_discovery(monkeypatch):
    """run_node logs the warning once through the node it built, then runs it.  No DDS: rclpy's init and the
    executor are stand-ins, so the open discovery range of the environment reaches nothing."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')
    monkeypatch.delenv('ROS_SECURITY_ENABLE', raising=False)
    monkeypatch.setattr('robust_control_ros.ros.node_main.rclpy.init', lambda **_: None)
    monkeypatch.setattr('robust_control_ros.ros.node_main.rclpy.try_shutdown', lambda **_: None)
    monkeypatch.setattr('robust_control_ros.ros.node_main.make_executor', lambda: _Executor())
    built = []

    class Quick(_Node):
        def __init__(self):
            super().__init__()
            self.ran = False
            built.append(self)

        def run(self, executor, stop):
            self.ran = True

        def destroy_node(self):
            pass

    assert run_node(Quick, args=[]) == 0
    assert len(built) == 1 and built[0].ran and len(built[0].logger.warnings) == 1
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET' in built[0].logger.warnings[0]


class _Executor:
    def add_node(self, node):
        pass

    def wake(self):
        pass
