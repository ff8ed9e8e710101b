"""One publisher per stream over real DDS: a foreign node's valid-looking commands or measurements are refused,
counted and reported on /diagnostics, and have no effect; a restarted controller is taken again.  Without DDS
Security any process on the domain can publish a plant's ``commands``: a foreign node's ~0.1 s of PMSM voltages
once made the rotor run away (docs/faults.md, "foreign publisher")."""
import signal
import subprocess
import sys

import pytest
import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from robust_control_ros.bags import read_bag
from robust_control_ros.barrier import topics as barrier_topics
from robust_control_ros.ra_pkm import topics as ra_pkm_topics
from robust_control_ros.records import labelled_rows
from robust_control_ros.ros.bringup import run_scenario
from robust_control_ros.scenario import load_scenario

from .test_barrier_nodes import _Diagnostics, _array, _no_traceback, _rows
from .test_can_nodes import DRIVES, Bridge

DOMAIN_ID = '76'
PLANT = 'robust_control_ros.nodes.plant_simulator'
CONTROLLER = 'robust_control_ros.nodes.barrier_controller'
WARN_LEVEL = 1


@pytest.fixture
def ros_env(ros_env, monkeypatch):
    """The integration environment on this module's domain, for this process and the node processes."""
    monkeypatch.setenv('ROS_DOMAIN_ID', DOMAIN_ID)
    return dict(ros_env, ROS_DOMAIN_ID=DOMAIN_ID)


def _intruder(probe):
    """A second node of the probe's process, ``/intruder``: the foreign publisher (the probe spins nothing of it,
    it only publishes)."""
    node = rclpy.create_node('intruder', context=probe.context)
    return node


def _count(diagnostics, fragment, key):
    return int(float(diagnostics.value(fragment, key) or 0))


def test_a_foreign_command_publisher_is_refused_by_the_plant_and_a_restarted_controller_taken(start_node, probe):
    """Plant and idle barrier controller in lock-step (duty 0).  A foreign node sends duty 0.4 at 200 Hz for 2 s:
    the plant applies none of it (every plant_state row keeps duty 0), counts the messages, and reports them with
    the foreign node's name as a WARN; the controller's own commands go on being the reply the plant waits for.
    Then the controller is restarted (a new GID): the plant takes the new one once the old one is gone."""
    ns = '/t_lock_bar'
    plant = start_node(PLANT, '-r', f'__ns:={ns}')
    controller = start_node(CONTROLLER, '-r', f'__ns:={ns}')
    states = []
    probe.create_subscription(Float64MultiArray, f'{ns}/plant_state', states.append, 1000)
    diagnostics = _Diagnostics(probe)
    expected = f'{ns}/barrier_controller'
    assert probe.spin_until(lambda: diagnostics.value('plant_simulator', 'commands.publisher') == expected,
                            timeout=90.0), diagnostics.value('plant_simulator', 'commands.publisher')
    assert probe.spin_until(lambda: diagnostics.value('barrier_controller', 'joint_states.publisher')
                            == f'{ns}/plant_simulator', timeout=30.0)

    intruder = _intruder(probe)
    foreign = intruder.create_publisher(Float64MultiArray, f'{ns}/commands', 10)
    probe.spin_until(lambda: foreign.get_subscription_count() > 0, timeout=30.0)
    states.clear()
    sent = []
    timer = probe.create_timer(0.005, lambda: (foreign.publish(_array([0.4], barrier_topics.COMMAND_LABELS)),
                                               sent.append(1)))
    probe.spin_until(lambda: len(sent) >= 400, timeout=60.0)
    probe.destroy_timer(timer)
    probe.spin_until(lambda: False, timeout=2.5)             # the reports of the whole intrusion
    rows = _rows(states)
    assert len(rows) > 50, f'only {len(rows)} plant periods during the intrusion'
    applied = sorted({row['delta'] for row in rows})
    assert applied == [0.0], f'a foreign duty reached the plant: {applied}'
    assert probe.spin_until(lambda: _count(diagnostics, 'plant_simulator', 'fault.foreign_commands') > 0,
                            timeout=10.0)
    refused = _count(diagnostics, 'plant_simulator', 'commands.refused')
    assert 0 < refused <= len(sent)
    assert diagnostics.value('plant_simulator', 'commands.refused_from') == f'/intruder: {refused}'
    assert diagnostics.worst_level('plant_simulator') >= WARN_LEVEL
    assert diagnostics.value('plant_simulator', 'commands.publisher') == expected
    assert plant.process.poll() is None and controller.process.poll() is None

    # the controller restarts: its commands have a new GID, taken once the old writer has left the graph
    code, _, err = controller.stop(signal.SIGINT)
    assert code == 0
    _no_traceback(err)
    diagnostics.latest = {name: status for name, status in diagnostics.latest.items()
                          if 'barrier_controller' not in name}          # the old controller's last report
    controller = start_node(CONTROLLER, '-r', f'__ns:={ns}')
    assert probe.spin_until(lambda: diagnostics.value('barrier_controller', 'joint_states.publisher')
                            == f'{ns}/plant_simulator', timeout=90.0), 'the new controller got no measurement'
    # its replies reach the plant again: the plant's command watchdog is fed, and nothing more was refused
    assert probe.spin_until(lambda: diagnostics.value('plant_simulator', 'commands.stale') == 'false',
                            timeout=30.0), 'the plant takes no command from the restarted controller'
    probe.spin_until(lambda: False, timeout=2.5)             # two more diagnostics reports
    assert diagnostics.value('plant_simulator', 'commands.stale') == 'false'
    assert diagnostics.value('plant_simulator', 'commands.publisher') == expected
    assert diagnostics.value('plant_simulator', 'commands.refused_from') == f'/intruder: {refused}', \
        'the restarted controller was refused'
    last = diagnostics.find('plant_simulator')     # the refusals keep the status a WARN, so its last report says so
    assert (last.level[0] if isinstance(last.level, bytes) else last.level) == WARN_LEVEL
    assert '/intruder' in last.message and 'since the start' in last.message
    for node in (controller, plant):
        code, _, err = node.stop(signal.SIGINT)
        assert code == 0
        _no_traceback(err)
    intruder.destroy_node()


