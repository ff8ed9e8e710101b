"""The CAN bridge as the plant of a composed loop, in this process: the loop process's worker over the virtual
bus with three simulated CiA 402 drives, stepped tick by tick on a clock that advances one period per tick.

Every tick is one bus cycle; the command computed from the feedback of SYNC k acts from SYNC k+1 (as in separate
execution) and is never late; every measurement has its plant row; a drive fault stops that drive inside the
bridge whatever the controller sends, is reported, and clears only on recover.
"""
import pickle

import numpy as np
import pytest

from robust_control_ros.ra_pkm import topics
from robust_control_ros.ros.loop_worker import LoopWorker, SteppedClock, run_stepped, topic_samples
from robust_control_ros.scenario import load_scenario


@pytest.fixture
def can_loop():
    scenario = load_scenario('ra_pkm_s1_can')
    values = scenario.node_parameters()
    plant = dict(values['can_bridge'], **{'sim.feedback_timeout': 0.1, 'sim.watchdog_min': 0.5})
    period = plant['plant.Ts']
    clock = SteppedClock(period)
    frames = []
    worker = LoopWorker({'system': 'ra_pkm', 'plant': plant, 'controller': values['ra_pkm_controller'],
                         'clock_offset_ns': 0, 'period_s': period, 'batch_size': 1}, frames.append, clock)

    def run(ticks):
        run_stepped(worker, clock, ticks)

    yield worker, frames, run
    worker.plant.close()


def _rows(worker, frames):
    labels = {'joint_states': None, 'plant_state': topics.PLANT_STATE_LABELS, 'commands': topics.COMMAND_LABELS,
              'controller_state': topics.CONTROLLER_STATE_LABELS}
    out = {name: [] for name in labels}
    for name, stamp_ns, sample in topic_samples(frames, [name for name, _ in worker.topics]):
        these = labels[name]
        out[name].append(dict(zip(these, sample)) if these else (stamp_ns, sample))
    return out


def _messages(frames, kind):
    return [m for m in (pickle.loads(f[1:]) for f in frames if f[:1] == b'P') if m[0] == kind]


def test_each_tick_is_one_bus_cycle_and_the_command_acts_from_the_next_sync(can_loop):
    worker, frames, run = can_loop
    worker.serve((1, 'plant', 'request_reset', ()))
    worker.serve((2, 'controller', 'start', ()))
    run(300)
    worker.flush()
    rows = _rows(worker, frames)
    assert len(rows['joint_states']) == 300 and len(rows['commands']) == 300
    assert not _messages(frames, 'fault'), _messages(frames, 'fault')
    plant = rows['plant_state']
    assert len(plant) >= 298, 'every measurement has its plant row (the last may still be on its way)'
    stamps = [stamp for stamp, _ in rows['joint_states']]
    assert np.allclose(np.diff(stamps), 4e6), 'plant-time stamps, one SYNC period apart'
    by_stamp = {round(r['stamp'], 6): r for r in plant}
    commands = [[r[f'c_{i}'] for i in (1, 2, 3)] for r in rows['commands']]
    controller = rows['controller_state']
    active = [k for k, r in enumerate(controller) if r['active'] == 1.0]
    assert active and len(active) > 250
    # the torque the drives applied over [t_{k+1}, t_{k+2}) is the command answering the measurement of t_k,
    # to the drives' torque unit (rated torque / 1000)
    checked = 0
    for k in active[:-2]:
        applied = by_stamp.get(round(controller[k + 1]['stamp'], 6))
        if applied is None:
            continue
        np.testing.assert_allclose([applied[f'c_{i}'] for i in (1, 2, 3)], commands[k], atol=0.086e-3 / 2 + 1e-12)
        checked += 1
    assert checked > 250
    assert max(abs(c) for row in commands[active[0]:] for c in row) > 1e-3, 'the controller really moves the EE'
    # what the can_bridge node reports: every drive enabled, the SYNC -> feedback latency measured
    worker.send_status()
    status = [m for m in _messages(frames, 'status') if m[1] == 'plant'][-1][2]
    assert [d.state for d in status['devices']] == ['OPERATION ENABLED'] * 3
    assert status['incomplete'] == 0 and status['bus'].state == 'ok'
    assert 0.0 < status['latency']['sync_feedback_latency_run_p99_us'] < 100_000.0


def test_a_drive_fault_stops_that_drive_whatever_the_controller_sends_until_recover(can_loop):
    worker, frames, run = can_loop
    worker.serve((1, 'plant', 'request_reset', ()))
    worker.serve((2, 'controller', 'start', ()))
    run(20)
    worker.serve((3, 'plant', 'inject', ('emcy actuator_2 0x4310',)))
    run(20)
    worker.send_status()
    status = [m for m in _messages(frames, 'status') if m[1] == 'plant'][-1][2]
    faulted = {d.name: d for d in status['devices']}
    assert faulted['actuator_2'].fault is not None and faulted['actuator_2'].fault.kind == 'emcy'
    assert faulted['actuator_2'].last_emcy == 0x4310
    assert faulted['actuator_1'].held and faulted['actuator_3'].held, 'on_fault: stop_all'
    frames.clear()
    run(10)
    worker.flush()
    plant = _rows(worker, frames)['plant_state']
    assert plant and all(r[f'c_{i}'] == 0.0 for r in plant for i in (1, 2, 3)), 'no torque reaches a stopped drive'
    bad = (4, 'plant', 'recover', ('no_such_drive',))
    worker.serve(bad)
    reply = _messages(frames, 'reply')[-1]
    assert reply[:3] == ('reply', 4, False) and 'no_such_drive' in reply[3]
    worker.serve((5, 'plant', 'recover', ()))
    reply = _messages(frames, 'reply')[-1]
    assert reply[2] is True and 'actuator_2' in reply[3]
    run(20)
    worker.send_status()
    status = [m for m in _messages(frames, 'status') if m[1] == 'plant'][-1][2]
    assert all(d.fault is None and not d.held for d in status['devices'])


def test_the_can_cycle_benchmark_measures_the_latency_and_the_drives_own_work():
    from robust_control_ros.bench import can_cycle_costs
    result = can_cycle_costs(cycles=40)
    assert result['cycles'] == 40
    assert 0.0 < result['sync_feedback_p50_us'] <= result['sync_feedback_p99_us']
    assert 0.0 < result['drives_sync_work_p50_us'] <= result['drives_sync_work_p99_us']
