"""The recorder benchmark: a publisher process, the runner's recorder here, every message counted."""
import pytest

from robust_control_ros.ros.executors import executor_kind, make_executor
from robust_control_ros.ros.recording_bench import measure_recording

pytestmark = pytest.mark.slow

DOMAIN_ID = 64


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_a_light_stream_reaches_the_bag_whole_on_either_executor(monkeypatch, kind):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(DOMAIN_ID))
    result = measure_recording(kind, 200.0, duration_s=1.0, topics=2)
    assert result['kind'] == kind
    assert 380 <= result['offered'] <= 402          # 2 topics x 200 Hz x 1 s, +-1 period per topic
    assert result['recorded'] == result['offered'] and result['lost'] == 0
    assert result['cpu_us_per_message'] > 0.0


def test_the_runner_executor_follows_the_environment(monkeypatch):
    from rclpy.executors import SingleThreadedExecutor
    monkeypatch.setenv('ROBUST_CONTROL_EXECUTOR', 'single')
    assert executor_kind() == 'single'
    monkeypatch.setenv('ROBUST_CONTROL_EXECUTOR', 'events')
    assert executor_kind() == 'events'       # rclpy of the Kilted wheels has it
    monkeypatch.delenv('ROBUST_CONTROL_EXECUTOR')
    assert executor_kind() == 'events'
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    try:
        assert isinstance(make_executor(context, 'single'), SingleThreadedExecutor)
        assert not isinstance(make_executor(context, 'events'), SingleThreadedExecutor)
    finally:
        rclpy.try_shutdown(context=context)
