"""Controller supervision over real DDS: a stalled controller, foreign commands, malformed and mis-stamped
measurements.  Motion that goes wrong must stop the machine (safe output, ERROR on /diagnostics), never
jump ahead on the reference, and re-engage only on a new start."""
import math
import signal
import subprocess
import sys

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.barrier import topics as barrier_topics
from robust_control_ros.pmsm import topics as pmsm_topics
from robust_control_ros.records import labelled_rows
from robust_control_ros.bags import read_bag
from robust_control_ros.ros.bringup import run_scenario
from robust_control_ros.scenario import load_scenario
from .test_barrier_nodes import _Diagnostics, _no_traceback, _rows

DOMAIN_ID = '57'
BARRIER_CONTROLLER = 'robust_control_ros.nodes.barrier_controller'
PMSM_CONTROLLER = 'robust_control_ros.nodes.pmsm_hosm_controller'
BARRIER_FAULT = {code: name for name, code in barrier_topics.FAULT_CODES.items()}
PMSM_FAULT = {code: name for name, code in pmsm_topics.FAULT_CODES.items()}
ERROR_LEVEL = 2


@pytest.fixture
def ros_env(ros_env, monkeypatch):
    """The integration environment on this module's domain, for this process, node processes and the probe."""
    monkeypatch.setenv('ROS_DOMAIN_ID', DOMAIN_ID)
    return dict(ros_env, ROS_DOMAIN_ID=DOMAIN_ID)


@pytest.fixture
def env(ros_env, ros_context):
    """The environment of node processes and of the runner (the runner's own context is on the same domain)."""
    return ros_env


#: A process that waits for the first row of a controller_state topic with ``active`` set and ``t_ref`` at
#: least ``AT`` s, then runs ``ACTION`` (a Python statement), prints that row's ``t_ref`` and exits 0; exit 3 if
#: no such row came.  It prints ``ready`` once it is subscribed.  It runs beside the runner in a process of its
#: own (two rclpy executors spinning in one process are not safe).
WATCHER = """
import os, signal, sys, time
import rclpy
from std_msgs.msg import Float64MultiArray
from robust_control_ros.pmsm import topics as pmsm_topics
from robust_control_ros.ros.conversions import to_multiarray

def node_pid(module, marker):
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                cmdline = open(f'/proc/{entry}/cmdline', 'rb').read().decode(errors='replace').split(chr(0))
            except OSError:
                continue
            if module in cmdline and any(marker in part for part in cmdline):
                return int(entry)

rclpy.init()
node = rclpy.create_node('supervision_test_watcher')
foreign = node.create_publisher(Float64MultiArray, os.environ['FOREIGN_TOPIC'], 10)
hit = []

def on_row(msg):
    row = dict(zip(msg.layout.dim[0].label.split(','), msg.data))
    if not hit and row['active'] == 1.0 and row['t_ref'] >= float(os.environ['AT']):
        hit.append(row)

node.create_subscription(Float64MultiArray, os.environ['TOPIC'], on_row, 100)
print('ready', flush=True)
deadline = time.monotonic() + 120.0
while not hit and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.05)
if not hit:
    sys.exit(3)
exec(os.environ['ACTION'])
print('done', hit[0]['t_ref'], flush=True)
"""


