"""A run whose nodes refused a foreign publisher's messages fails its verdict, naming them."""
from robust_control_ros.records import foreign_publishers
from robust_control_ros.verdict import runner_verdict


def test_refusals_in_the_loop_statistics_are_found_per_node_and_stream():
    stats = {'plant_simulator: plant': {'commands.refused': 68.0, 'commands.refused_from': '/watcher: 68',
                                        'commands.publisher': '/pmsm/pmsm_hosm_controller'},
             'pmsm_hosm_controller: controller': {'joint_states.refused': 0.0}}
    assert foreign_publishers(stats) == {'plant_simulator: plant': {'commands': {'refused': 68,
                                                                                 'from': '/watcher: 68'}}}
    assert foreign_publishers({'x': {'commands.refused': 'n/a'}}) == {}


def test_a_run_with_refusals_fails_whatever_its_criteria_say():
    summary = {'passed': True, 'foreign_publishers': {'plant_simulator: plant': {'commands': {
        'refused': 68, 'from': '/watcher: 68'}}}}
    runner_verdict(summary, 4.0)
    assert summary['passed'] is False
    assert summary['verdict_reason'] == ('messages of foreign publishers refused: plant_simulator: plant commands: 68 '
                                         'from /watcher: 68')
    clean = runner_verdict({'passed': True}, 4.0)
    assert clean['passed'] is True and 'verdict_reason' not in clean
