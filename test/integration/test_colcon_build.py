"""The package builds with colcon as an ament_python package and installs every node executable."""
import ast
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


def test_colcon_build_installs_every_node_executable(workspace):
    build = subprocess.run([str(COLCON), 'build'], cwd=workspace,
                           capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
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
