"""Which scenarios run in a composed loop: the barrier, PMSM, RA-PKM and visual servo (also over CAN where they
have a ``can:`` section) and the identification experiments (rig or PMSM, excitation source, estimator); a
batch-only scenario is refused with the field named, before anything starts."""
import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.scenario import load_scenario


@pytest.mark.parametrize('name', ['barrier_S0', 'barrier_open_can', 'pmsm_s1', 'ra_pkm_s1', 'ra_pkm_s1_can',
                                  'visual_servo_s1', 'visual_servo_s3', 'identification_locked',
                                  'identification_staircase', 'identification_pmsm'])
def test_these_scenarios_run_composed(name):
    scenario = load_scenario(name).with_execution('composed')
    assert scenario.execution == 'composed'
    assert scenario.with_execution('separate').execution == 'separate'


def test_a_batch_only_scenario_is_refused_in_a_composed_loop():
    with pytest.raises(ConfigError) as info:
        load_scenario('estimation_s1').with_execution('composed')
    assert info.value.field == 'system' and 'batch' in str(info.value)


def test_an_unknown_execution_mode_is_refused():
    with pytest.raises(ConfigError) as info:
        load_scenario('pmsm_s1').with_execution('threaded')
    assert info.value.field == 'execution'
