"""Where numba caches the compiled kernels: beside the modules, or a user cache directory for an installed
(read-only) package; decided before numba is imported (robust_control_ros.jit)."""
import os
import stat

import pytest

from robust_control_ros import jit


def _read_only(path):
    return False


def _writable(path):
    return True


def test_a_read_only_package_caches_in_the_user_cache_directory(tmp_path):
    env = {'XDG_CACHE_HOME': str(tmp_path / 'cache')}
    chosen = jit.configure_cache(package_dir=tmp_path / 'site-packages', environ=env, writable=_read_only)
    assert chosen == str(tmp_path / 'cache' / 'robust_control_ros' / 'numba')
    assert env['NUMBA_CACHE_DIR'] == chosen
    assert os.path.isdir(chosen)
    assert jit.cache_dir(environ=env, writable=_read_only) == chosen


def test_without_xdg_cache_home_the_cache_is_under_home(tmp_path):
    env = {'HOME': str(tmp_path)}
    chosen = jit.configure_cache(package_dir=tmp_path / 'pkg', environ=env, writable=_read_only)
    assert chosen == str(tmp_path / '.cache' / 'robust_control_ros' / 'numba')


def test_a_writable_package_keeps_the_cache_beside_its_modules(tmp_path):
    env = {'XDG_CACHE_HOME': str(tmp_path / 'cache')}
    assert jit.configure_cache(package_dir=tmp_path, environ=env, writable=_writable) is None
    assert 'NUMBA_CACHE_DIR' not in env
    assert jit.cache_dir(package_dir=tmp_path, environ=env, writable=_writable) is None
    assert not (tmp_path / 'cache').exists()


def test_the_users_own_cache_directory_is_kept(tmp_path):
    env = {'NUMBA_CACHE_DIR': str(tmp_path / 'mine'), 'XDG_CACHE_HOME': str(tmp_path / 'cache')}
    assert jit.configure_cache(package_dir=tmp_path, environ=env, writable=_read_only) is None
    assert env['NUMBA_CACHE_DIR'] == str(tmp_path / 'mine')
    assert jit.cache_dir(environ=env, writable=_read_only) == str(tmp_path / 'mine')


def test_no_cache_directory_at_all_leaves_numba_to_compile(tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('')          # a cache home that is a file: the directory cannot be made
    env = {'XDG_CACHE_HOME': str(blocker)}
    assert jit.configure_cache(package_dir=tmp_path, environ=env, writable=_read_only) is None
    assert 'NUMBA_CACHE_DIR' not in env


@pytest.mark.skipif(os.geteuid() == 0, reason='root may write into a read-only directory')
def test_a_read_only_directory_is_seen_as_such(tmp_path):
    package = tmp_path / 'pkg'
    package.mkdir()
    assert jit._writable(package)
    package.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        assert not jit._writable(package)
        env = {'XDG_CACHE_HOME': str(tmp_path / 'cache')}
        assert jit.configure_cache(package_dir=package, environ=env) == env['NUMBA_CACHE_DIR']
    finally:
        package.chmod(stat.S_IRWXU)


def test_this_checkout_caches_beside_its_modules_or_where_the_user_said():
    # the package directory of a development checkout is writable: numba's in-tree cache, or the user's choice
    expected = os.environ.get('NUMBA_CACHE_DIR') or (None if jit._writable(jit.PACKAGE_DIR) else
                                                     jit.user_cache_dir())
    assert jit.cache_dir() == expected
    if jit.numba is not None and expected:
        assert jit.numba.config.CACHE_DIR == expected
