"""Every node's scenario parameters carry the range, unit or choices their readers check, and the parameter layer
refuses a value outside a range in the reader's words.

:func:`declared_specs` builds, without DDS, the :class:`~robust_control_ros.ros.parameters.ParameterSpec` list that
:func:`~robust_control_ros.ros.scenario_params.declare_scenario_parameters` declares for a node: the scenario is
loaded and its node parameters made under :func:`~robust_control_ros.config_values.recorded_constraints`, and each
parameter gets the constraint its check recorded.  The refusal tests start real nodes in an rclpy context of this
host (domain :data:`DOMAIN_ID`).

``python test/test_parameter_descriptors.py [-v]`` prints, per node of every system's default scenarios, how many
declared parameters show a range or choices (``-v``: each parameter and what it accepts).
"""
import re
import sys

import pytest

from robust_control_ros import config_values as cv
from robust_control_ros import systems
from robust_control_ros.errors import ConfigError
from robust_control_ros.scenario import load_scenario

DOMAIN_ID = 87


def default_scenarios():
    """``(system, scenario)`` of every ROS system: the scenarios its nodes take their defaults from."""
    out = []
    for s in systems.SYSTEMS:
        if s.ros:
            names = s.node_defaults.values() or (systems.DEFAULT_SCENARIO,)
            out.extend((s.name, name) for name in dict.fromkeys(names))
    return out


def declared_specs(scenario_name):
    """``{node: [ParameterSpec, ...]}`` of a scenario's nodes, as ``declare_scenario_parameters`` declares them."""
    from robust_control_ros.ros.scenario_params import checked_constraint, scenario_spec
    with cv.recorded_constraints() as checked:
        scenario = load_scenario(scenario_name)
        parameters = scenario.node_parameters()
    return {node: [scenario_spec(key, value, checked_constraint(checked, key)) for key, value in values.items()]
            for node, values in parameters.items()}


def has_range(spec):
    """A bound ``ros2 param describe`` shows (min/max), or an open one the description states (``> 0``)."""
    return spec.min is not None or spec.max is not None or '; must be' in spec.description


def shows_something(spec):
    return has_range(spec) or spec.choices is not None


def table():
    """Rows ``(system, scenario, node, spec)`` over :func:`default_scenarios`."""
    return [(system, name, node, spec) for system, name in default_scenarios()
            for node, specs in declared_specs(name).items() for spec in specs]


def _print_table(verbose):
    groups, totals = {}, {}
    for system, name, node, spec in table():
        groups.setdefault((system, name, node), []).append(spec)
    for (system, name, node), specs in groups.items():
        shown = sum(map(shows_something, specs))
        scalars = [s for s in specs if s.kind in ('int', 'float')]
        units = sum(bool(s.unit) for s in specs)
        print(f'{system:13s} {name:22s} {node:24s} {shown:3d}/{len(specs):3d} with a range or choices; numeric scalars '
              f'{sum(map(has_range, scalars)):3d}/{len(scalars):3d} with a range; {units:3d} with a unit')
        total = totals.setdefault(system, [0, 0])
        total[0] += shown
        total[1] += len(specs)
        if verbose:
            for s in specs:
                print(f'    {"ok" if shows_something(s) else "--"} {s.name:42s} {s.kind:6s} {s.accepted()}'
                      f'{"  (" + s.description.split("; ", 1)[1] + ")" if "; " in s.description else ""}')
    for system, (shown, count) in totals.items():
        print(f'{system}: {shown}/{count} declared scenario parameters with a range or choices')


# -- what may stay without a range or choices -------------------------------------------------------------------

#: Numeric scalar parameters without a range: ``(system, node, parameter)``.  None left: every system's readers run
#: while its node parameters are made.
NO_RANGE = set()

#: String parameters that take free text (a path, a device name), not one of a fixed set: ``(system, node, parameter)``.
FREE_TEXT = {
    ('ra_pkm', 'can_bridge', 'can.config'),                # bus configuration file
    ('ra_pkm', 'sim_drives', 'can.config'),
    ('ra_pkm', 'can_bridge', 'can.bus.channel'),           # CAN channel (a device or an address)
    ('ra_pkm', 'sim_drives', 'can.bus.channel'),
    ('identification', 'parameter_estimator', 'estimator.config'),   # estimator configuration file
}

#: String parameters with a fixed set of values whose choices are not recorded: ``(system, node, parameter)``.
NO_CHOICES = {
    # scenario.py writes the CAN section's device placement and bus interface into the node parameters after its
    # checks (bridge | process | hardware; a python-can interface, empty: the bus file's)
    ('ra_pkm', 'can_bridge', 'can.devices'), ('ra_pkm', 'sim_drives', 'can.devices'),
    ('ra_pkm', 'can_bridge', 'can.bus.interface'), ('ra_pkm', 'sim_drives', 'can.bus.interface'),
}


