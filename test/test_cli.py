"""The robust-control command: clear errors for bad scenarios, listing, exit codes, no tracebacks."""
import json
import signal
import subprocess
import sys

import pytest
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


@pytest.mark.slow
def test_bench_runs_only_the_groups_asked_for_and_refuses_an_unknown_one():
    result = _cli('bench', '--only', 'batch', '--only', 'nosuch')
    assert result.returncode == 2 and "'nosuch'" in result.stderr and 'composed' in result.stderr
    assert 'Traceback' not in result.stderr and '[bench]' not in result.stderr, 'nothing runs before the check'
    result = _cli('bench', '--only', 'batch', '--json', timeout=120)
    assert result.returncode == 0, result.stderr
    results = json.loads(result.stdout)
    assert set(results) == {'machine', 'batch'} and results['batch']['realtime_factor'] > 1.0


@pytest.mark.slow
def test_scenarios_lists_the_demo():
    result = _cli('scenarios')
    assert result.returncode == 0
    assert 'barrier_open' in result.stdout and 'barrier' in result.stdout


@pytest.mark.slow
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


# ------------------------------------------------------------------ exit codes of run (runner replaced)
def _criterion(name, passed):
    return {'criterion': name, 'value': 1.0, 'passed': passed}


def _summary(passed, **extra):
    return dict({'scenario': 'barrier_open', 'bag': 'bag', 'interrupted': False, 'metrics': {'t99': 2.2},
                 'criteria': [_criterion('opening completed', True), _criterion('max period-mean current', passed)],
                 'passed': passed}, **extra)


@pytest.fixture
def run_with(monkeypatch, capsys, tmp_path):
    """``run_with(outcome)``: ``robust-control run barrier_open`` in this process with the runner returning (or
    raising) ``outcome``; returns the exit status, stdout and stderr."""
    from robust_control_ros import cli
    from robust_control_ros.ros import bringup
    monkeypatch.setattr(signal, 'signal', lambda *args: None)   # keep pytest's own handlers

    def run(outcome):
        def run_cases(scenario, out_dir, **kwargs):
            if isinstance(outcome, Exception):
                raise outcome
            return outcome
        monkeypatch.setattr(bringup, 'run_cases', run_cases)
        status = cli.main(['run', 'barrier_open', '--out', str(tmp_path / 'out'), '--quiet'])
        out, err = capsys.readouterr()
        return status, out, err
    return run


def test_a_run_whose_verdict_fails_exits_3_after_printing_its_verdict(run_with):
    """Exit 3 for a failed verdict; an interrupted run (130) and a failed one (1) keep their own codes, though
    their verdict fails too."""
    from robust_control_ros.cli import EXIT_VERDICT_FAILED
    status, out, _ = run_with(_summary(False))
    assert status == EXIT_VERDICT_FAILED == 3
    assert 'max period-mean current' in out and 'FAIL' in out and out.rstrip().endswith('scenario: FAIL')
    assert run_with(_summary(False, interrupted=True, verdict_reason='interrupted after 1.00 s'))[0] == 130
    assert run_with(_summary(False, error='no opening was recorded'))[0] == 1


def test_a_run_whose_verdict_passes_exits_0_after_printing_its_verdict(run_with):
    status, out, _ = run_with(_summary(True))
    assert status == 0 and out.rstrip().endswith('scenario: PASS')


def test_a_run_that_could_not_be_carried_out_exits_1_with_one_line_pointing_at_its_summary(run_with, tmp_path):
    from robust_control_ros.ros.bringup import RunError
    error = RunError('node barrier_controller exited with status -9:\n[INFO] ready\n[INFO] opening')
    error.summary = _summary(False, error=str(error))
    status, _, err = run_with(error)
    assert status == 1
    assert err.splitlines() == [f'robust-control run: node barrier_controller exited with status -9; details in '
                                f'{tmp_path / "out" / "summary.json"} and {tmp_path / "out" / "logs"}']


def test_run_help_lists_the_exit_codes():
    result = _cli('run', '--help')
    assert result.returncode == 0
    codes = {line.split()[0] for line in result.stdout.split('exit status:')[1].splitlines() if line[:3].strip()}
    assert codes == {'0', '1', '2', '3', '130'}


# ------------------------------------------------------------------ files that are not what the command reads
def _not_yaml_mappings():
    """Scenario-file contents that are not a YAML mapping: binary data, a PNG, nothing, a list, a scalar."""
    import random
    png = (b'\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x00\x00\x00\x00:~\x9bU'
           b'\x00\x00\x00\nIDATx\x9cc`\x00\x00\x00\x02\x00\x01H\xaf\xa4q\x00\x00\x00\x00IEND\xaeB`\x82')
    return {'random_bytes': random.Random(14).randbytes(4096), 'png': png, 'nul_bytes': bytes(4096), 'empty': b'',
            'list': b'- name: barrier_open\n- system: barrier\n', 'scalar': b'barrier_open\n'}