def _watcher(env, topic, at, action, foreign_topic='/unused'):
    """Start :data:`WATCHER` on ``topic``; ``action`` runs when a row with t_ref >= ``at`` s is seen.  Returns
    once the watcher is subscribed, so that a busy machine's slow start of it cannot let the run go far past
    ``at`` before anything watches."""
    process = subprocess.Popen([sys.executable, '-c', WATCHER],
                               env=dict(env, TOPIC=topic, AT=str(at), ACTION=action, FOREIGN_TOPIC=foreign_topic),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = process.stdout.readline()
    assert first.strip() == 'ready', f'watcher did not start: {first!r} {process.poll()}'
    return process


def _watcher_result(process):
    """The t_ref, s, of the row the watcher acted on."""
    try:
        out, err = process.communicate(timeout=30.0)
    except subprocess.TimeoutExpired:
        process.kill()
        out, err = process.communicate()
    assert process.returncode == 0 and 'done' in out, f'watcher exit {process.returncode}: {err[-2000:]}'
    return float(out.split('done', 1)[1].split()[0])


@pytest.mark.slow
def test_a_stalled_controller_aborts_the_opening_instead_of_jumping_ahead(env, tmp_path):
    """The controller process is stopped for 2 s (SIGSTOP, SIGCONT) 1 s into an opening.  Before, it resumed
    1.7 s ahead on its reference at full duty, the bar hit the open stop at 4.5x the target speed with 25 A mean
    current, and the run reported no error.  Now the first measurement after the stall shows a 2 s gap: the
    opening is aborted with duty 0, an ERROR goes to /diagnostics, the duty stays 0 (no new ~/open), and the
    run's verdict is FAIL."""
    out = tmp_path / 'run'
    stall = (f"pid = node_pid('{BARRIER_CONTROLLER}', '{out}'); os.kill(pid, signal.SIGSTOP); time.sleep(2.0); "
             "os.kill(pid, signal.SIGCONT)")
    watcher = _watcher(env, '/barrier/controller_state', 1.0, stall)
    summary = run_scenario(load_scenario('barrier_open'), out, progress=False, env=env)
    t_hit = _watcher_result(watcher)
    # the stall begins when the watcher sees t_ref 1 s; a busy machine may show it that row late
    assert t_hit < 3.0, f'the watcher saw t_ref >= 1 s only at {t_hit:.2f} s: the stall came too late to test'
    bag = read_bag(summary['bag'], ['/barrier/controller_state', '/barrier/plant_state', '/diagnostics'])
    rows = labelled_rows(bag['/barrier/controller_state'])
    active = [row for row in rows if row['active'] == 1.0]
    assert active, 'the opening never started'
    t_stall = max(row['t_ref'] for row in active)
    assert t_hit <= t_stall < t_hit + 0.3, f'the controller went on after the stall (at t_ref {t_hit:.2f} s), ' \
                                           f'up to t_ref {t_stall:.2f} s'
    after = [row for row in rows if row['stamp'] > active[-1]['stamp']]
    assert after, 'no controller row after the stall'
    # whichever the controller handles first after SIGCONT, its watchdog timer or the queued measurement
    assert BARRIER_FAULT[after[0]['fault']] in ('stale_measurement', 'measurement_gap')
    assert all(row['delta'] == 0.0 and row['active'] == 0.0 for row in after), 'the controller resumed by itself'
    plant = labelled_rows(bag['/barrier/plant_state'])
    late = [row for row in plant if row['stamp'] > after[0]['stamp']]
    assert late and all(row['delta'] == 0.0 for row in late), 'a non-zero duty reached the plant after the stall'
    impacts = [row['impact_speed_bar'] for row in plant if math.isfinite(row['impact_speed_bar'])]
    assert all(speed <= 0.05 for speed in impacts), impacts
    assert max(row['i_mean'] for row in late) < 20.0
    levels = [int(status.level[0] if isinstance(status.level, bytes) else status.level)
              for _, array in bag['/diagnostics'] for status in array.status if 'barrier_controller' in status.name]
    assert max(levels) >= ERROR_LEVEL, 'the abort did not reach /diagnostics as an ERROR'
    assert summary['node_exit_status']['barrier_controller'] == 0
    assert summary['passed'] is False and 'latched controller faults' in summary['verdict_reason']
    assert 'opening completed' in ' '.join(c['criterion'] for c in summary['criteria'] if not c['passed'])


def _barrier_controller(start_node, probe, ns, *params):
    node = start_node(BARRIER_CONTROLLER, '-r', f'__ns:={ns}', *params)
    states = []
    probe.create_subscription(Float64MultiArray, f'{ns}/controller_state', lambda m: states.append(m), 1000)
    pub = probe.create_publisher(JointState, f'{ns}/joint_states', 10)
    client = probe.create_client(Trigger, f'{ns}/barrier_controller/open')
    assert probe.spin_until(client.service_is_ready, timeout=60.0)
    # warm-up: idle measurements until one comes back answered, so both links are matched before the test
    clock = probe.get_clock()
    timer = probe.create_timer(0.05, lambda: pub.publish(_barrier_measurement(clock.now().nanoseconds)))
    assert probe.spin_until(lambda: states, timeout=30.0), 'the idle controller answered no measurement'
    probe.destroy_timer(timer)
    probe.spin_until(lambda: False, timeout=0.1)
    states.clear()
    return node, states, pub, client


def _barrier_measurement(stamp_ns, theta=0.0, omega=0.0, velocity=True):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.name = list(barrier_topics.JOINT_NAMES)
    msg.position = [theta, theta / 300]
    msg.velocity = [omega, omega / 300] if velocity else []
    msg.effort = [0.0, 0.0]
    return msg


def _call(probe, client):
    future = client.call_async(Trigger.Request())
    assert probe.spin_until(future.done, timeout=10.0)
    return future.result()


def test_barrier_controller_refuses_copies_old_future_and_velocity_less_measurements(start_node, probe):
    """During an opening: a joint_states without velocities used to kill the controller (TypeError); a stamp
    1000 s in the future ended the opening; stamp 0 and copies of a stamp were answered (a 10 kHz flood of
    copies was answered at 10 kHz).  Now the first is answered with duty 0, the others are not answered at all
    (each counted on /diagnostics), and the opening goes on at the right trajectory time."""
    # a 1 s watchdog, so the pauses that let each refused message reach the controller on its own (it keeps only
    # the newest) do not end the opening; 1000 s ahead is still far beyond it
    node, states, pub, client = _barrier_controller(start_node, probe, '/t_sup_bar',
                                                    '-p', 'controller.measurement_timeout:=1.0')
    diagnostics = _Diagnostics(probe)
    clock = probe.get_clock()
    assert _call(probe, client).success
    t0 = clock.now().nanoseconds
    period = 10_000_000

    def answered(stamp):
        return [r for r in _rows(states) if abs(r['stamp'] * 1e9 - stamp) < 1e4]   # float64 s: ~0.2 us

    def send(k, **kwargs):
        """The measurement of period k, stamped t0 + k T, published when the wall clock gets there; then wait for
        its answer, as the plant does (the controller keeps only the newest measurement)."""
        stamp = t0 + k * period
        probe.spin_until(lambda: clock.now().nanoseconds >= stamp, timeout=1.0)
        pub.publish(_barrier_measurement(stamp, **kwargs))
        assert probe.spin_until(lambda: answered(stamp), timeout=5.0), f'no answer to the measurement of period {k}'
        return stamp

    for k in range(5):
        send(k)
    bad = send(5, velocity=False)
    send(6)
    for _ in range(200):                                    # a flood of copies of period 6's measurement
        pub.publish(_barrier_measurement(t0 + 6 * period))
    probe.spin_until(lambda: False, timeout=0.1)
    send(7)
    pub.publish(_barrier_measurement(0))                    # stamp 0
    probe.spin_until(lambda: False, timeout=0.1)
    send(8)
    pub.publish(_barrier_measurement(clock.now().nanoseconds + 1000 * 10**9))   # 1000 s ahead
    probe.spin_until(lambda: False, timeout=0.1)
    send(9)
    last = send(11)                                         # period 10 lost: the trajectory time goes on
    rows = _rows(states)
    assert BARRIER_FAULT[answered(bad)[0]['fault']] == 'rejected_measurement'
    assert answered(bad)[0]['delta'] == 0.0
    assert len(answered(t0 + 6 * period)) == 1, 'copies of a stamp must not be answered'
    assert not [r for r in rows if r['stamp'] < t0 * 1e-9 - 1.0 or r['stamp'] > last * 1e-9 + 1.0], \
        'a measurement with stamp 0 or from the future was answered'
    final = answered(last)[0]
    assert final['active'] == 1.0 and final['t_ref'] == pytest.approx(0.11) and final['fault'] == 0.0
    assert final['delta'] > 0.0
    assert probe.spin_until(lambda: all(int(diagnostics.value('barrier_controller', f'fault.{key}') or 0) >= n
                                        for key, n in (('duplicate_stamp', 1), ('out_of_order_stamp', 1),
                                                       ('future_stamp', 1), ('rejected_measurement', 1))),
                            timeout=5.0), {v.key: v.value for v in diagnostics.find('barrier_controller').values
                                           if v.key.startswith('fault.')}
    assert node.process.poll() is None, 'the controller died'
    code, _, err = node.stop(signal.SIGINT)
    assert code == 0
    _no_traceback(err)


def test_barrier_following_error_window_aborts_the_opening(start_node, probe):
    """With ``controller.following_error_window`` set, a bar that does not follow its reference (here it stays
    at rest while the reference moves on) faults the opening to duty 0 after the window's time."""
    node, states, pub, client = _barrier_controller(start_node, probe, '/t_sup_bar_fe',
                                                    '-p', 'controller.following_error_window:=0.5',
                                                    '-p', 'controller.following_error_time:=0.1')
    diagnostics = _Diagnostics(probe)
    clock = probe.get_clock()
    assert _call(probe, client).success
    t0 = clock.now().nanoseconds
    for k in range(200):                       # 2 s of a bar stuck at rest, in lock-step as from the plant
        stamp = t0 + k * 10_000_000
        probe.spin_until(lambda: clock.now().nanoseconds >= stamp, timeout=1.0)
        pub.publish(_barrier_measurement(stamp))
        assert probe.spin_until(lambda: len(states) > k, timeout=5.0), f'no answer to the measurement of period {k}'
    rows = _rows(states)
    faulted = [r for r in rows if BARRIER_FAULT[r['fault']] == 'following_error']
    assert faulted, 'no following-error fault'
    first = faulted[0]
    active = [r for r in rows if r['active'] == 1.0 and r['stamp'] < first['stamp']]
    assert active and abs(active[-1]['e_theta']) > 0.5
    assert all(r['delta'] == 0.0 and r['active'] == 0.0 for r in rows if r['stamp'] >= first['stamp'])
    assert probe.spin_until(lambda: diagnostics.worst_level('barrier_controller') >= ERROR_LEVEL, timeout=5.0)
    # a new ~/open clears the fault and starts from t_ref = 0
    assert _call(probe, client).success
    n = len(states)
    for _ in range(5):                         # measurements 1 s apart until one is answered
        pub.publish(_barrier_measurement(clock.now().nanoseconds))
        if probe.spin_until(lambda: len(states) > n, timeout=1.0):
            break
    assert len(states) > n, 'no answer to a measurement after the new ~/open'
    restart = _rows(states[n:])[0]
    assert restart['active'] == 1.0 and restart['t_ref'] == 0.0 and restart['fault'] == 0.0
    code, _, err = node.stop(signal.SIGINT)
    assert code == 0
    _no_traceback(err)


def _pmsm_measurement(stamp_ns, theta):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.name = list(pmsm_topics.JOINT_NAMES)
    msg.position = [theta, 0.0, 0.0]
    return msg


def test_pmsm_following_error_faults_to_zero_voltage_until_a_new_start(start_node, probe):
    """A rotor 1 rad away from its trajectory (the runaway of foreign commands) for longer than the window's
    time: the controller faults with zero voltage and an ERROR, and stays there on the measurements that follow,
    until ~/start; before, it stayed ``active``, fault 0, and nothing reached /diagnostics."""
    ns = '/t_sup_pmsm'
    node = start_node(PMSM_CONTROLLER, '-r', f'__ns:={ns}', '-p', 'scenario:=pmsm_s1')
    states, commands = [], []
    probe.create_subscription(Float64MultiArray, f'{ns}/controller_state', lambda m: states.append(m), 1000)
    probe.create_subscription(Float64MultiArray, f'{ns}/commands', lambda m: commands.append(list(m.data)), 1000)
    pub = probe.create_publisher(JointState, f'{ns}/joint_states', 10)
    diagnostics = _Diagnostics(probe)
    start = probe.create_client(Trigger, f'{ns}/pmsm_hosm_controller/start')
    # a ready service only says its request reader matched; the node's first report says its writers (the
    # service's reply among them) have matched this process too, so the reply to the start is not lost
    assert probe.spin_until(lambda: start.service_is_ready() and diagnostics.find('pmsm_hosm_controller'),
                            timeout=60.0)
    assert _call(probe, start).success
    clock = probe.get_clock()
    t0 = clock.now().nanoseconds

    def run(k0, k1, theta):
        """Measurements of periods k0..k1-1 at 1 ms, each waited for (lock-step), rotor at ``theta``."""
        for k in range(k0, k1):
            stamp = t0 + k * 1_000_000
            n = len(states)
            pub.publish(_pmsm_measurement(stamp, theta))
            assert probe.spin_until(lambda: len(states) > n, timeout=5.0), f'no answer to period {k}'

    run(0, 20, 0.0)
    assert all(r['fault'] == 0.0 and r['active'] == 1.0 for r in _rows(states[-5:]))
    run(20, 120, 1.0)
    rows = _rows(states)
    faulted = [i for i, r in enumerate(rows) if PMSM_FAULT[r['fault']] == 'following_error']
    assert faulted, 'no following-error fault'
    first = faulted[0]
    t_fault = rows[first]['stamp'] - t0 * 1e-9
    assert 0.02 + 0.05 - 0.002 <= t_fault <= 0.02 + 0.05 + 0.003, t_fault   # window time after the step
    assert all(r['active'] == 0.0 for r in rows[first:])
    assert all(r['u_d'] == 0.0 and r['u_q'] == 0.0 for r in rows[first:]), 'non-zero voltage after the fault'
    assert all(c == [0.0, 0.0] for c in commands[-10:]), 'non-zero voltage after the fault'
    assert probe.spin_until(lambda: diagnostics.worst_level('pmsm_hosm_controller') >= ERROR_LEVEL, timeout=5.0)
    assert int(diagnostics.value('pmsm_hosm_controller', 'fault.following_error') or 0) == 1
    # back on track but not restarted: still zero voltage
    run(120, 140, 0.0)
    assert all(r['active'] == 0.0 and r['u_q'] == 0.0 for r in _rows(states[-20:]))
    assert _call(probe, start).success
    run(140, 150, 0.0)
    last = _rows(states[-1:])[0]
    assert last['active'] == 1.0 and last['fault'] == 0.0 and last['t_ref'] == pytest.approx(0.009)
    code, _, err = node.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)


