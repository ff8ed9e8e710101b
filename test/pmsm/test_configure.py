"""PMSM scenario -> node parameters -> core objects (pmsm/configure.py) and reference checks, without ROS."""
import math

import pytest

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.pmsm import configure
from robust_control_ros.pmsm.reference import ReferenceLimits, checked_reference_sample, extrapolated, reference_peaks
from robust_control_ros.pmsm.simulate import build, simulate
from robust_control_ros.scenario import load_scenario


def _objects(scenario):
    params = scenario.node_parameters()
    plant_values, ctrl_values = params['plant_simulator'], params['pmsm_hosm_controller']
    plant = configure.build_plant(unflatten(plant_values, 'params'),
                                  configure.resolve_plant(unflatten(plant_values, 'plant')))
    law = configure.build_controller(unflatten(ctrl_values, 'params'),
                                     configure.resolve_controller(unflatten(ctrl_values, 'controller')))
    reference = configure.internal_reference(configure.resolve_reference(unflatten(ctrl_values, 'reference')))
    return plant, law, reference, params


def test_node_parameters_rebuild_the_batch_loop_exactly():
    scenario = load_scenario('pmsm_s3a')
    plant, law, reference, params = _objects(scenario)
    assert params['plant_simulator']['plant.n_sub'] == 32  # the 31.25 µs sub-step of the 8 kHz runs
    assert params['pmsm_hosm_controller']['controller.gains'] == 'scheme_a_1khz'
    node_log = simulate(plant, law, reference, 1e-3, 1.5)
    batch_plant, batch_law, batch_ref, _ = build(scenario.detail, tau=1e-3, gains='scheme_a_1khz')
    batch_log = simulate(batch_plant, batch_law, batch_ref, 1e-3, 1.5)
    assert (node_log.theta == batch_log.theta).all() and (node_log.tl_hat[1:] == batch_log.tl_hat[1:]).all()


def test_each_case_carries_its_parameter_errors():
    scenario = load_scenario('pmsm_s4')
    assert len(scenario.cases) == 9
    for name, case in zip(scenario.cases, scenario.detail.cases):
        values = scenario.with_case(name).node_parameters()['plant_simulator']
        assert (values['plant.delta.R'], values['plant.delta.Ld']) == (case.dR, case.dLd)
    with pytest.raises(ConfigError, match='case'):
        scenario.with_case('nope')


@pytest.mark.parametrize('ros, field', [
    ({'tau': 0.0}, 'ros.tau'), ({'gains': 'scheme_b_recommended'}, 'ros.gains'), ({'case': 'x'}, 'case'),
    ({'namespace': 'pmsm'}, 'ros.namespace'), ({'speed': 1}, 'ros.speed')])
def test_ros_section_errors_name_the_field(tmp_path, ros, field):
    import yaml
    from robust_control_ros.resources import config_path
    raw = yaml.safe_load(config_path('scenarios', 'pmsm_s1.yaml').read_text())
    raw['ros'] = ros
    path = tmp_path / 'pmsm_s1.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match=field.replace('.', r'\.')):
        load_scenario(path)


def test_internal_reference_must_respect_the_limits():
    values = unflatten(load_scenario('pmsm_s1').node_parameters()['pmsm_hosm_controller'], 'reference')
    configure.resolve_reference(values)
    with pytest.raises(ConfigError, match='reference.max_acceleration'):
        configure.resolve_reference(dict(values, max_acceleration=50.0))  # the cos² trajectory peaks at 62 rad/s²


def test_internal_reference_holds_at_rest_after_its_duration():
    values = unflatten(load_scenario('pmsm_s1').node_parameters()['pmsm_hosm_controller'], 'reference')
    reference = configure.resolve_reference(values)
    assert configure.is_rest_point(reference)
    sample = configure.internal_reference(reference)
    assert sample(5.0) == pytest.approx((0.0, 0.0, 0.0, 0.0, 0.0), abs=1e-12)
    assert reference_peaks(math.pi / 2, math.pi)[2] == pytest.approx(62.0, abs=0.1)


def test_reference_samples_are_checked_against_limits_and_jumps():
    limits = ReferenceLimits()
    first = checked_reference_sample([0.1, 1.0, 0.0, 0.0], limits)
    assert first == (0.1, 1.0, 0.0, 0.0, 0.0)
    # a sample that continues the previous one (1 rad/s for 1 ms) is fine; a 0.05 rad jump is not
    assert checked_reference_sample([0.101, 1.0, 0.0, 0.0, 0.0], limits, first, 1e-3)[0] == 0.101
    with pytest.raises(CommandError, match='jumps'):
        checked_reference_sample([0.151, 1.0, 0.0, 0.0, 0.0], limits, first, 1e-3)
    for bad, match in (([0.0, 200.0, 0, 0], 'velocity'), ([0.0, 0.0, 1e3, 0], 'acceleration'),
                       ([0.0, 0.0, 0.0, 1e5], 'jerk'), ([math.nan, 0, 0, 0], 'non-finite'), ([0.0, 0.0], '4 or 5')):
        with pytest.raises(CommandError, match=match):
            checked_reference_sample(bad, limits)
    assert extrapolated((0.0, 1.0, 2.0, 6.0, 24.0), 1.0) == pytest.approx((1 + 1 + 1 + 1, 1 + 2 + 3 + 4, 2 + 6 + 12, 30, 24))
