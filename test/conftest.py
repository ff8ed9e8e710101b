"""Shared fixtures: an rclpy context on a test domain, DDS confined to this host."""
import pytest


@pytest.fixture
def ros_context(monkeypatch, request):
    """An initialised rclpy context on the test module's ``DOMAIN_ID``, localhost discovery only.

    Without a module ``DOMAIN_ID`` the ``ROS_DOMAIN_ID`` already set by another fixture is used.
    The environment is set too, so node processes the test starts inherit the same confinement.
    """
    import os

    import rclpy
    domain_id = int(getattr(request.module, 'DOMAIN_ID', None) or os.environ['ROS_DOMAIN_ID'])
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    yield context
    rclpy.try_shutdown(context=context)
