"""``robust-control run --out DIR``: a run replaces what an earlier run wrote there, and nothing else.

Everything here runs in this process on fake outputs: no node is started and nothing goes over DDS (the
design step that follows the output check is replaced by one that fails the test, should a run get that far).
"""
import json
import os
import signal
from types import SimpleNamespace

import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.ros import bringup


class _RunStarted(Exception):
    """A run got past its output check."""


@pytest.fixture(autouse=True)
def no_run(monkeypatch):
    def started(*args, **kwargs):
        raise _RunStarted()
    monkeypatch.setattr(bringup, 'with_fresh_design', started)


def _tree(root):
    """Every file under ``root`` (relative, sorted), with its text."""
    found = {}
    for folder, _, names in os.walk(root):
        for name in names:
            path = os.path.join(folder, name)
            with open(path, 'rb') as stream:
                found[os.path.relpath(path, root)] = stream.read()
    return dict(sorted(found.items()))


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _fake_outputs(out_dir, tag='first', plots=('angle.png', 'speed.png')):
    """What a run writes: bag, logs, params, design, summary and plots."""
    _write(out_dir / 'bag' / 'bag_0.mcap', f'{tag} mcap')
    _write(out_dir / 'bag' / 'metadata.yaml', f'{tag} metadata')
    _write(out_dir / 'logs' / 'plant_simulator.log', f'{tag} log')
    _write(out_dir / 'params' / 'plant_simulator.yaml', f'{tag} params')
    _write(out_dir / 'design' / 'design.json', f'{tag} design')
    _write(out_dir / 'summary.json', json.dumps({'run': tag}))
    for name in plots:
        _write(out_dir / name, f'{tag} {name}')


def _fake_run(out_dir, tag='first', **kwargs):
    """A run as the runner does it: check and clear the directory, write the outputs, list them."""
    out_dir = bringup.prepare_output(out_dir)
    _fake_outputs(out_dir, tag, **kwargs)
    bringup.write_output_manifest(out_dir, bringup.RUN_OUTPUTS)
    return out_dir


def test_a_second_run_replaces_the_first_runs_outputs_and_keeps_the_users_files(tmp_path):
    out = tmp_path / 'out'
    _write(out / 'thesis_notes.txt', 'mine')
    _fake_run(out, 'first', plots=('angle.png', 'speed.png'))
    assert (out / bringup.OUTPUT_MANIFEST).is_file()
    manifest = json.loads((out / bringup.OUTPUT_MANIFEST).read_text())
    assert manifest['tool'] == bringup.OUTPUT_TOOL
    assert 'logs/plant_simulator.log' in manifest['files'] and 'bag' in manifest['directories']
    assert 'thesis_notes.txt' not in manifest['files']

    bringup.prepare_output(out)
    assert _tree(out) == {'thesis_notes.txt': b'mine'}, 'every output of the first run goes, nothing else'
    _fake_outputs(out, 'second', plots=('angle.png',))
    bringup.write_output_manifest(out, bringup.RUN_OUTPUTS)
    bringup.prepare_output(out)
    assert _tree(out) == {'thesis_notes.txt': b'mine'}


def test_user_files_inside_the_outputs_names_are_kept_and_the_run_refused(tmp_path):
    """``logs/thesis_notes.txt`` and ``design/my_cad.step`` of the user's own: refused, nothing removed."""
    out = tmp_path / 'out'
    _write(out / 'logs' / 'thesis_notes.txt', 'notes')
    _write(out / 'design' / 'my_cad.step', 'cad')
    before = _tree(out)
    with pytest.raises(ConfigError) as info:
        bringup.prepare_output(out)
    assert info.value.field == '--out'
    assert str(out / 'design') in str(info.value) and '\n' not in str(info.value)
    assert _tree(out) == before


def test_a_file_the_user_added_to_an_earlier_runs_outputs_keeps_them_all(tmp_path):
    out = _fake_run(tmp_path / 'out')
    _write(out / 'logs' / 'thesis_notes.txt', 'notes')
    before = _tree(out)
    with pytest.raises(ConfigError) as info:
        bringup.prepare_output(out)
    assert str(out / 'logs' / 'thesis_notes.txt') in str(info.value)
    assert _tree(out) == before, 'nothing is removed, not even the outputs the manifest lists'


def test_an_output_changed_since_the_run_is_refused(tmp_path):
    out = _fake_run(tmp_path / 'out')
    (out / 'summary.json').write_text('{"edited": "by hand, and longer than before"}')
    before = _tree(out)
    with pytest.raises(ConfigError) as info:
        bringup.prepare_output(out)
    assert str(out / 'summary.json') in str(info.value) and 'changed' in str(info.value)
    assert _tree(out) == before


def test_a_summary_no_manifest_lists_is_refused_naming_it(tmp_path):
    out = tmp_path / 'out'
    _write(out / 'summary.json', '{"mine": true}')
    with pytest.raises(ConfigError) as info:
        bringup.prepare_output(out)
    assert str(out / 'summary.json') in str(info.value)
    assert (out / 'summary.json').read_text() == '{"mine": true}'


