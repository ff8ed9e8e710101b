"""DDS Security enforced: an unenrolled participant cannot command the plant; an enrolled controller can.

Runs only where the installed Fast DDS has the DDS Security plugins (a full ROS 2 install); the ``ros-fastdds``
wheel of a pip-only install is built without them, and the test says so when it is skipped.
"""
import os
import subprocess
import sys
import time

import pytest

from robust_control_ros.security.fastdds import fastdds_security
from robust_control_ros.security.launch import security_launch

DOMAIN_ID = 75
SECURITY = fastdds_security()
pytestmark = pytest.mark.skipif(not SECURITY.available, reason=f'no DDS Security to enforce: {SECURITY.reason}')

#: A participant publishing the duty 0.4 on /barrier/commands every 5 ms for argv[1] seconds.
COMMANDER = '''
import sys, time
import rclpy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
rclpy.init(args=sys.argv)
node = rclpy.create_node('commander')
publisher = node.create_publisher(Float64MultiArray, '/barrier/commands', 10)
msg = Float64MultiArray(data=[0.4])
msg.layout.dim = [MultiArrayDimension(label='delta', size=1, stride=1)]
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    publisher.publish(msg)
    time.sleep(0.005)
node.destroy_node()
rclpy.shutdown()
'''


def _plain_env():
    env = {k: v for k, v in os.environ.items() if not k.startswith('ROS_SECURITY_')}
    return dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(DOMAIN_ID), PYTHONUNBUFFERED='1')


@pytest.fixture
def enrolled(tmp_path, monkeypatch):
    """The barrier plant enrolled and running, and an enrolled observer (the recorder's enclave) in this process."""
    import rclpy
    from std_msgs.msg import Float64MultiArray
    from rclpy.executors import SingleThreadedExecutor

    launch = security_launch(tmp_path / 'keystore', '/barrier',
                             ['plant_simulator', 'barrier_controller', 'bag_recorder'], domain_id=DOMAIN_ID)
    secure_env = dict(_plain_env(), **launch.env)
    plant = subprocess.Popen(
        [sys.executable, '-m', 'robust_control_ros.nodes.plant_simulator', '--ros-args', '-r', '__ns:=/barrier',
         '-p', 'plant.command_timeout:=1.0', *launch.arguments['plant_simulator'][1:]],
        env=secure_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    for key, value in launch.env.items():
        monkeypatch.setenv(key, value)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID, args=['observer', *launch.arguments['bag_recorder']])
    node = rclpy.create_node('observer', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    duties = []

    def on_state(msg):
        labels = msg.layout.dim[-1].label.split(',')
        duties.append((time.monotonic(), msg.data[labels.index('delta')]))
    node.create_subscription(Float64MultiArray, '/barrier/plant_state', on_state, 100)

    def spin(seconds, until=lambda: False):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            executor.spin_once(timeout_sec=0.02)

    def commander(*extra):
        return subprocess.Popen([sys.executable, '-c', COMMANDER, '6', '--ros-args', *extra],
                                env=secure_env if extra else _plain_env(), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
    try:
        yield {'launch': launch, 'node': node, 'duties': duties, 'spin': spin, 'commander': commander,
               'plant': plant}
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        plant.send_signal(2)
        try:
            plant.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            plant.kill()
            plant.communicate()


def _duties_while(run, proc):
    """Applied duties (plant_state) seen while ``proc`` runs."""
    start = time.monotonic()
    run['spin'](60.0, until=lambda: proc.poll() is not None)
    proc.wait(timeout=30)
    return [d for t, d in run['duties'] if t >= start]


def test_unenrolled_participant_cannot_command_the_plant(enrolled):
    run = enrolled
    run['spin'](120.0, until=lambda: len(run['duties']) >= 5)
    assert len(run['duties']) >= 5, 'the enrolled observer never received plant_state from the enrolled plant'
    seen = _duties_while(run, run['commander']())                 # no keystore: not admitted
    assert len(seen) >= 20, 'too few plant periods observed while the unenrolled participant published'
    assert all(d == 0.0 for d in seen), f'an unenrolled command reached the plant: {sorted(set(seen))}'
    # the same publisher with the controller's identity is obeyed: the plant did listen all along
    seen = _duties_while(run, run['commander']('--enclave', run['launch'].enclaves['barrier_controller']))
    assert 0.4 in seen, 'an enrolled controller could not command the plant either'


def test_enrolled_recorder_may_not_publish_commands(enrolled):
    from std_msgs.msg import Float64MultiArray
    with pytest.raises(Exception):
        enrolled['node'].create_publisher(Float64MultiArray, '/barrier/commands', 10)
