"""The visual-servo controller's supervisor in-process: the start gate, frame time from stamps, refused stamps, the
safe outputs of bad frames, and latched faults on a gap or a lost φ stream that hold the brakes until a restart."""
import math

import numpy as np
import pytest

from robust_control_ros.scenario import load_scenario
from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.configure import build_controller
from robust_control_ros.visual_servo.supervised import BRAKED, SupervisedVisualServoController

T_NS = 20_000_000          # 50 Hz frames
T0 = 10**18
STATE = {name: i for i, name in enumerate(topics.CONTROLLER_STATE_LABELS)}
FAULT = {code: name for name, code in topics.FAULT_CODES.items()}


@pytest.fixture
def values():
    return load_scenario('visual_servo_s1').node_parameters()['visual_servo_controller']


class _Controller:
    def __init__(self, values):
        self.reports = []
        self.core = SupervisedVisualServoController(values, lambda key, text, error: self.reports.append((key, error)))
        self.q0 = np.array(self.core.core.phi_d_parameter)

    def frame(self, k, phi=None, status=0.0, arrival_s=None, rejected=None):
        stamp = T0 + k * T_NS
        now = k * T_NS * 1e-9 if arrival_s is None else arrival_s
        return self.core.sample(stamp, self.q0 if phi is None else phi, status, now, stamp + 1_000_000,
                                rejected=rejected)


def _field(answer, name):
    return answer[1][STATE[name]]


def test_idle_is_braked_and_a_start_runs_the_law_of_the_batch_loop_from_the_next_phi(values):
    c = _Controller(values)
    command, row = c.frame(0)
    assert command == BRAKED and math.isnan(row[STATE['t_ref']]) and row[STATE['active']] == 0.0
    assert c.core.start()[0]
    reference = build_controller(values)
    reference.start()
    rng = np.random.default_rng(1)
    for k in range(1, 60):
        phi = c.q0 + rng.normal(scale=1e-2, size=3)
        command, row = c.frame(k, phi)
        t_ref = (k - 1) * reference.Ts
        expected = reference.answer(round(t_ref / reference.Ts) * reference.Ts, phi, 'ok')
        assert command == expected.command() and row[STATE['t_ref']] == pytest.approx(t_ref, abs=1e-12)
        assert row[STATE['fault']] == 0.0 and row[STATE['active']] == 1.0
    assert c.core.start() == (False, 'the controller is already running')


def test_frame_time_comes_from_the_stamp_not_the_arrival(values):
    c = _Controller(values)
    c.core.start()
    c.frame(0)
    late = c.frame(3, arrival_s=0.3)             # frames 1 and 2 lost on the way, this one late: t_ref = 3 T
    assert _field(late, 't_ref') == pytest.approx(3 * 0.02, abs=1e-12)


def test_repeated_old_and_future_stamps_are_refused_without_an_answer(values):
    c = _Controller(values)
    c.core.start()
    assert c.frame(0) is not None and c.frame(1) is not None
    assert c.frame(1) is None, 'a copy of the last stamp'
    assert c.frame(0) is None, 'an older stamp'
    stamp = T0 + 2 * T_NS
    assert c.core.sample(stamp + 10 * 10**9, c.q0, 0.0, 0.04, stamp) is None, 'a stamp 10 s ahead of the clock'
    assert [key for key, _ in c.reports] == ['duplicate_stamp', 'out_of_order_stamp', 'future_stamp']
    assert c.frame(2) is not None and c.core.active


def test_bad_frames_get_the_safe_torque_and_leave_the_filter_alone(values):
    c = _Controller(values)
    c.core.start()
    c.frame(0)
    z = c.core.core.law.z.copy()
    g_hat = tuple(c.core.core.safe_torque(c.core.core.phi_desired(0.02)))
    for k, (phi, status, rejected) in enumerate(((np.full(3, math.nan), topics.FEATURE_STATUS['lost'], None),
                                                 (np.array([0.1, math.inf, 0.0]), 0.0, None),
                                                 (c.q0, 0.0, 'phi: needs the entries phi1, ...')), start=1):
        command, row = c.frame(k, phi, status, rejected=rejected)
        assert command[:3] == pytest.approx(g_hat, abs=1e-15) and command[3] == 0.0
        assert FAULT[row[STATE['fault']]] in ('lost_feature', 'rejected_phi')
    np.testing.assert_array_equal(c.core.core.law.z, z)
    assert c.core.active and _field(c.frame(4), 'fault') == 0.0


def test_a_gap_between_two_phi_latches_the_brakes_until_a_new_start(values):
    c = _Controller(values)
    c.core.start()
    for k in range(5):
        c.frame(k)
    resumed = c.frame(40)                           # 0.7 s later (watchdog 0.5 s): the schedule would jump ahead
    assert resumed[0] == BRAKED and FAULT[_field(resumed, 'fault')] == 'measurement_gap'
    assert ('measurement_gap', True) in c.reports and not c.core.active
    after = c.frame(41)
    assert after[0] == BRAKED and FAULT[_field(after, 'fault')] == 'measurement_gap', 'latched'
    ok, text = c.core.start()
    assert ok and 'clears the fault measurement_gap' in text
    restarted = c.frame(42)
    assert _field(restarted, 't_ref') == 0.0 and _field(restarted, 'active') == 1.0
    assert _field(restarted, 'fault') == 0.0 and restarted[0][3] == 0.0


def test_no_phi_for_the_watchdog_time_latches_the_brakes(values):
    c = _Controller(values)
    assert not c.core.check_stale(100.0), 'idle: nothing to supervise'
    c.core.start()
    c.frame(0)
    assert not c.core.check_stale(0.4)
    assert c.core.check_stale(0.6) and not c.core.check_stale(0.7), 'one trip'
    assert ('stale_phi', True) in c.reports and not c.core.active
    row = c.core.stale_row(T0)
    assert tuple(row[STATE['tau1']:STATE['brake'] + 1]) == BRAKED
    assert FAULT[row[STATE['fault']]] == 'stale_phi'
    assert c.frame(40)[0] == BRAKED, 'a phi after the trip does not resume the law'
    c.core.stop()
    assert c.core.start()[0] and _field(c.frame(41), 'active') == 1.0