def test_a_manifest_of_another_tool_or_naming_paths_outside_lists_nothing(tmp_path):
    out = _fake_run(tmp_path / 'out')
    manifest = json.loads((out / bringup.OUTPUT_MANIFEST).read_text())
    (out / bringup.OUTPUT_MANIFEST).write_text(json.dumps(dict(manifest, tool='something else')))
    with pytest.raises(ConfigError):
        bringup.prepare_output(out)
    outside = _write(tmp_path / 'elsewhere.txt', 'keep')
    manifest['files']['../elsewhere.txt'] = [outside.stat().st_size, outside.stat().st_mtime_ns]
    (out / bringup.OUTPUT_MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(ConfigError):
        bringup.prepare_output(out)
    assert outside.read_text() == 'keep' and (out / 'summary.json').is_file()


def test_out_at_a_home_directory_with_its_own_logs_is_refused(tmp_path):
    home = tmp_path / 'home'
    _write(home / '.bashrc', 'export PATH')
    _write(home / 'logs' / 'syslog.1', 'old log')
    _write(home / 'Documents' / 'thesis.tex', 'text')
    before = _tree(home)
    with pytest.raises(ConfigError) as info:
        bringup.prepare_output(home)
    assert str(home / 'logs') in str(info.value)
    assert _tree(home) == before and not (home / bringup.OUTPUT_MANIFEST).exists()


def test_out_that_is_a_file_is_refused(tmp_path):
    path = _write(tmp_path / 'out', 'a file')
    with pytest.raises(ConfigError, match='not a directory'):
        bringup.prepare_output(path)


def test_run_refuses_a_foreign_summary_with_exit_2_and_one_line(tmp_path, monkeypatch, capsys):
    from robust_control_ros import cli
    monkeypatch.setattr(signal, 'signal', lambda *args: None)   # keep pytest's own handlers
    out = tmp_path / 'out'
    _write(out / 'summary.json', '{"mine": true}')
    status = cli.main(['run', 'barrier_open', '--out', str(out), '--quiet'])
    err = capsys.readouterr().err
    assert status == cli.EXIT_CONFIG_ERROR == 2
    assert len(err.splitlines()) == 1 and str(out / 'summary.json') in err and 'Traceback' not in err
    assert _tree(out) == {'summary.json': b'{"mine": true}'}


def _scenario(cases=('only',)):
    """What the runner reads of a scenario here (the run itself is replaced)."""
    scenario = SimpleNamespace(name='fake', path='fake.yaml', system='barrier', cases=tuple(cases))
    scenario.with_case = lambda name: SimpleNamespace(**vars(scenario), case=name)
    return scenario


@pytest.fixture
def fake_runner(monkeypatch):
    """``bringup._run_prepared`` writes fake outputs (and raises ``outcome`` when it is an exception)."""
    def install(outcome=None):
        def run(scenario, out_dir, **kwargs):
            _fake_outputs(out_dir, getattr(scenario, 'case', 'first'), plots=('angle.png',))
            if isinstance(outcome, Exception):
                raise outcome
            return {'bag': str(out_dir / 'bag'), 'passed': True, 'interrupted': False}
        monkeypatch.setattr(bringup, '_run_prepared', run, raising=False)
    return install


def test_a_failed_run_lists_its_outputs_too(tmp_path, fake_runner):
    fake_runner(bringup.RunError('node barrier_controller exited with status 1'))
    out = tmp_path / 'out'
    with pytest.raises(bringup.RunError):
        bringup.run_scenario(_scenario(), out)
    assert 'summary.json' in json.loads((out / bringup.OUTPUT_MANIFEST).read_text())['files']
    bringup.prepare_output(out)
    assert _tree(out) == {}


def test_a_run_of_several_cases_replaces_its_case_directories(tmp_path, fake_runner):
    fake_runner()
    out = tmp_path / 'out'
    _write(out / 'notes.txt', 'mine')
    bringup.run_cases(_scenario(('+', '-')), out, progress=False)
    assert (out / 'p' / 'summary.json').is_file() and (out / 'm' / bringup.OUTPUT_MANIFEST).is_file()
    assert (out / 'summary.json').is_file()
    bringup.run_cases(_scenario(('+', '-')), out, progress=False)     # the second run finds only its own
    bringup.prepare_output(out)
    assert _tree(out) == {'notes.txt': b'mine'}


def test_a_run_of_several_cases_checks_every_case_directory_before_the_first_case(tmp_path, fake_runner):
    fake_runner()
    out = tmp_path / 'out'
    _write(out / 'm' / 'logs' / 'thesis_notes.txt', 'notes')
    with pytest.raises(ConfigError) as info:
        bringup.run_cases(_scenario(('+', '-')), out, progress=False)
    assert str(out / 'm' / 'logs') in str(info.value)
    assert _tree(out) == {os.path.join('m', 'logs', 'thesis_notes.txt'): b'notes'}, 'no case ran'
