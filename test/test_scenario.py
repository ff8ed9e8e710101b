"""Scenario files: the demo loads, every number resolves, and malformed files give errors naming the field."""
import copy
import math
import random

import pytest
import yaml

from robust_control_ros.barrier.params import default_barrier_params
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path
from robust_control_ros.scenario import load_scenario, scenario_from_mapping


@pytest.fixture(scope='module')
def demo_raw():
    return yaml.safe_load(config_path('scenarios', 'barrier_open.yaml').read_text())


def test_demo_scenario_resolves_expressions():
    scenario = load_scenario('barrier_open')
    params = scenario.sections['params']
    assert params['N_g'] == pytest.approx(1 / 300)
    assert params['beta'] == pytest.approx(4 * math.pi / 3)
    assert scenario.sections['reference']['theta_target'] == pytest.approx(math.pi / 2)
    assert scenario.duration == 5.0
    assert scenario.namespace == '/barrier'


def test_demo_scenario_uses_the_nominal_parameter_file():
    """The demo runs the package's proposed parameter set; config/barrier/params.yaml holds the same numbers."""
    scenario = load_scenario('barrier_open')
    assert scenario.sections['params'] == pytest.approx(default_barrier_params().to_mapping())


def test_node_parameters_are_flat_and_typed():
    nodes = load_scenario('barrier_open').ros_parameters()
    assert set(nodes) == {'plant_simulator', 'barrier_controller'}
    plant = nodes['plant_simulator']
    assert isinstance(plant['params.R_a'], float)
    assert isinstance(plant['params.n_br'], int)
    assert plant['plant.mode'] == 'switched'
    assert isinstance(plant['plant.n_sub'], int)
    assert plant['plant.mismatch.J_scale'] == 1.0
    assert plant['scenario'].endswith('barrier_open.yaml')
    controller = nodes['barrier_controller']
    assert controller['controller.k_p'] == pytest.approx(6.8059)
    assert controller['reference.duration'] == 5.0
    assert not any(key.startswith('plant.') for key in controller)


def _error_for(raw, tmp_path):
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(raw) if not isinstance(raw, str) else raw)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    return info.value


def test_malformed_yaml_names_the_line(tmp_path):
    error = _error_for('name: x\nparams: [1, 2\n', tmp_path)
    assert 'not valid YAML' in str(error) and 'line' in str(error)


def test_missing_section_is_named(demo_raw, tmp_path):
    raw = copy.deepcopy(demo_raw)
    del raw['controller']
    assert _error_for(raw, tmp_path).field == 'controller'


def test_unknown_key_is_refused(demo_raw, tmp_path):
    raw = copy.deepcopy(demo_raw)
    raw['plant']['wind']['tau_w2'] = 1.0
    error = _error_for(raw, tmp_path)
    assert error.field == 'plant.wind.tau_w2' and 'unknown key' in str(error)


def test_out_of_range_parameter_names_field_and_range(demo_raw, tmp_path):
    raw = copy.deepcopy(demo_raw)
    raw['params']['R_a'] = -0.8
    error = _error_for(raw, tmp_path)
    assert error.field == 'params.R_a'
    assert '100' in str(error) and '-0.8' in str(error)


def test_non_numeric_value_is_refused(demo_raw, tmp_path):
    raw = copy.deepcopy(demo_raw)
    raw['reference']['t_move'] = 'three seconds'
    assert _error_for(raw, tmp_path).field == 'reference.t_move'


def test_negative_gain_is_refused(demo_raw, tmp_path):
    raw = copy.deepcopy(demo_raw)
    raw['controller']['k_p'] = -1.0
    assert _error_for(raw, tmp_path).field == 'controller.k_p'


def test_unknown_plant_mode_lists_the_choices(demo_raw, tmp_path):
    raw = copy.deepcopy(demo_raw)
    raw['plant']['mode'] = 'averaged'
    error = _error_for(raw, tmp_path)
    assert error.field == 'plant.mode' and 'switched' in str(error)


def test_unknown_scenario_name_lists_known_ones():
    with pytest.raises(ConfigError) as info:
        load_scenario('no_such_scenario')
    assert 'barrier_open' in str(info.value)