def _specs_of(scenario_name):
    return [(node, spec) for node, specs in declared_specs(scenario_name).items() for spec in specs]


def _all_specs():
    return {(system, node, spec.name): spec for system, name in default_scenarios()
            for node, spec in _specs_of(name)}


@pytest.mark.parametrize('system, scenario', default_scenarios())
def test_every_numeric_scalar_has_a_range(system, scenario):
    missing = [f'{node}: {spec.name}' for node, spec in _specs_of(scenario)
               if spec.kind in ('int', 'float') and not has_range(spec) and (system, node, spec.name) not in NO_RANGE]
    assert not missing, f'{scenario}: numeric parameters without a range: {", ".join(missing)}'


@pytest.mark.parametrize('system, scenario', default_scenarios())
def test_every_string_with_fixed_values_has_its_choices(system, scenario):
    exceptions = FREE_TEXT | NO_CHOICES
    missing = [f'{node}: {spec.name}' for node, spec in _specs_of(scenario)
               if spec.kind == 'str' and spec.choices is None and (system, node, spec.name) not in exceptions]
    assert not missing, f'{scenario}: string parameters without choices: {", ".join(missing)}'


def test_an_exception_that_has_its_range_or_choices_leaves_the_lists():
    specs = _all_specs()
    assert any(key in specs for key in NO_RANGE | FREE_TEXT | NO_CHOICES), 'the lists name no declared parameter'
    stale = [key for key in NO_RANGE if key in specs and has_range(specs[key])]
    stale += [key for key in FREE_TEXT | NO_CHOICES if key in specs and specs[key].choices is not None]
    assert not stale, f'no longer exceptions: {stale}'


# -- the readers behind the identification and barrier descriptors ------------------------------------------------

def _spec(system, node, name):
    return _all_specs()[(system, node, name)]


def test_identification_descriptors_show_the_readers_ranges_units_and_choices():
    specs = _all_specs()
    noise = specs[('identification', 'plant_simulator', 'plant.noise.current')]
    assert (noise.min, noise.max, noise.unit) == (0.0, 100.0, 'A')
    assert specs[('identification', 'plant_simulator', 'plant.noise.speed')].unit == 'rad/s'
    assert specs[('identification', 'plant_simulator', 'plant.sample_time')].unit == 's'
    assert set(specs[('identification', 'plant_simulator', 'plant.setup')].choices) == {'locked', 'free'}
    assert set(specs[('identification', 'plant_simulator', 'plant.model')].choices) == {'dc_rig', 'pmsm'}
    assert set(specs[('identification', 'excitation_source', 'excitation.kind')].choices) == {
        'random_steps', 'staircase', 'd_injection'}
    pole_pairs = specs[('identification', 'parameter_estimator', 'estimator.pole_pairs')]
    assert (pole_pairs.min, pole_pairs.max) == (1, 50)


def test_the_injection_scenario_records_the_pmsm_plant_readers():
    from robust_control_ros.ros.scenario_params import checked_constraint
    with cv.recorded_constraints() as checked:
        parameters = load_scenario('identification_pmsm').node_parameters()
    assert parameters['plant_simulator']['plant.model'] == 'pmsm'
    tau = checked_constraint(checked, 'plant.tau')
    assert (tau['lo'], tau['hi'], tau['unit']) == (1e-5, 0.1, 's')
    assert checked_constraint(checked, 'excitation.kind')['choices'] == ('random_steps', 'staircase', 'd_injection')


@pytest.mark.parametrize('node, name, value, field', [
    ('plant_simulator', 'plant.noise.voltage', -0.1, 'plant.noise.voltage'),
    ('plant_simulator', 'plant.setup', 'spinning', 'plant.setup'),
    ('plant_simulator', 'plant.model', 'boat', 'plant.model'),
    ('excitation_source', 'excitation.kind', 'sine', 'excitation.kind'),
    ('parameter_estimator', 'estimator.pole_pairs', 0, 'estimator.pole_pairs'),
    ('parameter_estimator', 'estimator.plant_model', 'dc_x', 'estimator.plant_model'),
])
def test_identification_node_values_are_refused_in_one_line_naming_the_parameter(node, name, value, field):
    from robust_control_ros.identification import configure
    parameters = load_scenario('identification_locked').node_parameters()
    parameters[node] = dict(parameters[node], **{name: value})
    everything = {n: {section: cv.unflatten(flat, section) for section in {k.split('.', 1)[0] for k in flat}}
                  for n, flat in parameters.items()}
    with pytest.raises(ConfigError) as info:
        configure.check_node_sections(everything)
    assert info.value.field == field and '\n' not in str(info.value)


