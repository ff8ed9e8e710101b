"""The package builds with colcon as an ament_python package and installs every node executable; the README's
colcon lines run as written (extracted from the README, so the two cannot drift apart)."""
import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
COLCON = Path(sys.executable).with_name('colcon')


def _node_executables():
    """Executable names declared in setup.py (NODE_EXECUTABLES and the console scripts)."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'NODE_EXECUTABLES':
            return sorted(ast.literal_eval(node.value))
    raise AssertionError('setup.py has no NODE_EXECUTABLES')


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    if not COLCON.exists():
        pytest.fail(f'colcon is not installed next to {sys.executable}; run make test')
    ws = tmp_path_factory.mktemp('ws')
    src = ws / 'src' / 'robust_control_ros'
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns('.venv', '.git', 'build', 'install', 'log',
                                                             'results', '__pycache__', '*.egg-info'))
    return ws


def test_colcon_identifies_ament_python(workspace):
    out = subprocess.run([str(COLCON), 'list', '-t'], cwd=workspace, capture_output=True, text=True, check=True)
    assert '(ros.ament_python)' in out.stdout, out.stdout + out.stderr
    assert out.stdout.split()[0] == 'robust_control_ros'


def readme_colcon_lines():
    """The README's colcon command lines ("With a full ROS 2 install"), exactly as written there."""
    text = (REPO / 'README.md').read_text()
    section = text.split('## With a full ROS 2 install (colcon)', 1)[1]
    block = section.split('```sh', 1)[1].split('```', 1)[0]
    return [line.split('  #', 1)[0].strip() for line in block.splitlines() if line.startswith('colcon ')]


@pytest.fixture(scope='module')
def built(workspace):
    """Run the README's colcon lines literally (bash, in the workspace) and report the environment they leave."""
    lines = readme_colcon_lines()
    assert lines, 'the README has no colcon line in its "With a full ROS 2 install" section'
    script = ' && '.join(lines) + ' && env'
    path = f'{COLCON.parent}:{os.environ.get("PATH", "/usr/bin:/bin")}'
    build = subprocess.run(['bash', '-c', script], cwd=workspace, capture_output=True, text=True, timeout=600,
                           env=dict(os.environ, PATH=path))
    assert build.returncode == 0, f'{script}\n' + build.stdout[-3000:] + build.stderr[-3000:]
    env = dict(line.split('=', 1) for line in build.stdout.splitlines() if '=' in line)
    return workspace, env


def test_the_readme_colcon_lines_build_and_source_the_workspace(built):
    workspace, env = built
    prefix = str(workspace / 'install' / 'robust_control_ros')
    assert prefix in env.get('AMENT_PREFIX_PATH', '').split(':'), env.get('AMENT_PREFIX_PATH')
    site = [p for p in env.get('PYTHONPATH', '').split(':') if p.startswith(prefix)]
    assert site, f'install/setup.bash did not put the package on PYTHONPATH: {env.get("PYTHONPATH")}'
    found = subprocess.run([sys.executable, '-c', 'import robust_control_ros; print(robust_control_ros.__file__)'],
                           capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=env['PYTHONPATH']),
                           cwd=workspace, check=True).stdout.strip()
    assert found.startswith(prefix), found


def test_colcon_build_installs_every_node_executable(built):
    workspace, _ = built
    lib = workspace / 'install' / 'robust_control_ros' / 'lib' / 'robust_control_ros'
    names = _node_executables()
    assert names, 'no node executables declared'
    for name in names + ['robust-control']:
        assert (lib / name).is_file(), f'{name} missing in {lib}: {sorted(p.name for p in lib.iterdir())}'
    share = workspace / 'install' / 'robust_control_ros' / 'share' / 'robust_control_ros'
    assert (share / 'package.xml').is_file()
    assert (share / 'launch' / 'barrier.launch.py').is_file()
    for path in (REPO / 'config').rglob('*'):
        if path.is_file():
            relative = path.relative_to(REPO)
            assert (share / relative).is_file(), f'{relative} not installed'
    index = workspace / 'install' / 'robust_control_ros' / 'share' / 'ament_index' / 'resource_index'
    assert (index / 'packages' / 'robust_control_ros').is_file()
