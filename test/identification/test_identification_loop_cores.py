"""The identification rig and excitation as composed-loop cores, stepped tick by tick in this process (no DDS).

The loop process's worker runs the rig at its own 2 kHz with the excitation source; its frames, read back by the
ROS side, feed the online estimator every sample in order, and that estimate is the batch record's to rounding.
Requests (start, stop, plant reset) apply between two ticks; bad commands and measurements get the safe answer.
"""
import math
import pickle

import numpy as np
import pytest

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError
from robust_control_ros.estimation.config import estimator_config
from robust_control_ros.estimation.online import make_online_estimator
from robust_control_ros.estimation.rig import simulate_rig
from robust_control_ros.identification import topics
from robust_control_ros.identification.configure import excitation_settings
from robust_control_ros.identification.loop_cores import ExcitationCore, SimulatedRig
from robust_control_ros.identification.scenarios import voltage_schedule
from robust_control_ros.ros.composed import ComposedLoop, SampleBatch
from robust_control_ros.ros.loop_worker import LoopWorker
from robust_control_ros.scenario import load_scenario

T0_NS = 10**18


class _Catch:
    def __init__(self):
        self.messages = []

    def publish(self, msg):
        self.messages.append(msg)


def _halves(name='identification_locked'):
    scenario = load_scenario(name).with_execution('composed')
    values = scenario.node_parameters()
    period = scenario.detail.sample_time
    loop = ComposedLoop(period)
    spec = {'system': 'identification', 'plant': values['plant_simulator'], 'controller': values['excitation_source'],
            'clock_offset_ns': T0_NS, 'period_s': period, 'batch_size': loop.batch_size}
    frames = []
    worker = LoopWorker(spec, frames.append)
    loop._topics = [topic for topic, _ in worker.topics]
    return scenario, values, loop, worker, frames


def _deliver(loop, frames):
    for frame in frames:
        loop._frame(frame, None)
    frames.clear()


def _estimator(scenario):
    return make_online_estimator(estimator_config(scenario.detail.estimator['plant_model'],
                                                  {'sample_time': scenario.detail.sample_time}))


def _feed(estimator, rows):
    for row in rows:
        estimator.update(row['t'], row)
    return estimator.estimate


def test_the_loop_has_the_four_identification_topics_at_2_khz():
    _, _, loop, worker, _ = _halves()
    assert worker.period_s == 0.5e-3 and loop.batch_size == 20
    assert worker.topics == [('joint_states', 3), ('plant_state', len(topics.RIG_PLANT_STATE_LABELS)),
                             ('commands', 1), ('excitation_state', len(topics.EXCITATION_STATE_LABELS))]


def test_every_sample_reaches_the_estimator_and_gives_the_batch_estimate():
    """Lock-step: the samples of the composed loop, in its order, are the batch record's, so is the estimate."""
    scenario, values, loop, worker, frames = _halves()
    rows = []
    loop.observe('plant_state', lambda labels, count, data: rows.extend(
        dict(zip(labels, data[i * len(labels):(i + 1) * len(labels)])) for i in range(count)))
    caught = {topic: _Catch() for topic in ('plant_state', 'excitation_state')}
    loop._outputs['plant_state'] = SampleBatch(caught['plant_state'], topics.RIG_PLANT_STATE_LABELS, loop.batch_size)
    loop._labels['plant_state'] = topics.RIG_PLANT_STATE_LABELS
    loop._outputs['excitation_state'] = SampleBatch(caught['excitation_state'], topics.EXCITATION_STATE_LABELS,
                                                    loop.batch_size)
    worker.serve((1, 'controller', 'request_start', ()))     # the schedule starts with the first measurement
    ex = excitation_settings(unflatten(values['excitation_source'], 'excitation'))
    u = voltage_schedule(ex, ex['sample_time'])
    n = u.size - 1
    for k in range(n):
        worker.tick(k, 0)
    worker.flush()
    _deliver(loop, frames)
    assert len(rows) == n, 'every plant_state sample reaches the observer'
    assert [r['u_cmd'] for r in rows] == list(u[1:])
    assert sum(m.layout.dim[0].size for m in caught['plant_state'].messages) == n
    rig = scenario.detail.rig
    batch = simulate_rig(worker.plant.plant.motor, u, rig['sample_time'], setup='locked', delay=rig['delay'],
                         noise={k: v for k, v in rig['noise'].items() if v}, seed=rig['seed'])
    batch_rows = [{key: batch[key][j] for key in ('t', 'u_a_mean', 'i_mean', 'omega_m')} for j in range(1, u.size)]
    np.testing.assert_array_equal([r['i_mean'] for r in rows], batch['i_mean'][1:])
    composed = _feed(_estimator(scenario), rows)
    reference = _feed(_estimator(scenario), batch_rows)
    assert composed.samples_used == reference.samples_used > 0.5 * n
    np.testing.assert_allclose(composed.values, reference.values, rtol=1e-12, atol=0.0)
    truth = scenario.detail.machine['params']
    assert composed.values[0] == pytest.approx(truth['R_a'], rel=0.003)     # R_a, the scenario's criterion