@pytest.mark.parametrize('key, value', [('following_error_time', 20.0), ('following_error_time', -0.1),
                                        ('following_error_window', -1.0), ('following_error_window', 2e4)])
def test_barrier_following_error_settings_are_checked(key, value):
    with pytest.raises(ConfigError) as info:
        load_scenario('barrier_open', overrides={'controller': {key: value}})
    assert info.value.field.endswith(f'controller.{key}')


def test_barrier_following_error_defaults_get_the_supervisors_ranges():
    window = _spec('barrier', 'barrier_controller', 'controller.following_error_window')
    time_s = _spec('barrier', 'barrier_controller', 'controller.following_error_time')
    assert (window.min, window.max, window.unit) == (0.0, 1e4, 'rad')
    assert (time_s.min, time_s.max, time_s.unit) == (0.0, 10.0, 's')
    from robust_control_ros.barrier.configure import FOLLOWING_ERROR_DEFAULTS
    values = load_scenario('barrier_open').node_parameters()['barrier_controller']
    assert values['controller.following_error_window'] == FOLLOWING_ERROR_DEFAULTS['following_error_window']


# -- a value outside a range is refused at the parameter layer, in the reader's words ---------------------------

_NUMBER = r'([-+]?(?:[0-9.]+(?:e[-+]?[0-9]+)?|inf))'
_UNIT = r'(?: ([^,]+))?, got'


def _span(text):
    """``(lo, hi, unit)`` of a message's range, ``[lo, hi] unit`` or ``>= lo unit`` / ``<= hi unit``."""
    closed = re.search(rf'\[{_NUMBER}, {_NUMBER}\]{_UNIT}', text)
    if closed:
        return float(closed.group(1)), float(closed.group(2)), closed.group(3) or ''
    half = re.search(rf'(>=|<=) {_NUMBER}{_UNIT}', text)
    assert half, f'no range in {text!r}'
    bound = float(half.group(2))
    return ((bound, float('inf')) if half.group(1) == '>=' else (-float('inf'), bound)) + (half.group(3) or '',)


def _reader_refusal(system, scenario, node, name, value):
    """The ConfigError of the reader that checks parameter ``name`` of ``node`` when it holds ``value``."""
    if system == 'barrier':
        section, key = name.split('.', 1)
        with pytest.raises(ConfigError) as caught:
            load_scenario(scenario, overrides={section: {key: value}})
        return caught.value
    import importlib
    configure = importlib.import_module(f'robust_control_ros.{system}.configure')
    values = dict(load_scenario(scenario).node_parameters()[node], **{name: value})
    section = name.split('.', 1)[0]
    with pytest.raises(ConfigError) as caught:
        getattr(configure, f'resolve_{section}')(cv.unflatten(values, section))
    return caught.value


#: One parameter per system, with a value beyond its range: (system, scenario, node, parameter, value).
OUT_OF_RANGE = (
    ('barrier', 'barrier_open', 'barrier_controller', 'controller.k_p', -3.0),
    ('pmsm', 'pmsm_s1', 'pmsm_hosm_controller', 'controller.following_error_time', 20.0),
    ('ra_pkm', 'ra_pkm_s1', 'ra_pkm_controller', 'watchdog.following_error_window', 2.0),
    ('visual_servo', 'visual_servo_s1', 'visual_servo_controller', 'controller.a4', 500.0),
    ('identification', 'identification_locked', 'parameter_estimator', 'estimator.publish_period', 20.0),
)


@pytest.mark.parametrize('system, scenario, node, name, value', OUT_OF_RANGE, ids=[row[0] for row in OUT_OF_RANGE])
def test_a_value_outside_the_range_is_refused_in_the_readers_words(ros_context, system, scenario, node, name, value):
    import rclpy
    from robust_control_ros.ros.scenario_params import declare_scenario_parameters
    reader = _reader_refusal(system, scenario, node, name, value)
    created = rclpy.create_node(node, context=ros_context,
                                cli_args=['--ros-args', '-p', f'scenario:={scenario}', '-p', f'{name}:={value}'])
    try:
        with pytest.raises(ConfigError) as caught:
            declare_scenario_parameters(created, node)
    finally:
        created.destroy_node()
    refused = caught.value
    assert refused.field == name and reader.field.endswith(name), (refused, reader)
    assert _span(refused.reason) == _span(reader.reason), (refused.reason, reader.reason)
    assert f'got {value:g}' in refused.reason and f'got {value:g}' in reader.reason


if __name__ == '__main__':
    _print_table('-v' in sys.argv)
