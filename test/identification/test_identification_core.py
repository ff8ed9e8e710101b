"""Identification scenarios, excitation objects and the identify command's bag handling (no ROS)."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.estimation.barrier_experiments import locked_rotor_steps
from robust_control_ros.estimation.identify_command import experiment_record, is_locked_rotor
from robust_control_ros.estimation.rig import RigMotor, simulate_rig
from robust_control_ros.identification.configure import excitation_settings, node_parameters, rig_plant
from robust_control_ros.identification.excitation import InjectionLoop, VoltageSchedule
from robust_control_ros.identification.scenarios import (identification_scenario_from_mapping, voltage_schedule)
from robust_control_ros.identification.topics import EXCITATION_STATE_LABELS
from robust_control_ros.pmsm.params import default_motor_params
from robust_control_ros.scenario import load_scenario

NAMES = ('identification_locked', 'identification_staircase', 'identification_pmsm')


def _raw(**over):
    raw = {'system': 'identification', 'name': 'x', 'experiment': 'locked_rotor', 'machine': {},
           'excitation': {'kind': 'random_steps', 'duration': 0.1}}
    raw.update(over)
    return raw


@pytest.mark.parametrize('name', NAMES)
def test_shipped_scenarios_load_with_three_nodes_and_criteria(name):
    s = load_scenario(name)
    assert s.nodes == ('plant_simulator', 'excitation_source', 'parameter_estimator')
    assert s.detail.criteria
    params = s.ros_parameters()
    assert set(params) == set(s.nodes)
    assert params['parameter_estimator']['estimator.sample_time'] == s.detail.sample_time


def test_machine_scale_multiplies_the_base_entries():
    s = identification_scenario_from_mapping(_raw(machine={'scale': {'R_a': 1.2}}))
    from robust_control_ros.barrier.params import default_barrier_params
    assert s.machine['params']['R_a'] == pytest.approx(1.2 * default_barrier_params().R_a)


@pytest.mark.parametrize('over, field', [
    ({'machine': {'scale': {'R_x': 1.1}}}, 'machine.scale.R_x'),
    ({'excitation': {'kind': 'staircase'}}, 'excitation.kind'),
    ({'excitation': {'kind': 'random_steps', 'levels': [5.0, 1.0]}}, 'excitation.levels'),
    ({'rig': {'delay': 1.0}}, 'rig.delay'),
    ({'criteria': [{'source': 'offline', 'param': 'J_mg', 'le': 0.1}]}, 'criteria[0].param'),
    ({'estimator': {'plant_model': 'pmsm_dq'}}, 'estimator.plant_model'),
    ({'bogus': 1}, 'bogus'),
])
def test_bad_fields_are_named(over, field):
    with pytest.raises(ConfigError) as info:
        identification_scenario_from_mapping(_raw(**over))
    assert info.value.field == field


def test_node_parameters_rebuild_the_batch_rig_and_schedule_exactly():
    """The rig plant and the voltages the nodes build give the batch record of the same seeds."""
    s = load_scenario('identification_locked')
    p = node_parameters(s.detail, s.ros)
    from robust_control_ros.config_values import unflatten
    from robust_control_ros.identification.configure import resolve_rig
    plant = rig_plant(unflatten(p['plant_simulator'], 'params'), resolve_rig(unflatten(p['plant_simulator'], 'plant')))
    ex = excitation_settings(unflatten(p['excitation_source'], 'excitation'))
    u = voltage_schedule(ex, ex['sample_time'])
    source = VoltageSchedule(u)
    source.start()
    rows = [plant.step(source.update(0.0)) for _ in range(u.size - 1)]
    rig = s.detail.rig
    batch = simulate_rig(plant.motor, u, rig['sample_time'], setup='locked', delay=rig['delay'],
                         noise={k: v for k, v in rig['noise'].items() if v}, seed=rig['seed'])
    np.testing.assert_array_equal([r.i_mean for r in rows], batch['i_mean'][1:])
    np.testing.assert_array_equal([r.u_a_mean for r in rows], batch['u_a_mean'][1:])


def test_voltage_schedule_runs_once_after_start_then_rests():
    src = VoltageSchedule([0.0, 3.0, 4.0])
    assert src.update(0.0) == 0.0 and not src.active
    src.start()
    assert [src.update(0.0) for _ in range(4)] == [3.0, 4.0, 0.0, 0.0]
    assert src.finished and not src.active


def test_injection_loop_refuses_bad_measurements_and_keeps_its_state():
    ex = load_scenario('identification_pmsm').detail.excitation
    loop = InjectionLoop(default_motor_params(), ex)
    loop.start()
    loop.update(0.0, (0.0, 0.0, 0.0))
    before = (loop.k, loop._int_d, loop._int_q, loop._int_w, loop._theta_prev)
    for bad in ((math.nan, 0.0, 0.0), (0.0, 1.0), None):
        with pytest.raises(CommandError):
            loop.update(0.0, bad)
    assert (loop.k, loop._int_d, loop._int_q, loop._int_w, loop._theta_prev) == before


def test_injection_loop_tracks_the_injected_current_on_the_pmsm_plant():
    from robust_control_ros.pmsm.plant import PmsmPlant, StepLoad
    ex = load_scenario('identification_pmsm').detail.excitation
    params = default_motor_params()
    loop = InjectionLoop(params, ex)
    plant = PmsmPlant(params, n_sub=32, load=StepLoad(T_L=ex['load_torque'], t_on=0.0, t_off=1e9))
    loop.start()
    i_d, ref = [], []
    for k in range(1500):
        x = plant.state
        i_d.append(x[2])
        ref.append(loop.id_ref[k])
        plant.step(loop.update(plant.t, (x[0], x[2], x[3])), ex['tau'])
    i_d, ref = np.array(i_d[500:]), np.array(ref[500:])
    assert np.std(i_d) > 0.5 * np.std(ref)                 # the d axis is excited
    assert np.mean(np.abs(i_d - ref)) < 0.5                # and follows i_d* (A)
    assert plant.state[1] == pytest.approx(ex['speed_final'], rel=0.1)


def _msg(labels, values):
    return SimpleNamespace(layout=SimpleNamespace(dim=[SimpleNamespace(label=','.join(labels))]), data=values)


def test_experiment_record_keeps_the_active_window_with_a_pre_roll():
    labels = ('stamp', 't', 'u_a_mean', 'i_mean', 'omega_m')
    plant = [(0, _msg(labels, [k * 1e-3, k * 5e-4, 0.0, 0.0, 0.0])) for k in range(100)]
    ex = [(0, _msg(EXCITATION_STATE_LABELS, [k * 1e-3, 1.0 if 40 <= k < 60 else 0.0, 0, 0, math.nan]))
          for k in range(100)]
    record, info = experiment_record({'/ns/plant_state': plant, '/ns/excitation_state': ex})
    first = 40 - 5
    assert record['stamp'][0] == pytest.approx(first * 1e-3)
    assert record['stamp'][-1] == pytest.approx(59e-3 + 0.02, abs=1e-9)
    assert info['selected'] == record['t'].size
    with pytest.raises(ConfigError):
        experiment_record({'/a/plant_state': plant, '/b/plant_state': plant})


def test_locked_and_free_records_are_told_apart():
    from robust_control_ros.barrier.params import default_barrier_params
    from robust_control_ros.estimation.barrier_experiments import gearmotor_staircase
    p = default_barrier_params()
    assert is_locked_rotor(locked_rotor_steps(p, duration=0.2))
    assert is_locked_rotor(locked_rotor_steps(p, duration=0.2, noise={'current': 0.02, 'speed': 0.5}))
    assert not is_locked_rotor(gearmotor_staircase(p, levels=(4.0, 8.0, 12.0)))