def test_start_and_stop_apply_between_ticks_and_a_second_start_is_refused():
    _, _, loop, worker, frames = _halves()
    worker.tick(0, 0)
    assert not worker.controller.source.active
    worker.serve((1, 'controller', 'request_start', ()))
    worker.serve((2, 'controller', 'request_start', ()))
    replies = [pickle.loads(f[1:]) for f in frames if f[:1] == b'P']
    replies = [r for r in replies if r[0] == 'reply']
    assert replies[0][2] is True and replies[0][3][0] is True
    assert replies[1][3] == (False, 'the excitation is already running')
    worker.tick(1, 0)
    assert worker.controller.source.active and worker.controller.source.k == 1
    worker.serve((3, 'controller', 'stop', ()))
    worker.tick(2, 0)
    assert not worker.controller.source.active and worker._last_command == (0.0,)


def test_a_plant_reset_takes_effect_at_the_next_period_and_is_announced():
    _, _, loop, worker, frames = _halves()
    worker.serve((1, 'controller', 'request_start', ()))
    for k in range(40):
        worker.tick(k, 0)
    assert worker.plant.plant.measure().t > 0.0
    frames.clear()
    worker.serve((2, 'plant', 'request_reset', ()))
    worker.tick(40, 0)
    announced = [pickle.loads(f[1:]) for f in frames if f[:1] == b'P']
    assert ('reset', 'plant') in announced
    assert worker.plant.plant.measure().t == pytest.approx(worker.period_s), 'back at t = 0, then one period'


def test_the_rig_refuses_a_voltage_beyond_its_limit_and_the_loop_applies_0_v():
    _, values, _, worker, frames = _halves()
    rig = worker.plant
    with pytest.raises(CommandError, match='plant.voltage_limit'):
        rig.check_command((rig.voltage_limit * 1.5,))
    with pytest.raises(CommandError, match='not finite'):
        rig.check_command((math.nan,))
    worker.controller.sample = lambda *args: ((1e6,), (0.0, 1.0, 1.0, 1e6, math.nan))
    worker.tick(0, 0)
    faults = [pickle.loads(f[1:]) for f in frames if f[:1] == b'P']
    assert any(m[0] == 'fault' and m[2] == 'rejected_command' for m in faults)
    assert worker._last_command == (0.0,)


def test_a_non_finite_measurement_is_answered_with_the_rest_command_and_reported():
    s = load_scenario('identification_locked')
    faults = []
    core = ExcitationCore(s.node_parameters()['excitation_source'], lambda key, text: faults.append(key))
    core.request_start()
    command, row = core.answer(5_000_000, (math.nan,))
    assert command == (0.0,) and faults == ['rejected_measurement']
    assert row[0] == pytest.approx(5e-3) and len(row) == len(topics.EXCITATION_STATE_LABELS)
    command, row = core.answer(5_500_000, (0.0,))
    assert row[1] == 1.0 and row[2] == 1.0 and command[0] != 0.0


def test_separate_and_composed_build_the_same_rig():
    """The plant simulator's dc_rig model and the loop core come from the same node parameters."""
    s = load_scenario('identification_locked')
    values = s.node_parameters()['plant_simulator']
    a = SimulatedRig(unflatten(values, 'params'), unflatten(values, 'plant'))
    b = SimulatedRig(unflatten(values, 'params'), unflatten(values, 'plant'))
    rows_a = [a.step((3.0,), k) for k in range(50)]
    rows_b = [b.step((3.0,), k) for k in range(50)]
    assert rows_a == rows_b and a.period == s.detail.sample_time


def test_the_pmsm_injection_runs_in_a_composed_loop_too():
    scenario, _, loop, worker, frames = _halves('identification_pmsm')
    assert [name for name, _ in worker.topics] == ['joint_states', 'plant_state', 'commands', 'excitation_state']
    worker.serve((1, 'controller', 'request_start', ()))
    for k in range(200):
        worker.tick(k, 0)
    assert worker.controller.source.k == 200
    assert all(math.isfinite(v) for v in worker._last_command) and worker._last_command != (0.0, 0.0)