def test_a_foreign_measurement_publisher_is_refused_by_the_controller(start_node, probe):
    """Plant and barrier controller in lock-step; a foreign node sends joint_states with the bar at 1 rad: the
    controller answers none of them (no controller_state row carries a foreign stamp), counts them and reports
    them with the foreign node's name as a WARN."""
    ns = '/t_lock_meas'
    plant = start_node(PLANT, '-r', f'__ns:={ns}')
    controller = start_node(CONTROLLER, '-r', f'__ns:={ns}')
    rows = []
    probe.create_subscription(Float64MultiArray, f'{ns}/controller_state', rows.append, 1000)
    diagnostics = _Diagnostics(probe)
    assert probe.spin_until(lambda: diagnostics.value('barrier_controller', 'joint_states.publisher')
                            == f'{ns}/plant_simulator', timeout=90.0)
    intruder = _intruder(probe)
    foreign = intruder.create_publisher(JointState, f'{ns}/joint_states', 10)
    probe.spin_until(lambda: foreign.get_subscription_count() > 0, timeout=30.0)
    clock = probe.get_clock()
    stamps = []

    def send():
        msg = JointState()
        now = clock.now().nanoseconds + 1234        # off the plant's period grid
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
        msg.name = list(barrier_topics.JOINT_NAMES)
        msg.position, msg.velocity, msg.effort = [300.0, 1.0], [0.0, 0.0], [0.0, 0.0]
        foreign.publish(msg)
        stamps.append(now * 1e-9)

    timer = probe.create_timer(0.01, send)
    probe.spin_until(lambda: len(stamps) >= 200, timeout=60.0)
    probe.destroy_timer(timer)
    probe.spin_until(lambda: False, timeout=0.2)
    answered = [r for r in _rows(rows) if any(abs(r['stamp'] - s) < 1e-6 for s in stamps)]
    assert not answered, f'{len(answered)} foreign measurements were answered'
    assert len(rows) > 50, 'the controller stopped answering the plant'
    assert probe.spin_until(lambda: _count(diagnostics, 'barrier_controller', 'fault.foreign_joint_states') > 0,
                            timeout=10.0)
    refused = _count(diagnostics, 'barrier_controller', 'joint_states.refused')
    assert 0 < refused <= len(stamps)
    assert diagnostics.value('barrier_controller', 'joint_states.refused_from') == f'/intruder: {refused}'
    assert diagnostics.worst_level('barrier_controller') >= WARN_LEVEL
    for node in (controller, plant):
        code, _, err = node.stop(signal.SIGINT)
        assert code == 0
        _no_traceback(err)
    intruder.destroy_node()


