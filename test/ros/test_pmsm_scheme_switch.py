"""Switching the PMSM controller's scheme while idle: scheme and gain preset change together in one atomic call
(one `ros2 param set` of the scheme alone is refused, with the reason, because the preset belongs to the other
scheme)."""
import pytest

DOMAIN_ID = 83


@pytest.fixture
def controller(monkeypatch):
    import rclpy
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(DOMAIN_ID))
    rclpy.init(args=['test', '--ros-args', '-p', 'scenario:=pmsm_s1'], domain_id=DOMAIN_ID)
    from robust_control_ros.nodes.pmsm_hosm_controller import PmsmHosmController
    node = PmsmHosmController()
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def test_the_scheme_alone_is_refused_with_the_reason(controller):
    from rclpy.parameter import Parameter
    result = controller.set_parameters([Parameter('controller.scheme', value='B')])[0]
    assert not result.successful and 'scheme_a_1khz' in result.reason, result.reason
    assert controller.get_parameter('controller.scheme').value == 'A'


def test_scheme_and_preset_change_together_in_one_atomic_call(controller):
    from rclpy.parameter import Parameter
    result = controller.set_parameters_atomically([Parameter('controller.scheme', value='B'),
                                                   Parameter('controller.gains', value='scheme_b_recommended')])
    assert result.successful, result.reason
    assert controller.get_parameter('controller.scheme').value == 'B'
    assert controller.get_parameter('controller.gains').value == 'scheme_b_recommended'
    assert controller.core.config['scheme'] == 'B', controller.core.config     # the law itself was rebuilt
    assert len(controller.core.wanted_joints) == 1        # scheme B with the observer needs the angle only