@pytest.mark.slow
def test_foreign_voltage_commands_during_a_pmsm_run_are_refused_and_fail_the_run(env, tmp_path):
    """68 valid-looking voltage commands from a foreign node 1 s into `robust-control run pmsm_s1` made the rotor
    run away (emax 12.8 rad) while the controller stayed active with fault 0.  Now the plant takes commands from
    its controller only: the foreign ones are refused and counted (the rotor stays on track), and the run's
    verdict is FAIL, naming them: another node commanded the plant."""
    out = tmp_path / 'run'
    inject = ("msg = to_multiarray([0.0, 60.0], pmsm_topics.COMMAND_LABELS)\n"
              "for _ in range(68):\n    foreign.publish(msg); time.sleep(0.0015)")
    watcher = _watcher(env, '/pmsm/controller_state', 1.0, inject, foreign_topic='/pmsm/commands')
    summary = run_scenario(load_scenario('pmsm_s1'), out, progress=False, env=env)
    _watcher_result(watcher)
    rows = labelled_rows(read_bag(summary['bag'], ['/pmsm/controller_state'])['/pmsm/controller_state'])
    errors = np.abs([r['e'] for r in rows if r['active'] == 1.0])
    assert errors.max() < 0.05, f'the foreign commands reached the rotor: tracking error {errors.max():.3g} rad'
    plant = summary['loop_statistics']['plant_simulator: plant']
    assert float(plant['commands.refused']) > 0 and 'supervision_test_watcher' in plant['commands.refused_from']
    assert summary['passed'] is False
    assert 'messages of foreign publishers refused: plant_simulator: plant commands:' in summary['verdict_reason']


