"""`ros2 param describe` of a node's scenario parameters shows the range, unit and choices the scenario reader
checks (they used to say only "a finite number"), and a run-time change outside them is refused with them."""
import math

import pytest

from robust_control_ros.ros.scenario_params import declare_scenario_parameters

DOMAIN_ID = 71


@pytest.fixture
def node_for(ros_context):
    import rclpy
    nodes = []

    def make(node_name, scenario):
        node = rclpy.create_node(node_name, context=ros_context,
                                 cli_args=['--ros-args', '-p', f'scenario:={scenario}'])
        nodes.append(node)
        declare_scenario_parameters(node, node_name)
        return node

    yield make
    for node in nodes:
        node.destroy_node()


def _describe(node, name):
    return node.describe_parameter(name)


def test_a_barrier_gain_shows_its_range_and_unit(node_for):
    node = node_for('barrier_controller', 'barrier_open')
    desc = _describe(node, 'controller.k_p')
    assert desc.floating_point_range and desc.floating_point_range[0].from_value == 0.0
    assert math.isinf(desc.floating_point_range[0].to_value)
    assert 'V/rad' in desc.description and '>= 0 V/rad' in desc.additional_constraints, desc


def test_a_scheme_shows_its_choices(node_for):
    node = node_for('pmsm_hosm_controller', 'pmsm_s1')
    desc = _describe(node, 'controller.scheme')
    assert "one of 'A', 'B'" in desc.additional_constraints, desc.additional_constraints
    params = _describe(node, 'params.R')
    assert params.floating_point_range, 'the motor parameters carry the ranges of the parameter table'


def test_a_change_outside_the_range_is_refused_with_it(node_for):
    from rclpy.parameter import Parameter
    node = node_for('barrier_controller', 'barrier_open')
    result = node.set_parameters([Parameter('controller.k_p', value=-3.0)])[0]
    assert not result.successful and 'out of range' in result.reason and 'Min: 0.0' in result.reason, result.reason
    assert node.get_parameter('controller.k_p').value >= 0.0
