"""Visual-servo nodes in separate processes over real DDS: S1 through the camera image, the ideal loop against the
batch run, and bad input (docs/faults.md): no marker, merged markers, a marker outside the frame, an unreadable
image, a non-finite or stale φ, bad torques, bad parameters; set-point changes at run time."""
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.bags import read_bag
from robust_control_ros.records import labelled_rows
from robust_control_ros.ros.bringup import run_cases
from robust_control_ros.ros.conversions import ns_to_stamp
from robust_control_ros.scenario import load_scenario
from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.camera import PinholeCamera
from robust_control_ros.visual_servo.configure import ros_run_config
from robust_control_ros.visual_servo.frame_loop import run_in_process
from robust_control_ros.visual_servo.controller import gravity_compensation
from robust_control_ros.visual_servo.image import MarkerRenderer, render_discs
from robust_control_ros.visual_servo.params import default_system_params, load_gains
from robust_control_ros.visual_servo.report import log_from_rows
from robust_control_ros.visual_servo.simulate import run
from .conftest import DOMAIN_ID, NodeProcess, patient_scenario
from .test_barrier_nodes import _Diagnostics, _array, _no_traceback, _rows

PLANT = 'robust_control_ros.nodes.plant_simulator'
TRACKER = 'robust_control_ros.nodes.feature_tracker'
CONTROLLER = 'robust_control_ros.nodes.visual_servo_controller'
FAULT = {code: name for name, code in topics.FAULT_CODES.items()}
#: The probe-driven controller's measurement timeout, s: a gap longer than this between two frames latches a fault,
#: so it is long enough for the probe's pauses between tests on a loaded machine.
TIMEOUT = 2.0
STATUS = {code: name for name, code in topics.FEATURE_STATUS.items()}
Q0 = np.radians([10.0, -100.0, -110.0])
SP = default_system_params()
CAM = PinholeCamera(SP.camera)
GOOD = MarkerRenderer(CAM, SP.geometry, SP.markers).render(Q0)
G_HAT_W1 = gravity_compensation(np.radians([-30.0, -30.0, -30.0]), load_gains('chapter'))


def _discs(*discs):
    return render_discs([d[:2] for d in discs], [d[2] for d in discs], 320, 240, SP.markers)


def _image_msg(array, stamp_ns, encoding='mono8'):
    msg = Image()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.height, msg.width = array.shape[:2]
    msg.encoding = encoding
    msg.step = array.nbytes // array.shape[0]
    msg.data = array.tobytes()
    return msg


# -- the whole loop (run first: later tests start nodes of the same names in another namespace) -----------------