def test_a_foreign_command_publisher_is_refused_by_the_can_bridge(start_node, probe):
    """The bridge of ra_pkm_s1_can driven by the probe (the first to send, no controller in the graph) with zero
    torques; a foreign node sends 1.5 N m on actuator 1, beyond its limit: applied, it would fault that drive
    (test_can_nodes).  The bridge refuses every one of them, no drive faults, and the bus status counts them and
    names the foreign node as a WARN."""
    ns = '/t_lock_can'
    bridge = Bridge(start_node, probe, ns)
    own = probe.create_publisher(Float64MultiArray, f'{ns}/commands', 10)
    probe.create_timer(0.01, lambda: own.publish(_array([0.0, 0.0, 0.0], ra_pkm_topics.COMMAND_LABELS)))
    assert bridge.wait(lambda: bridge.diagnostics.value('can_bridge: bus', 'commands.publisher')
                       not in (None, 'none'), 30.0), 'the bridge took no publisher'
    intruder = _intruder(probe)
    foreign = intruder.create_publisher(Float64MultiArray, f'{ns}/commands', 10)
    probe.spin_until(lambda: foreign.get_subscription_count() > 0, timeout=30.0)
    sent = []
    timer = probe.create_timer(0.01, lambda: (foreign.publish(_array([1.5, 0.0, 0.0],
                                                                     ra_pkm_topics.COMMAND_LABELS)), sent.append(1)))
    probe.spin_until(lambda: len(sent) >= 200, timeout=60.0)
    probe.destroy_timer(timer)
    assert bridge.wait(lambda: _count(bridge.diagnostics, 'can_bridge: bus', 'fault.foreign_commands') > 0, 10.0)
    probe.spin_until(lambda: False, timeout=2.5)             # two more reports of every drive
    assert all(bridge.value(d, 'fault') == 'none' and bridge.value(d, 'enabled') == 'true' for d in DRIVES), \
        {d: bridge.value(d, 'fault') for d in DRIVES}
    refused = _count(bridge.diagnostics, 'can_bridge: bus', 'commands.refused')
    assert 0 < refused <= len(sent)
    assert bridge.diagnostics.value('can_bridge: bus', 'commands.refused_from') == f'/intruder: {refused}'
    assert bridge.diagnostics.value('can_bridge: bus', 'commands.publisher') == '/test_probe'
    assert bridge.diagnostics.worst_level('can_bridge: bus') >= WARN_LEVEL
    bridge.stop()
    intruder.destroy_node()


#: A foreign node beside a run: duty 0.9 on /barrier/commands at 50 Hz until killed; ``ready`` once matched.

INTRUDER = """
import time
import rclpy
from std_msgs.msg import Float64MultiArray
rclpy.init()
node = rclpy.create_node('intruder')
pub = node.create_publisher(Float64MultiArray, '/barrier/commands', 10)
msg = Float64MultiArray(data=[0.9])
print('ready', flush=True)
# from the moment the run's controller commands the plant on: once its controller_state shows it answers the
# plant, and half a second more (a writer that sends before the plant's graph shows the controller in any form is
# taken until it does: docs/security.md, "What is not protected")
answered = []
node.create_subscription(Float64MultiArray, '/barrier/controller_state', answered.append, 10)
while not answered:
    rclpy.spin_once(node, timeout_sec=0.05)
t_go = time.monotonic() + 0.5
while time.monotonic() < t_go:
    rclpy.spin_once(node, timeout_sec=0.05)
while True:
    pub.publish(msg)
    rclpy.spin_once(node, timeout_sec=0.02)
"""


@pytest.mark.slow
def test_a_run_with_a_foreign_commander_says_so_in_its_summary(ros_env, ros_context, tmp_path):
    """`barrier_open` with a foreign node sending duty 0.9 once the controller answers the plant: the plant refuses
    every one of them (each duty applied is one the controller commanded), summary.json carries the refusals in the
    plant's status (how many, from whom, a WARN level) and the run fails its verdict."""
    intruder = subprocess.Popen([sys.executable, '-c', INTRUDER], env=ros_env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
    try:
        assert intruder.stdout.readline().strip() == 'ready'
        summary = run_scenario(load_scenario('barrier_open'), tmp_path / 'run', progress=False, env=ros_env)
    finally:
        intruder.kill()
        intruder.communicate()
    plant = summary['loop_statistics']['plant_simulator: plant']
    assert plant['commands.publisher'] == '/barrier/barrier_controller'
    assert plant['commands.refused'] > 0 and plant['fault.foreign_commands'] == plant['commands.refused']
    # named once the graph knows the intruder's name (on a loaded machine its endpoint comes first)
    who, _, count = plant['commands.refused_from'].rpartition(': ')
    assert int(count) == int(plant['commands.refused']), plant['commands.refused_from']
    assert who == '/intruder', who
    assert plant['level'] == WARN_LEVEL and who in plant['message'], plant['message']
    # every duty the plant applied is one the controller commanded (or the safe 0), never the foreign 0.9
    bag = read_bag(summary['bag'], ['/barrier/plant_state', '/barrier/controller_state'])
    commanded = {row['delta'] for row in labelled_rows(bag['/barrier/controller_state'])} | {0.0}
    applied = [row['delta'] for row in labelled_rows(bag['/barrier/plant_state'])]
    assert applied and set(applied) <= commanded, sorted(set(applied) - commanded)[:5]
    # another node commanded the plant: whatever the bar did, the run is not the controller's result
    assert summary['passed'] is False
    assert summary['foreign_publishers']['plant_simulator: plant']['commands']['refused'] > 0
    assert 'messages of foreign publishers refused: plant_simulator: plant commands:' in summary['verdict_reason']
