"""A recorder limited to a namespace (the runner's) never records another run's topics on the same domain."""
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64MultiArray

from robust_control_ros.bags import bag_topics
from robust_control_ros.ros.bag import BagRecorder

DOMAIN_ID = 94


def test_a_recorder_within_a_namespace_records_it_and_the_shared_topics_only(tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    try:
        node = rclpy.create_node('scenario_runner', context=context)
        other = rclpy.create_node('other_run', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.add_node(other)
        recorder = BagRecorder(node, tmp_path / 'bag', within='/barrier', discovery_period_s=0.05)
        publishers = {topic: other.create_publisher(Float64MultiArray, topic, 10)
                      for topic in ('/barrier/plant_state', '/pmsm/plant_state', '/diagnostics_like', '/diagnostics')}
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and recorder.counts.get('/barrier/plant_state', 0) < 5:
            for publisher in publishers.values():
                publisher.publish(Float64MultiArray(data=[1.0]))
            executor.spin_once(timeout_sec=0.05)
        for _ in range(20):                 # a little longer: the other topics had every chance
            for publisher in publishers.values():
                publisher.publish(Float64MultiArray(data=[1.0]))
            executor.spin_once(timeout_sec=0.05)
        recorder.close()
    finally:
        rclpy.shutdown(context=context)
    recorded = set(bag_topics(tmp_path / 'bag'))
    assert '/barrier/plant_state' in recorded and '/diagnostics' in recorded
    assert not recorded & {'/pmsm/plant_state', '/diagnostics_like'}, recorded
