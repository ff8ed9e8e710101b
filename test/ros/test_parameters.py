"""Parameters with ranges: overrides checked at construction, run-time changes refused with a reason."""
import math
import time

import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.parameters import ParameterSet, ParameterSpec, declare_parameters

DOMAIN_ID = 62

SPECS = (
    ParameterSpec('gain', 1.0, 'feedback gain', unit='1/s', min=0.0, max=10.0),
    ParameterSpec('offset', 0.0, 'position offset', unit='m'),
    ParameterSpec('samples', 3, 'filter length', min=1, max=5),
    ParameterSpec('mode', 'pd', 'control law', choices=('pd', 'pid')),
    ParameterSpec('limits', [1.0, 2.0], 'actuator limits', unit='V', min=0.0),
    ParameterSpec('bus', 'can0', 'CAN interface', read_only=True),
)


@pytest.fixture
def ros(ros_context):
    import rclpy
    context = ros_context
    nodes = []

    def make_node(*overrides, name='param_test'):
        cli = ['--ros-args'] + [arg for o in overrides for arg in ('-p', o)] if overrides else None
        node = rclpy.create_node(name, context=context, cli_args=cli)
        nodes.append(node)
        return node

    yield make_node, context
    for node in nodes:
        node.destroy_node()


def _set(node, name, value):
    from rclpy.parameter import Parameter
    return node.set_parameters([Parameter(name, value=value)])[0]


def test_defaults_are_declared_with_range_unit_and_read_only_in_descriptor(ros):
    make_node, _ = ros
    node = make_node()
    values = declare_parameters(node, SPECS)
    assert values == {'gain': 1.0, 'offset': 0.0, 'samples': 3, 'mode': 'pd', 'limits': [1.0, 2.0],
                      'bus': 'can0'}
    gain = node.describe_parameter('gain')
    assert gain.floating_point_range[0].from_value == 0.0
    assert gain.floating_point_range[0].to_value == 10.0
    assert '1/s' in gain.description
    samples = node.describe_parameter('samples')
    assert (samples.integer_range[0].from_value, samples.integer_range[0].to_value) == (1, 5)
    assert node.describe_parameter('bus').read_only


def test_out_of_range_override_at_construction_names_parameter_and_range(ros):
    make_node, _ = ros
    with pytest.raises(ConfigError) as info:
        ParameterSet(make_node('gain:=20.0'), SPECS)
    assert info.value.field == 'gain'
    assert '[0, 10] 1/s' in str(info.value)
    assert '20' in str(info.value)


@pytest.mark.parametrize('override, field, words', [
    ('gain:=fast', 'gain', ['finite number', "'fast'"]),
    ('offset:=.nan', 'offset', ['finite', 'nan']),
    ('samples:=9', 'samples', ['integer in [1, 5]', '9']),
    ('samples:=2.5', 'samples', ['integer', '2.5']),
    ('mode:=bang_bang', 'mode', ["'pd', 'pid'", 'bang_bang']),
    ('limits:=[1.0,-2.0]', 'limits', ['>= 0 V', 'entry 1 = -2']),
])
def test_invalid_override_is_a_config_error(ros, override, field, words):
    make_node, _ = ros
    with pytest.raises(ConfigError) as info:
        ParameterSet(make_node(override), SPECS)
    assert info.value.field == field
    for word in words:
        assert word in str(info.value)


def test_integer_override_for_float_parameter_is_converted(ros):
    make_node, _ = ros
    params = ParameterSet(make_node('gain:=2', 'limits:=[3,4]'), SPECS)
    assert params['gain'] == 2.0 and isinstance(params['gain'], float)
    assert params['limits'] == [3.0, 4.0]


def test_runtime_out_of_range_is_refused_with_range_and_old_value_kept(ros):
    make_node, _ = ros
    node = make_node('gain:=4.0')
    params = ParameterSet(node, SPECS)
    result = _set(node, 'gain', 11.0)
    assert not result.successful
    assert 'gain' in result.reason and '10' in result.reason
    assert params['gain'] == 4.0
    assert node.get_parameter('gain').value == 4.0


@pytest.mark.parametrize('name, bad', [('gain', math.nan), ('offset', math.nan), ('offset', math.inf)])
def test_runtime_non_finite_is_refused(ros, name, bad):
    make_node, _ = ros
    node = make_node()
    params = ParameterSet(node, SPECS)
    old = params[name]
    result = _set(node, name, bad)
    assert not result.successful
    assert name in result.reason
    assert node.get_parameter(name).value == old and params[name] == old


@pytest.mark.parametrize('name, bad, word', [('mode', 'bang_bang', 'pid'),
                                             ('limits', [1.0, -1.0], 'entry 1'),
                                             ('samples', 0, '1'),
                                             ('bus', 'can1', 'read-only')])
def test_runtime_invalid_values_are_refused(ros, name, bad, word):
    make_node, _ = ros
    node = make_node()
    params = ParameterSet(node, SPECS)
    old = params[name]
    result = _set(node, name, bad)
    assert not result.successful
    assert word in result.reason
    assert params[name] == old


def test_accepted_change_updates_values_and_calls_listener_and_node_keeps_working(ros):
    make_node, _ = ros
    node = make_node()
    changes = []
    params = ParameterSet(node, SPECS, on_change=lambda name, value: changes.append((name, value)))
    assert changes == []                          # initial values are not changes
    assert not _set(node, 'gain', -1.0).successful
    assert _set(node, 'gain', 3).successful       # integer for a float parameter
    assert params['gain'] == 3.0 and isinstance(params['gain'], float)
    assert _set(node, 'mode', 'pid').successful
    assert changes == [('gain', 3.0), ('mode', 'pid')]
    assert params.values['mode'] == 'pid'


def test_runtime_change_through_parameter_service_is_refused_with_reason(ros):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    make_node, context = ros
    node = make_node(name='param_service_test')
    params = ParameterSet(node, SPECS)
    caller = make_node(name='param_caller')
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(caller)
    client = AsyncParameterClient(caller, 'param_service_test')
    end = time.monotonic() + 5.0
    while not client.services_are_ready() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    future = client.set_parameters([Parameter('gain', value=12.5), Parameter('offset', value=0.5)])
    executor.spin_until_future_complete(future, timeout_sec=5.0)
    executor.shutdown()
    results = future.result().results
    assert not results[0].successful and 'gain' in results[0].reason
    assert results[1].successful
    assert params['gain'] == 1.0 and params['offset'] == 0.5


@pytest.mark.parametrize('kwargs, word', [
    (dict(name='k', default=20.0, description='', min=0.0, max=10.0), 'default'),
    (dict(name='k', default=1.0, description='', min=5.0, max=1.0), 'min'),
    (dict(name='k', default=[], description=''), 'unsupported'),
    (dict(name='k', default=None, description=''), 'unsupported'),
])
def test_inconsistent_parameter_declaration_is_a_config_error(kwargs, word):
    with pytest.raises(ConfigError, match=word):
        ParameterSpec(**kwargs)


def test_duplicate_parameter_names_are_refused(ros):
    make_node, _ = ros
    with pytest.raises(ConfigError, match='twice'):
        ParameterSet(make_node(), [SPECS[0], SPECS[0]])
