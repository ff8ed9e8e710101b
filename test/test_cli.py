"""The robust-control command: clear errors for bad scenarios, listing, no tracebacks."""
import subprocess
import sys

import yaml

from robust_control_ros.resources import config_path


def _cli(*args, timeout=60):
    return subprocess.run([sys.executable, '-m', 'robust_control_ros.cli', *args], capture_output=True,
                          text=True, timeout=timeout)


def test_malformed_scenario_file_gives_exit_2_and_names_the_field(tmp_path):
    raw = yaml.safe_load(config_path('scenarios', 'barrier_open.yaml').read_text())
    raw['controller']['k_d'] = 'fast'
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(raw))
    result = _cli('run', str(path), '--out', str(tmp_path / 'out'))
    assert result.returncode == 2
    assert 'controller.k_d' in result.stderr
    assert 'Traceback' not in result.stderr
    assert not (tmp_path / 'out').exists(), 'nothing may start for an invalid scenario'


def test_unparsable_yaml_gives_exit_2(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('name: broken\nplant: {mode: switched\n')
    result = _cli('run', str(path))
    assert result.returncode == 2 and 'not valid YAML' in result.stderr
    assert 'Traceback' not in result.stderr


def test_unknown_scenario_name_lists_the_known_ones():
    result = _cli('run', 'no_such_scenario')
    assert result.returncode == 2 and 'barrier_open' in result.stderr


def test_scenarios_lists_the_demo():
    result = _cli('scenarios')
    assert result.returncode == 0
    assert 'barrier_open' in result.stdout and 'barrier' in result.stdout


def test_batch_only_unit_scenarios_are_listed_and_run_says_how_to_run_them(tmp_path):
    """S7 and S8 (the PMSM differentiator and nested laws alone) live with the other scenarios, marked batch;
    ``run`` refuses them with the command that runs them, and starts nothing."""
    listing = _cli('scenarios').stdout.splitlines()
    for name in ('pmsm_s7', 'pmsm_s8'):
        line = next(row for row in listing if row.startswith(name + ' '))
        assert 'pmsm_unit' in line and line.endswith('(batch)') and 'INVALID' not in line
    result = _cli('run', 'pmsm_s7', '--out', str(tmp_path / 'out'))
    assert result.returncode == 2 and 'Traceback' not in result.stderr
    assert 'python -m robust_control_ros.pmsm.unit_scenarios' in result.stderr
    assert not (tmp_path / 'out').exists()