@pytest.mark.slow
def test_s1_over_ros_through_the_image_path(ros_env, tmp_path):
    scenario = load_scenario(patient_scenario('visual_servo_s1', tmp_path))    # long reply waits (lock-step)
    out = tmp_path / 's1'
    summary = run_cases(scenario, out, progress=False, env=ros_env)
    assert 'error' not in summary, summary.get('error')
    assert summary['passed'], [c for c in summary['criteria'] if not c['passed']]
    assert summary['measurement']['sensor'] == 'image' and summary['measurement']['mode'] == 'exact'
    assert summary['late_commands'] == 0, 'lock-step: every frame must be answered'
    assert summary['frames']['frames'] == 750 and summary['frames']['late_or_refused_torques'] == 0
    # over DDS the loop is the three objects' loop in one process (lock-step, plant-time stamps).  Not bit for bit:
    # while the arm waits braked at q(0) the tracker reconstructs the same image again and again, and whether the
    # controller's first frame is the one re-seeded by ~/reset or the next depends on when the services land; the
    # two solutions of the same image differ by ~1e-13 rad.
    bag = read_bag(out / 'bag')
    ns = '/visual_servo'
    log, _ = log_from_rows(labelled_rows(bag[f'{ns}/plant_state']), labelled_rows(bag[f'{ns}/controller_state']),
                           labelled_rows(bag[f'{ns}/features']), ros_run_config(scenario.detail, scenario.ros))
    reference, _ = run_in_process(scenario)
    np.testing.assert_allclose(log.q, reference.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(log.tau, reference.tau, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(log.lost, reference.lost)
    assert summary['frames_lost'] == int(np.count_nonzero(reference.lost)) > 0
    assert summary['frames_outside'] == int(np.count_nonzero(reference.outside)) > 0
    # the bag holds the camera: mono8 320x240 frames, the first one the arm at q(0)
    images = bag[f'{ns}/image']
    assert len(images) >= 750 and len(bag[f'{ns}/camera_info']) >= 750
    first = images[0][1]
    assert (first.encoding, first.width, first.height, first.step) == ('mono8', 320, 240, 320)
    assert np.array_equal(np.asarray(first.data, dtype=np.uint8).reshape(240, 320), GOOD)
    for name in ('image_trajectories.png', 'phi_error.png', 'torques.png', 'lyapunov.png'):
        assert (out / name).stat().st_size > 10_000
    written = json.loads((out / 'summary.json').read_text())
    assert written['passed'] and written['metrics']['windows'][0]['settle_1deg'] == \
        reference.metrics()['windows'][0]['settle_1deg']
    assert set(written['compute_us']) == {'feature_tracker', 'visual_servo_controller'}


@pytest.mark.slow
def test_ideal_loop_over_ros_is_the_batch_loop(ros_env, tmp_path):
    """S3 (φ = q bypassing the camera, one frame of latency) for 2 s over DDS equals the batch run."""
    scenario = load_scenario(patient_scenario('visual_servo_s3', tmp_path, duration=2.0))
    summary = run_cases(scenario, tmp_path / 's3', progress=False, env=ros_env)
    assert 'error' not in summary, summary.get('error')
    assert summary['measurement']['sensor'] == 'joints' and summary['late_commands'] == 0
    bag = read_bag(tmp_path / 's3' / 'bag')
    ns = '/visual_servo'
    log, _ = log_from_rows(labelled_rows(bag[f'{ns}/plant_state']), labelled_rows(bag[f'{ns}/controller_state']),
                           labelled_rows(bag[f'{ns}/features']), ros_run_config(scenario.detail, scenario.ros))
    batch = run('visual_servo_s3', duration=2.0)
    np.testing.assert_array_equal(log.q, batch.q)
    np.testing.assert_array_equal(log.tau, batch.tau)


# -- tracker and controller fed by a probe: bad input --------------------------------------------------------

class _Loop:
    """A probe in front of the tracker and the controller: it plays the plant's camera, frame by frame."""

    NS = '/t_vs'

    def __init__(self, node, executor):
        self.node, self.executor = node, executor
        self.states, self.phis, self.commands = {}, {}, []
        ns = self.NS
        node.create_subscription(Float64MultiArray, f'{ns}/controller_state', self._on_state, 100)
        node.create_subscription(JointState, f'{ns}/phi', self._on_phi, 100)
        node.create_subscription(Float64MultiArray, f'{ns}/commands', lambda m: self.commands.append(list(m.data)),
                                 100)
        self.image_pub = node.create_publisher(Image, f'{ns}/image', 10)
        self.phi_pub = node.create_publisher(JointState, f'{ns}/phi', 10)
        self.reference_pub = node.create_publisher(JointState, f'{ns}/reference', 10)
        self.diagnostics = _Diagnostics(node)
        self.stamp_ns = 1_000_000_000

    def _on_state(self, msg):
        row = _rows([msg])[0]
        self.states[int(round(row['stamp'] * 1e6))] = row
        self.last_state = row

    def _on_phi(self, msg):
        key = msg.header.stamp.sec * 1_000_000 + msg.header.stamp.nanosec // 1000
        self.phis[key] = (list(msg.name), list(msg.position))

    def spin_until(self, predicate, timeout=10.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def _next_stamp(self):
        self.stamp_ns += 20_000_000
        return self.stamp_ns

    @staticmethod
    def _sent(state):
        return [state[k] for k in topics.COMMAND_LABELS]

    def _answered(self, key, n):
        """The controller_state row of the frame ``key`` (µs) is in, and the command it sent after the n-th."""
        state = self.states.get(key)
        return state is not None and self._sent(state) in self.commands[n:]

    def _answer(self, key, n):
        """(controller_state row of the frame ``key`` (µs), the torques it sent), once that command has arrived."""
        assert self.spin_until(lambda: self._answered(key, n), timeout=5.0), 'no answer'
        state = self.states[key]
        assert state['brake'] == 0.0, 'a running controller answers with torques'
        return state, self._sent(state)[:3]

    def warm_up(self, image, timeout=60.0):
        """Send ``image`` every 0.2 s (inside the controller's measurement timeout) until a frame is
        answered: DDS matches each writer–reader pair on its own, and a frame sent before every link of
        image → tracker → φ → controller → this probe has matched is lost."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            stamp, n = self._next_stamp(), len(self.commands)
            self.image_pub.publish(_image_msg(image, stamp))
            if self.spin_until(lambda: self._answered(stamp // 1000, n), timeout=0.2):
                return True
        return False

    def frame(self, image, encoding='mono8'):
        """Publish a camera frame; return (phi entries, controller_state row, command) answering it."""
        stamp = self._next_stamp()
        key = stamp // 1000
        n = len(self.commands)
        self.image_pub.publish(_image_msg(image, stamp, encoding))
        state, command = self._answer(key, n)
        assert self.spin_until(lambda: key in self.phis, timeout=5.0)
        names, position = self.phis[key]
        return dict(zip(names, position)), state, command

    def publish_phi(self, stamp, values, status):
        """Publish φ directly, as a tracker would (but from this probe: another publisher than the tracker)."""
        msg = JointState()
        msg.header.stamp = ns_to_stamp(stamp)
        msg.name = list(topics.PHI_NAMES) + [topics.STATUS_NAME]
        msg.position = [float(v) for v in values] + [float(status)]
        self.phi_pub.publish(msg)

    def count(self, node, key):
        return int(self.diagnostics.value(node, f'fault.{key}') or 0)

    def start(self):
        """Call the controller's ``~/start``; True if it accepted."""
        future = self.start_client.call_async(Trigger.Request())
        return self.spin_until(future.done) and future.result().success


@pytest.fixture(scope='module')
def loop():
    """feature_tracker and visual_servo_controller (S1 parameters) in their own processes, started."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        mp.setenv('ROS_DOMAIN_ID', DOMAIN_ID)
        mp.setenv('PYTHONUNBUFFERED', '1')
        env = dict(os.environ)
        args = ['-r', f'__ns:={_Loop.NS}', '-p', 'scenario:=visual_servo_s1']
        nodes = [NodeProcess(TRACKER, args, env),
                 NodeProcess(CONTROLLER, args + ['-p', f'controller.measurement_timeout:={TIMEOUT}'], env)]
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=int(DOMAIN_ID))
        node = rclpy.create_node('test_vs_probe', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        probe = _Loop(node, executor)
        start = node.create_client(Trigger, f'{_Loop.NS}/visual_servo_controller/start')
        assert probe.spin_until(lambda: start.service_is_ready() and probe.image_pub.get_subscription_count() > 0,
                                timeout=60.0), 'tracker/controller did not come up'
        probe.start_client = start
        assert probe.start(), 'the controller refused to start'
        assert probe.warm_up(GOOD), 'no frame came back answered: a link of the image path did not match'
        probe.nodes = nodes
        yield probe
        for process in nodes:
            if process.process.poll() is None:
                process.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _assert_law(phi, state, command):
    assert STATUS[phi[topics.STATUS_NAME]] == 'ok' and state['fault'] == 0.0
    assert np.isfinite(command).all() and not np.allclose(command, G_HAT_W1)


def _assert_safe(state, command, fault):
    assert FAULT[state['fault']] == fault
    np.testing.assert_allclose(command, G_HAT_W1, rtol=0, atol=1e-15)   # ĝ_φ(φ_d), the documented safe output


def test_good_frames_get_the_law(loop):
    phi, state, command = loop.frame(GOOD)
    _assert_law(phi, state, command)
    np.testing.assert_allclose([phi[n] for n in topics.PHI_NAMES], Q0, atol=2e-3)


def test_image_without_marker_gives_the_safe_output_and_recovers(loop):
    phi, state, command = loop.frame(_discs())
    assert STATUS[phi[topics.STATUS_NAME]] == 'lost' and math.isnan(phi['phi1'])
    _assert_safe(state, command, 'lost_feature')
    _assert_law(*loop.frame(GOOD))


def test_merged_markers_give_the_safe_output_and_recover(loop):
    uv = CAM.to_pixels(CAM.features(Q0, SP.geometry))
    phi, state, command = loop.frame(_discs((uv[0], uv[1], 4.1), (uv[0] + 6.0, uv[1], 2.1)))
    assert STATUS[phi[topics.STATUS_NAME]] == 'lost'
    _assert_safe(state, command, 'lost_feature')
    _assert_law(*loop.frame(GOOD))


def test_marker_outside_the_frame(loop):
    uv = CAM.to_pixels(CAM.features(Q0, SP.geometry))
    # the elbow outside (only the tip seen): no φ, safe output
    phi, state, command = loop.frame(_discs((uv[2], uv[3], 2.1)))
    assert STATUS[phi[topics.STATUS_NAME]] == 'lost'
    _assert_safe(state, command, 'lost_feature')
    _assert_law(*loop.frame(GOOD))
    # the tip cut by the image border, the elbow seen: φ1, φ2 from the elbow (reported), the law runs on it
    phi, state, command = loop.frame(_discs((uv[0], uv[1], 4.1), (1.0, uv[3], 2.1)))
    assert STATUS[phi[topics.STATUS_NAME]] == 'elbow_only' and state['fault'] == 0.0
    assert np.isfinite([phi[n] for n in topics.PHI_NAMES]).all() and np.isfinite(command).all()
    _assert_law(*loop.frame(GOOD))


def test_unreadable_image_gives_the_safe_output(loop):
    phi, state, command = loop.frame(np.zeros((240, 320, 3), dtype=np.uint8), encoding='rgb8')
    assert STATUS[phi[topics.STATUS_NAME]] == 'lost'
    _assert_safe(state, command, 'lost_feature')
    phi, state, command = loop.frame(np.zeros((120, 160), dtype=np.uint8))
    _assert_safe(state, command, 'lost_feature')
    _assert_law(*loop.frame(GOOD))


def test_phi_from_another_publisher_than_the_tracker_is_refused_and_the_law_goes_on(loop):
    """φ from this probe (not the scenario's feature_tracker, which the controller locked onto) is never answered,
    finite or not; it is counted (``fault.foreign_phi``) and the law goes on from the tracker's frames.  (How the
    controller treats a non-finite φ of its tracker: test/visual_servo/test_supervised.py.)"""
    foreign = []
    for values, status in (([0.1, math.nan, 0.2], 0.0), (Q0, 0.0)):
        stamp = loop._next_stamp()
        foreign.append(stamp // 1000)
        loop.publish_phi(stamp, values, status)
        _assert_law(*loop.frame(GOOD))          # frames keep coming: the watchdog never sees a gap
    assert not [key for key in foreign if key in loop.states], 'a foreign φ was answered'
    assert loop.spin_until(lambda: loop.count('visual_servo_controller', 'foreign_phi') >= 1, timeout=5.0)


def test_stale_phi_holds_the_brakes_until_a_new_start(loop):
    """No φ for the watchdog time stops the regulation with the brakes on; a φ that comes back is answered with
    the brakes (the set-point schedule does not jump ahead over the missing frames) until ``~/start``, after which
    the law runs again from a restarted filter."""
    _assert_law(*loop.frame(GOOD))
    n = len(loop.commands)
    assert loop.spin_until(lambda: len(loop.commands) > n, timeout=3 * TIMEOUT), 'no command after phi stopped'
    assert loop.commands[-1] == [0.0, 0.0, 0.0, 1.0], 'brakes on, no torque'
    assert loop.spin_until(lambda: FAULT[loop.last_state['fault']] == 'stale_phi', timeout=2.0)
    assert loop.spin_until(lambda: loop.count('visual_servo_controller', 'stale_phi') >= 1, timeout=5.0)
    stamp = loop._next_stamp()
    n = len(loop.commands)
    loop.image_pub.publish(_image_msg(GOOD, stamp))
    assert loop.spin_until(lambda: loop._answered(stamp // 1000, n), timeout=5.0)
    state = loop.states[stamp // 1000]
    assert state['brake'] == 1.0 and state['active'] == 0.0 and FAULT[state['fault']] == 'stale_phi', 'latched'
    assert loop.start()
    phi, state, command = loop.frame(GOOD)
    _assert_law(phi, state, command)
    assert state['t_ref'] == 0.0 and [state['z1'], state['z2'], state['z3']] == [0.0, 0.0, 0.0], 'a fresh start'


def test_set_point_changes_at_run_time(loop):
    setter = loop.node.create_client(SetParameters, f'{_Loop.NS}/visual_servo_controller/set_parameters')
    assert loop.spin_until(setter.service_is_ready)

    def set_params(**values):
        request = SetParameters.Request()
        for name, value in values.items():
            name = name.replace('__', '.')
            if isinstance(value, str):
                pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
            else:
                pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=value)
            request.parameters.append(Parameter(name=name, value=pv))
        future = setter.call_async(request)
        assert loop.spin_until(future.done)
        return future.result().results

    assert all(r.successful for r in set_params(reference__phi_d=[0.1, 0.2, 0.3]))
    assert all(r.successful for r in set_params(reference__source='parameter'))
    state = loop.frame(GOOD)[1]
    assert [state['phi_d1'], state['phi_d2'], state['phi_d3']] == [0.1, 0.2, 0.3] and state['fault'] == 0.0
    bad = set_params(reference__phi_d=[0.1, 0.2])
    assert not bad[0].successful and 'reference.phi_d' in bad[0].reason
    assert not set_params(reference__source='radio')[0].successful
    assert not set_params(controller__k1=[1.0, 1.0, 1.0])[0].successful      # gains are fixed at start-up
    assert all(r.successful for r in set_params(reference__source='topic'))
    msg = JointState()
    msg.name = list(topics.REFERENCE_NAMES)
    msg.position = [0.3, 0.2, 0.1]
    loop.reference_pub.publish(msg)
    assert loop.spin_until(lambda: loop.frame(GOOD)[1]['phi_d1'] == 0.3, timeout=5.0)
    msg.position = [math.nan, 0.0, 0.0]                                    # refused: the set-point is kept
    loop.reference_pub.publish(msg)
    loop.spin_until(lambda: False, timeout=0.1)
    assert loop.frame(GOOD)[1]['phi_d1'] == 0.3
    assert all(r.successful for r in set_params(reference__source='schedule'))
    assert loop.frame(GOOD)[1]['phi_d1'] == pytest.approx(math.radians(-30.0))


def test_refusals_are_counted_on_diagnostics_and_the_nodes_stop_cleanly(loop):
    wanted = {('feature_tracker', 'no_marker'), ('feature_tracker', 'merged'), ('feature_tracker', 'bad_input'),
              ('feature_tracker', 'border'), ('visual_servo_controller', 'lost_feature'),
              ('visual_servo_controller', 'foreign_phi'), ('visual_servo_controller', 'rejected_reference')}
    assert loop.spin_until(lambda: all(loop.count(n, k) >= 1 for n, k in wanted), timeout=5.0), \
        {(n, k): loop.count(n, k) for n, k in wanted}
    assert loop.diagnostics.worst_level('feature_tracker') >= 1
    for process in loop.nodes:
        assert process.process.poll() is None, 'a node died on bad input'
        code, _, err = process.stop(signal.SIGTERM)
        assert code == 0
        _no_traceback(err)


# -- the plant ---------------------------------------------------------------------------------------------------

def test_plant_renders_the_camera_is_braked_until_a_torque_and_refuses_bad_ones(start_node, probe):
    ns = '/t_vs_plant'
    plant = start_node(PLANT, '-r', f'__ns:={ns}', '-p', 'scenario:=visual_servo_s1',
                       '-p', 'plant.command_wait:=0.002')
    states, images, infos = [], [], []
    probe.create_subscription(Float64MultiArray, f'{ns}/plant_state', lambda m: states.append(m), 100)
    probe.create_subscription(Image, f'{ns}/image', lambda m: images.append(m), 10)
    probe.create_subscription(CameraInfo, f'{ns}/camera_info', lambda m: infos.append(m), 10)
    diagnostics = _Diagnostics(probe)
    pub = probe.create_publisher(Float64MultiArray, f'{ns}/commands', 10)
    command = {'msg': None}
    probe.create_timer(0.005, lambda: command['msg'] is not None and pub.publish(command['msg']))
    assert probe.spin_until(lambda: len(images) > 5 and infos, timeout=60.0)
    assert not states, 'plant_state starts once a command has closed the loop'
    command['msg'] = _array([0.1, 0.2, 0.3, 1.0], topics.COMMAND_LABELS)     # brakes on: nothing moves
    assert probe.spin_until(lambda: len(states) > 5, timeout=10.0)
    image = images[-1]
    assert (image.encoding, image.width, image.height) == ('mono8', 320, 240)
    assert np.array_equal(np.frombuffer(image.data, dtype=np.uint8).reshape(240, 320), GOOD), 'arm not at q(0)'
    # one camera_info per frame with the frame's stamp (the two readers match at their own moments: the first
    # image's info may have come before this probe heard camera_info, so any received image is paired)
    frames = {(i.header.stamp.sec, i.header.stamp.nanosec) for i in images}
    info = next((i for i in infos if (i.header.stamp.sec, i.header.stamp.nanosec) in frames), None)
    assert info is not None, f'no camera_info with the stamp of one of the {len(images)} images received'
    assert (info.width, info.height, info.k[2], info.k[5], info.header.frame_id) == (320, 240, 160.0, 120.0,
                                                                                     topics.CAMERA_FRAME)
    row = _rows(states[-1:])[0]
    assert row['braked'] == 1.0 and row['t'] == 0.0, 'braked at q(0) until the first torque'

    def last():
        return _rows(states[-1:])[0]

    def applied():
        r = last()
        return r['tau1'], r['tau2'], r['tau3'], r['braked']

    assert applied() == (0.0, 0.0, 0.0, 1.0) and last()['t'] == 0.0
    command['msg'] = _array([0.1, 0.2, 0.3, 0.0], topics.COMMAND_LABELS)
    assert probe.spin_until(lambda: applied() == (0.1, 0.2, 0.3, 0.0), timeout=5.0)
    assert probe.spin_until(lambda: last()['t'] > 0.0 and last()['qd1'] != 0.0, timeout=5.0)   # the arm moves
    for name, bad in {'NaN': [math.nan, 0.0, 0.0, 0.0], 'Inf': [0.0, math.inf, 0.0, 0.0],
                      'three values': [0.1, 0.2, 0.3], 'beyond the torque limit': [0.0, 0.0, 500.0, 0.0],
                      'brake 0.5': [0.1, 0.2, 0.3, 0.5]}.items():
        command['msg'] = _array([0.1, 0.2, 0.3, 0.0], topics.COMMAND_LABELS)
        assert probe.spin_until(lambda: applied() == (0.1, 0.2, 0.3, 0.0), timeout=5.0), f'not applied before {name}'
        command['msg'] = _array(bad, topics.COMMAND_LABELS[:len(bad)])
        # refused: the brakes hold the arm (at rest, no torque) while the time runs on
        assert probe.spin_until(lambda: applied() == (0.0, 0.0, 0.0, 1.0) and last()['qd1'] == 0.0, timeout=2.0), \
            f'{name}: the arm is not held'
        t_held = last()['t']
        assert probe.spin_until(lambda: last()['t'] > t_held, timeout=2.0)
    assert probe.spin_until(lambda: int(diagnostics.value('plant_simulator', 'fault.rejected_command') or 0) >= 5,
                            timeout=5.0)
    # no command for plant.command_timeout: the brakes hold the arm too
    command['msg'] = _array([0.1, 0.2, 0.3, 0.0], topics.COMMAND_LABELS)
    assert probe.spin_until(lambda: applied() == (0.1, 0.2, 0.3, 0.0), timeout=5.0)
    command['msg'] = None
    assert probe.spin_until(lambda: applied() == (0.0, 0.0, 0.0, 1.0), timeout=3.0), 'stale commands: not held'
    # ~/reset: back to q(0), braked, t = 0
    reset = probe.create_client(Trigger, f'{ns}/plant_simulator/reset')
    assert probe.spin_until(reset.service_is_ready, timeout=10.0)
    future = reset.call_async(Trigger.Request())
    assert probe.spin_until(future.done, timeout=10.0) and future.result().success
    n = len(states)
    assert probe.spin_until(lambda: any(r['t'] == 0.0 for r in _rows(states[n:])), timeout=5.0)
    row = next(r for r in _rows(states[n:]) if r['t'] == 0.0)
    assert row['braked'] == 1.0 and [row['q1'], row['q2'], row['q3']] == pytest.approx(Q0.tolist(), abs=0)
    code, _, err = plant.stop(signal.SIGTERM)
    assert code == 0
    _no_traceback(err)


@pytest.mark.parametrize('node, override, field', [
    (TRACKER, 'tracker.mode:=ideal', 'tracker.mode'),
    (CONTROLLER, 'controller.k1:=[-1.0,2.25,1.75]', 'controller.k1'),
])
def test_bad_parameter_is_refused_with_a_message_naming_it(ros_env, node, override, field):
    result = subprocess.run([sys.executable, '-m', node, '--ros-args', '-r', '__ns:=/t_vs_param', '-p',
                             'scenario:=visual_servo_s1', '-p', override], env=ros_env, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert field in result.stderr, result.stderr
    _no_traceback(result.stderr)
