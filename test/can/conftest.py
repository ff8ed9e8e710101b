"""The ``channel`` fixture of the CAN tests (helpers: can_rig.py)."""
import pytest

from can_rig import fresh_channel


@pytest.fixture
def channel(request):
    """A fresh virtual channel for this test."""
    return fresh_channel(request.node.name)
