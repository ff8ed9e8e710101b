"""Which scenarios run in a composed loop: the barrier, PMSM, RA-PKM and visual servo (also over CAN where they
have a ``can:`` section); the identification rig is refused with the field named, before anything starts."""
import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.scenario import load_scenario


@pytest.mark.parametrize('name', ['barrier_S0', 'barrier_open_can', 'pmsm_s1', 'ra_pkm_s1', 'ra_pkm_s1_can',
                                  'visual_servo_s1', 'visual_servo_s3'])
def test_these_scenarios_run_composed(name):
    scenario = load_scenario(name).with_execution('composed')
    assert scenario.execution == 'composed'
    assert scenario.with_execution('separate').execution == 'separate'


def test_the_identification_rig_is_refused_in_a_composed_loop():
    with pytest.raises(ConfigError) as info:
        load_scenario('identification_locked').with_execution('composed')
    assert info.value.field == 'execution' and 'separate' in str(info.value)


def test_an_unknown_execution_mode_is_refused():
    with pytest.raises(ConfigError) as info:
        load_scenario('pmsm_s1').with_execution('threaded')
    assert info.value.field == 'execution'