def test_pmsm_controller_refuses_copies_stamp_zero_and_future_stamps(start_node, probe):
    """Stamp 0 left the PMSM off track and copies of a stamp were answered each.  Now neither they nor a stamp
    1000 s ahead are answered (each counted on /diagnostics), and the trajectory time goes on from the stamps."""
    ns = '/t_sup_pmsm_stamps'
    # a 1 s watchdog, so the pauses that let each refused message reach the controller on its own do not
    # abort the run
    node = start_node(PMSM_CONTROLLER, '-r', f'__ns:={ns}', '-p', 'scenario:=pmsm_s1',
                      '-p', 'controller.measurement_timeout:=1.0')
    states = []
    probe.create_subscription(Float64MultiArray, f'{ns}/controller_state', lambda m: states.append(m), 1000)
    pub = probe.create_publisher(JointState, f'{ns}/joint_states', 10)
    diagnostics = _Diagnostics(probe)
    start = probe.create_client(Trigger, f'{ns}/pmsm_hosm_controller/start')
    assert probe.spin_until(start.service_is_ready, timeout=60.0)
    clock = probe.get_clock()
    for _ in range(100):                    # warm-up while idle, until a measurement comes back answered
        pub.publish(_pmsm_measurement(clock.now().nanoseconds, 0.0))
        if probe.spin_until(lambda: states, timeout=0.1):
            break
    assert states, 'the idle controller answered no measurement'
    assert _call(probe, start).success
    t0 = clock.now().nanoseconds
    states.clear()

    def answered(stamp):
        return [r for r in _rows(states) if abs(r['stamp'] * 1e9 - stamp) < 1e4]

    def send(k):
        stamp = t0 + k * 1_000_000
        pub.publish(_pmsm_measurement(stamp, 0.0))
        assert probe.spin_until(lambda: answered(stamp), timeout=5.0), f'no answer to period {k}'

    def pause():
        probe.spin_until(lambda: False, timeout=0.1)

    for k in range(10):
        send(k)
    for _ in range(50):
        pub.publish(_pmsm_measurement(t0 + 9 * 1_000_000, 0.0))
    pause()
    pub.publish(_pmsm_measurement(0, 0.0))
    pause()
    pub.publish(_pmsm_measurement(clock.now().nanoseconds + 1000 * 10**9, 0.0))
    pause()
    for k in range(10, 15):
        send(k)
    rows = _rows(states)
    assert len(answered(t0 + 9 * 1_000_000)) == 1, 'copies of a stamp must not be answered'
    assert not [r for r in rows if abs(r['stamp'] - t0 * 1e-9) > 1.0], 'stamp 0 or a future stamp was answered'
    last = answered(t0 + 14 * 1_000_000)[0]
    assert last['active'] == 1.0 and last['fault'] == 0.0 and last['t_ref'] == pytest.approx(0.014)
    assert probe.spin_until(lambda: all(int(diagnostics.value('pmsm_hosm_controller', f'fault.{key}') or 0) >= 1
                                        for key in ('duplicate_stamp', 'out_of_order_stamp', 'future_stamp')),
                            timeout=5.0), {v.key: v.value for v in diagnostics.find('pmsm_hosm_controller').values
                                           if v.key.startswith('fault.')}
    code, _, err = node.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)