def test_empty_file_is_refused(tmp_path):
    assert _error_for('', tmp_path).field == 'scenario'


def test_scenario_from_mapping_rejects_relative_namespace(demo_raw):
    raw = copy.deepcopy(demo_raw)
    raw['namespace'] = 'barrier'
    with pytest.raises(ConfigError) as info:
        scenario_from_mapping(raw)
    assert info.value.field == 'namespace'


def test_extends_merges_only_what_differs(tmp_path):
    path = tmp_path / 'heavy.yaml'
    path.write_text('extends: barrier_open\nname: heavy\nplant:\n  mismatch: {J_scale: 1.2}\n'
                    '  wind: {tau_w0: 10}\n')
    scenario = load_scenario(path)
    base = load_scenario('barrier_open')
    assert scenario.name == 'heavy'
    assert scenario.sections['plant']['mismatch'] == {'J_scale': 1.2, 'fr_scale': 1.0}
    assert scenario.sections['plant']['wind'] == dict(base.sections['plant']['wind'], tau_w0=10.0)
    assert scenario.sections['params'] == base.sections['params']


def test_extends_cycle_is_refused(tmp_path):
    (tmp_path / 'a.yaml').write_text('extends: b.yaml\nname: a\n')
    (tmp_path / 'b.yaml').write_text('extends: a.yaml\nname: b\n')
    with pytest.raises(ConfigError) as info:
        load_scenario(tmp_path / 'a.yaml')
    assert info.value.field == 'extends'


def _png():
    """A 1x1 grey PNG."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack('>I', len(data)) + kind + data + struct.pack('>I', zlib.crc32(kind + data))
    return (b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', 1, 1, 8, 0, 0, 0, 0))
            + chunk(b'IDAT', zlib.compress(b'\x00\x80')) + chunk(b'IEND', b''))


#: Files a user may pass by mistake for a scenario: none is a YAML mapping.
NOT_A_SCENARIO = {
    'random_bytes': random.Random(14).randbytes(4096),
    'png': _png(),
    'nul_bytes': bytes(4096),
    'empty': b'',
    'list': b'- name: barrier_open\n- system: barrier\n',
    'scalar': b'barrier_open\n',
}
#: Those of them that are not text at all.
BINARY = ('random_bytes', 'png', 'nul_bytes')


def _load_pmsm(path):
    from robust_control_ros.pmsm.scenarios import load_pmsm_scenario
    return load_pmsm_scenario(path)


def _load_barrier_params(path):
    from robust_control_ros.barrier.params import load_barrier_params
    return load_barrier_params(path)


#: (loader, the files it must refuse): the scenario loader, a system's own schema, a parameter file.
LOADERS = {'scenario': (load_scenario, sorted(NOT_A_SCENARIO)), 'pmsm': (_load_pmsm, sorted(NOT_A_SCENARIO)),
           'barrier_params': (_load_barrier_params, BINARY)}


@pytest.mark.parametrize('loader, kind', [(name, kind) for name, (_, kinds) in LOADERS.items() for kind in kinds])
def test_a_file_that_is_not_a_yaml_mapping_is_refused_naming_the_file(loader, kind, tmp_path):
    path = tmp_path / f'{kind}.yaml'
    path.write_bytes(NOT_A_SCENARIO[kind])
    with pytest.raises(ConfigError) as info:
        LOADERS[loader][0](path)
    assert str(path.resolve()) in str(info.value) or str(path) in str(info.value)
    assert '\n' not in str(info.value)
    if loader == 'scenario':
        assert info.value.field == 'scenario'


def test_barrier_sections_replaced_on_the_scenario_reach_the_node_parameters():
    from dataclasses import replace
    scenario = load_scenario('barrier_open')
    plant = dict(scenario.sections['plant'], restitution=0.25)
    changed = replace(scenario, sections=dict(scenario.sections, plant=plant))
    assert changed.node_parameters()['plant_simulator']['plant.restitution'] == 0.25
    assert scenario.node_parameters()['plant_simulator']['plant.restitution'] != 0.25
