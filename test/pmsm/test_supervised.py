"""The PMSM controller as a loop drives it (robust_control_ros.pmsm.supervised), in-process, no ROS.

Stepped against the plant with plant-time stamps, as the composed loop does, it is the batch closed loop of
robust_control_ros.pmsm.simulate sample for sample; and it keeps the safe output for what it must refuse.
"""
import math

import numpy as np
import pytest

from robust_control_ros.config_values import unflatten
from robust_control_ros.pmsm import topics
from robust_control_ros.pmsm.configure import build_plant, resolve_controller, resolve_plant, resolve_reference
from robust_control_ros.pmsm.simulate import run
from robust_control_ros.pmsm.supervised import SAFE, SupervisedPmsmController
from robust_control_ros.scenario import load_scenario

COLUMN = {name: i for i, name in enumerate(topics.CONTROLLER_STATE_LABELS)}
T0_NS = 1_700_000_000 * 10**9


def _loop(name, case=None):
    scenario = load_scenario(name)
    if case is not None:
        scenario = scenario.with_case(case)
    parameters = scenario.node_parameters()
    plant_values, controller_values = parameters['plant_simulator'], parameters['pmsm_hosm_controller']
    plant = build_plant(unflatten(plant_values, 'params'), resolve_plant(unflatten(plant_values, 'plant')))
    reports = []
    core = SupervisedPmsmController(unflatten(controller_values, 'params'),
                                    resolve_controller(unflatten(controller_values, 'controller')),
                                    resolve_reference(unflatten(controller_values, 'reference')),
                                    lambda key, text, error: reports.append((key, error)))
    return scenario, plant, core, reports


def _step(plant, core, k, tau_ns, position=None):
    m = plant.measure()
    stamp = T0_NS + k * tau_ns
    answer = core.sample(stamp, position or (m.theta, m.i_d, m.i_q), stamp * 1e-9, stamp)
    if answer is not None:
        plant.step(answer[0], tau_ns * 1e-9)
    return answer


@pytest.mark.parametrize('name, case', [('pmsm_s1_8khz', None), ('pmsm_s6_8khz', 'b_observer_in_loop')])
def test_stepped_with_plant_time_it_is_the_batch_loop_sample_for_sample(name, case):
    scenario, plant, core, reports = _loop(name, case)
    tau_ns = int(round(scenario.ros['tau'] * 1e9))
    ok, _ = core.start()
    assert ok
    n = 2400    # 0.3 s at 8 kHz
    rows = [_step(plant, core, k, tau_ns)[1] for k in range(n)]
    batch = run(scenario.detail, case, duration=n * scenario.ros['tau'])
    theta = np.array([r[COLUMN['theta']] for r in rows])
    t_ref = np.array([r[COLUMN['t_ref']] for r in rows])
    assert not reports
    assert np.allclose(t_ref, batch.t, atol=1e-12)
    assert np.array_equal(theta, batch.theta), 'the controller must see the plant the batch run integrates'
    assert np.array_equal(np.array([r[COLUMN['u_q']] for r in rows]), batch.u_q)
    assert all(r[COLUMN['active']] == 1.0 and r[COLUMN['fault']] == 0.0 for r in rows)


def test_idle_until_started_then_the_trajectory_runs_from_the_next_sample():
    _, plant, core, _ = _loop('pmsm_s1_8khz')
    command, row = _step(plant, core, 0, 125_000)
    assert command == SAFE and row[COLUMN['active']] == 0.0 and math.isnan(row[COLUMN['t_ref']])
    core.start()
    _, row = _step(plant, core, 1, 125_000)
    assert row[COLUMN['active']] == 1.0 and row[COLUMN['t_ref']] == 0.0
    _, row = _step(plant, core, 9, 125_000)          # eight periods later by the stamps: t_ref follows them
    assert row[COLUMN['t_ref']] == pytest.approx(8 * 125e-6, abs=1e-12)
    assert core.stop() and not core.active


def test_a_repeated_stamp_is_not_answered_and_a_bad_sample_gets_zero_voltage():
    _, plant, core, reports = _loop('pmsm_s1_8khz')
    core.start()
    _step(plant, core, 0, 125_000)
    assert _step(plant, core, 0, 125_000) is None and reports[-1] == ('duplicate_stamp', False)
    command, row = core.sample(T0_NS + 125_000, None, 1.0, T0_NS, rejected='joint_states: rotor is NaN')
    assert command == SAFE and row[COLUMN['fault']] == topics.FAULT_CODES['rejected_measurement']
    assert reports[-1] == ('rejected_measurement', False)


def test_a_runaway_rotor_trips_the_following_error_and_stays_at_zero_voltage():
    _, plant, core, reports = _loop('pmsm_s1_8khz')
    core.start()
    window_ticks = int(core.config['following_error_time'] / core.tau) + 2
    for k in range(window_ticks):
        answer = _step(plant, core, k, 125_000, position=(1.0 + 1e-3 * k, 0.0, 0.0))
    command, row = answer
    assert ('following_error', True) in reports and core.supervisor.faulted
    assert command == SAFE and row[COLUMN['fault']] == topics.FAULT_CODES['following_error']
    command, _ = _step(plant, core, window_ticks, 125_000)
    assert command == SAFE, 'latched until a new start'
    assert core.start()[0]


def test_a_gain_change_is_taken_only_while_idle():
    _, plant, core, _ = _loop('pmsm_s1_8khz')
    config = dict(core.config, gains='scheme_a_robust')
    core.start()
    _step(plant, core, 0, 125_000)
    assert 'call ~/stop first' in core.reconfigure(config)
    core.stop()
    assert core.reconfigure(config) is None and core.config['gains'] == 'scheme_a_robust'
    assert 'fixed' in core.reconfigure(dict(config, tau=1e-3))
