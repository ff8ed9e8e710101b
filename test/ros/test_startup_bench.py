"""The start-up benchmark times every executable the package installs (robust_control_ros.ros.startup_bench)."""
import ast
from pathlib import Path

from robust_control_ros.ros.startup_bench import STARTUP_SCENARIOS, node_command
from robust_control_ros.scenario import load_scenario

SETUP = Path(__file__).resolve().parents[2] / 'setup.py'


def _node_executables():
    tree = ast.parse(SETUP.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', None) == 'NODE_EXECUTABLES' for t in node.targets):
            return set(ast.literal_eval(node.value))
    raise AssertionError('setup.py has no NODE_EXECUTABLES')


def test_every_installed_executable_is_timed():
    assert set(STARTUP_SCENARIOS) == _node_executables()


def test_each_startup_scenario_has_the_node():
    for executable, scenario in STARTUP_SCENARIOS.items():
        if scenario is None or executable == 'control_loop':
            continue
        assert executable in load_scenario(scenario).node_parameters(), (executable, scenario)


def test_the_measured_live_view_and_drives_keep_off_what_a_user_runs(tmp_path):
    live = node_command('live_view', 'startup_live_view', None, tmp_path)
    assert 'port:=0' in live
    drives = node_command('sim_drives', 'startup_sim_drives', 'ra_pkm_s1_can_udp', tmp_path)
    channel = next(a for a in drives if a.startswith('can.bus.channel:=')).split(':=')[1]
    assert channel.startswith('239.') and channel != '239.74.163.2'