@pytest.mark.parametrize('kind', sorted(_not_yaml_mappings()))
def test_run_of_a_file_that_is_not_a_yaml_mapping_exits_2_with_one_line_naming_it(kind, tmp_path):
    path = tmp_path / f'{kind}.yaml'
    path.write_bytes(_not_yaml_mappings()[kind])
    result = _cli('run', str(path), '--out', str(tmp_path / 'out'))
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.splitlines()) == 1 and str(path.resolve()) in result.stderr
    assert 'Traceback' not in result.stderr
    assert not (tmp_path / 'out').exists()


def test_design_with_a_binary_parameter_file_exits_2_naming_it(tmp_path):
    path = tmp_path / 'params.yaml'
    path.write_bytes(_not_yaml_mappings()['png'])
    result = _cli('design', 'barrier', '--params', str(path), '--out', str(tmp_path / 'out'))
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.splitlines()) == 1 and str(path) in result.stderr and 'Traceback' not in result.stderr
    assert not (tmp_path / 'out').exists()


@pytest.mark.slow
def test_sweep_with_a_missing_design_directory_names_it_and_the_command_that_makes_it(tmp_path):
    missing = tmp_path / 'designs' / 'mine'
    result = _cli('sweep', 'barrier', '--n', '1', '--design', str(missing), '--out', str(tmp_path / 'out'))
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == [
        f'robust-control: configuration error: --design: no design directory {missing} (make one there with '
        f'`robust-control design barrier --out {missing}`)']
    assert not (tmp_path / 'out').exists()


# ------------------------------------------------------------------ run --keystore
def test_run_with_a_keystore_is_refused_where_fast_dds_has_no_security(tmp_path):
    """The pinned Fast DDS wheel has no DDS Security: every enrolled node would fail at start, so the run is
    refused first, in one line, and nothing is written (neither the keystore nor the output)."""
    from robust_control_ros.security.fastdds import fastdds_security
    if fastdds_security().available:
        pytest.skip('this Fast DDS has DDS Security: the run would start enrolled')
    result = _cli('run', 'barrier_open', '--keystore', str(tmp_path / 'keys'), '--out', str(tmp_path / 'out'))
    assert result.returncode == 2 and 'Traceback' not in result.stderr
    assert result.stderr.startswith('robust-control: configuration error: --keystore:') and 'DDS Security' in result.stderr
    assert not (tmp_path / 'keys').exists() and not (tmp_path / 'out').exists()


def test_run_with_a_keystore_enrols_every_process_of_the_run(monkeypatch, capsys, tmp_path):
    """Where Fast DDS has security (simulated here): the keystore and one enclave per process are created, and
    the runner gets the standard variables and each process's --enclave."""
    from types import SimpleNamespace

    from robust_control_ros import cli
    from robust_control_ros.ros import bringup
    from robust_control_ros.security import launch
    monkeypatch.setattr(signal, 'signal', lambda *args: None)
    monkeypatch.setattr(launch, 'fastdds_security', lambda: SimpleNamespace(available=True, reason=''))
    monkeypatch.setenv('ROS_DOMAIN_ID', '42')
    seen = {}

    def run_cases(scenario, out_dir, **kwargs):
        seen.update(kwargs)
        return _summary(True)
    monkeypatch.setattr(bringup, 'run_cases', run_cases)
    keys = tmp_path / 'keys'
    assert cli.main(['run', 'barrier_open', '--keystore', str(keys), '--out', str(tmp_path / 'out'), '--quiet']) == 0
    security = seen['security']
    assert security.env == {'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce',
                            'ROS_SECURITY_KEYSTORE': str(keys.resolve())}
    for node in ('plant_simulator', 'barrier_controller', 'scenario_runner'):
        assert security.arguments[node] == ('--ros-args', '--enclave', f'/barrier/{node}')
        assert (keys / 'enclaves' / 'barrier' / node / 'permissions.p7s').is_file()


def test_a_node_process_carries_its_enclave_arguments(tmp_path):
    from robust_control_ros.ros.bringup import NodeProcess, node_command
    command = node_command('no_such_node', '/barrier', tmp_path / 'p.yaml',
                           extra_args=('--ros-args', '--enclave', '/barrier/probe'))
    process = NodeProcess('probe', command, tmp_path, env=None)
    process.stop()
    assert process.process.args[-3:] == ['--ros-args', '--enclave', '/barrier/probe']


def test_run_with_live_on_a_port_in_use_is_refused_before_anything_starts(tmp_path):
    import socket
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = _cli('run', 'barrier_open', '--live', str(port), '--out', str(tmp_path / 'out'))
    assert result.returncode == 2 and 'Traceback' not in result.stderr
    assert result.stderr.strip() == (f'robust-control: configuration error: --live: 127.0.0.1:{port} is in use '
                                     f'(another live view?); give another port, e.g. --live {port + 1}')
    assert not (tmp_path / 'out').exists()
