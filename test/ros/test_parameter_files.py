"""A node started with a complete parameter file (the runner's, the launch files', a composed loop's) takes it as
the truth: its system's reader checks the values and gives the descriptors, and the scenario is not read again.
Anything less falls back to the scenario's defaults."""
import pytest
from rclpy.parameter import Parameter

from robust_control_ros import config_values as cv
from robust_control_ros import systems
from robust_control_ros.ros.scenario_params import checked_constraint, complete_parameters, scenario_spec
from robust_control_ros.scenario import load_scenario

#: One or two scenarios of each system, and each way of running a plant (simulator, CAN in the bridge, CAN devices
#: in a process of their own).
SCENARIOS = ('barrier_open', 'barrier_S0', 'barrier_open_can', 'pmsm_s1', 'pmsm_s6_8khz', 'ra_pkm_s1',
             'ra_pkm_s1_can', 'ra_pkm_s1_can_udp', 'visual_servo_s1', 'identification_locked', 'identification_pmsm')


def _file(values):
    """A node's parameter file as rclpy hands it to the node: name -> Parameter."""
    return {key: Parameter(key, value=value) for key, value in values.items()}


def _cases():
    for name in SCENARIOS:
        for node in load_scenario(name).nodes:
            yield name, node


@pytest.mark.parametrize('name, node', list(_cases()))
def test_a_complete_parameter_file_is_read_alone_with_descriptors_at_least_as_full(name, node):
    with cv.recorded_constraints() as from_scenario:
        scenario = load_scenario(name)
        parameters = scenario.ros_parameters()[node]
    complete = complete_parameters(node, _file(parameters))
    assert complete is not None, f'{name}: {node} did not take its parameter file'
    values, from_file = complete
    assert values == {key: value for key, value in parameters.items() if key != 'scenario'}
    for key, value in values.items():
        wanted = scenario_spec(key, value, checked_constraint(from_scenario, key, value))
        got = scenario_spec(key, value, checked_constraint(from_file, key, value))
        if wanted.choices:
            assert got.choices and set(wanted.choices) <= set(got.choices), key
        if wanted.min is not None or wanted.max is not None:
            assert (got.min, got.max, got.unit) == (wanted.min, wanted.max, wanted.unit), key


@pytest.mark.parametrize('name, node, change', [
    ('pmsm_s1', 'pmsm_hosm_controller', {'controller.tau': -1.0}),
    ('ra_pkm_s1', 'plant_simulator', {'plant.n_sub': 0}),
    ('barrier_open', 'plant_simulator', {'plant.mode': 'bogus'}),
    ('visual_servo_s1', 'feature_tracker', {'camera.focal_length': 0.0}),
    ('ra_pkm_s1_can', 'can_bridge', {'can.stamps': 'bus'}),
])
def test_a_file_with_a_refused_value_falls_back_to_the_scenario(name, node, change):
    parameters = dict(load_scenario(name).ros_parameters()[node], **change)
    assert complete_parameters(node, _file(parameters)) is None


def test_a_few_overrides_or_no_scenario_entry_fall_back_to_the_scenario():
    parameters = load_scenario('pmsm_s1').ros_parameters()['pmsm_hosm_controller']
    assert complete_parameters('pmsm_hosm_controller', _file({'controller.tau': 1e-3, 'scenario': 'pmsm_s1'})) is None
    assert complete_parameters('pmsm_hosm_controller',
                               _file({k: v for k, v in parameters.items() if k != 'scenario'})) is None
    assert complete_parameters('pmsm_hosm_controller', _file(parameters)) is not None


def test_every_ros_system_has_a_reader_for_each_of_its_nodes():
    for record in systems.SYSTEMS:
        if record.ros:
            configure = systems.configure(record.name)
            assert set(configure.NODE_READERS) == set(configure.NODES), record.name


def test_the_nodes_of_a_scenario_read_from_its_file_alone_are_the_loaded_scenarios():
    from robust_control_ros.resources import config_path
    from robust_control_ros.scenario import BATCH_ONLY, scenario_outline
    from robust_control_ros import config_values as values
    for path in sorted(config_path('scenarios').glob('*.yaml')):
        if values.read_yaml_file(path, 'scenario').get('system') in BATCH_ONLY:
            continue
        loaded = load_scenario(path)
        assert scenario_outline(path) == (loaded.system, loaded.nodes), path.stem
