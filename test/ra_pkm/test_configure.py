"""RA-PKM scenario -> node parameters -> core objects (ra_pkm/configure.py), and the log rebuilt from records."""
import numpy as np
import pytest

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import ConfigError
from robust_control_ros.ra_pkm import configure
from robust_control_ros.ra_pkm.simulate import build, simulate
from robust_control_ros.scenario import load_scenario


def _node_objects(scenario):
    params = scenario.node_parameters()
    pv, cv_ = params['plant_simulator'], params['ra_pkm_controller']
    plant = configure.build_plant(unflatten(pv, 'model'), configure.resolve_plant(unflatten(pv, 'plant')))
    config = configure.resolve_controller(unflatten(cv_, 'controller'))
    law = configure.build_controller(unflatten(cv_, 'model'), config)
    reference = configure.resolve_reference(unflatten(cv_, 'reference'))
    return plant, law, reference, config


@pytest.mark.parametrize('name, case', [('ra_pkm_s2', 'pd'), ('ra_pkm_s10', None), ('ra_pkm_s3', 'af_unequal'),
                                        ('ra_pkm_s8', None)])
def test_node_parameters_rebuild_the_batch_loop_exactly(name, case):
    scenario = load_scenario(name)
    scenario = scenario.with_case(case or scenario.cases[0])
    plant, law, reference, config = _node_objects(scenario)
    node_log = simulate(plant, law, reference, config.Ts, 1.2)
    parts = build(scenario.detail, scenario.case)
    batch_log = simulate(parts['plant'], parts['controller'], parts['reference'], parts['Ts'], 1.2)
    assert np.array_equal(node_log.c, batch_log.c) and np.array_equal(node_log.x, batch_log.x)


def test_every_case_gets_its_plant_and_controller_settings():
    scenario = load_scenario('ra_pkm_s3')
    assert scenario.namespace == '/ra_pkm' and scenario.ros['tau'] == pytest.approx(1e-3)
    values = {c: scenario.with_case(c).node_parameters() for c in ('af', 'pd', 'af_clean', 'af_command_unequal')}
    assert values['af']['ra_pkm_controller']['controller.mode'] == 'pd_af'
    assert values['pd']['ra_pkm_controller']['controller.mode'] == 'pd'
    assert values['af']['plant_simulator']['plant.offset'] == pytest.approx([4e-3, 3e-3, -2e-3])
    assert values['af_clean']['plant_simulator']['plant.offset'] == [0.0, 0.0, 0.0]
    unequal = values['af_command_unequal']['ra_pkm_controller']
    assert unequal['controller.af_form'] == 'command' and unequal['controller.gains.pd.k_p'] == [10.0, 20.0, 5.0]


def test_bad_node_parameters_name_the_field():
    values = unflatten(load_scenario('ra_pkm_s1').node_parameters()['plant_simulator'], 'plant')
    with pytest.raises(ConfigError, match=r'plant\.offset'):
        configure.resolve_plant(dict(values, offset=[0.0, 0.0]))
    with pytest.raises(ConfigError, match=r'plant\.drive_limit'):
        configure.resolve_plant(dict(values, drive_limit=-1.0))
    c = unflatten(load_scenario('ra_pkm_s1').node_parameters()['ra_pkm_controller'], 'controller')
    with pytest.raises(ConfigError, match=r'controller\.mode'):
        configure.resolve_controller(dict(c, mode='fast'))
    with pytest.raises(ConfigError, match='case'):
        load_scenario('ra_pkm_s3').with_case('nope')
