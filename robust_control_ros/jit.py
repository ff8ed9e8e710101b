"""Compiled per-sample kernels with numba, and the plain-Python fallback, for every system.

The plants' integrators, the estimators' updates and the RA-PKM's kinematics, dynamics and laws are written in the
subset of Python and numpy that numba compiles, so the very same source runs uncompiled when numba is missing or
``NUMBA_DISABLE_JIT=1`` is set (the ``'python'`` backend of a plant or an estimator: the reference the compiled
kernel is tested against).  Compiled kernels are cached on disk beside their module, so a process that finds
them there does not compile again; when the package directory is not writable (an installed package),
``NUMBA_CACHE_DIR`` is pointed at a user cache directory before numba is imported (:func:`configure_cache`).
"""
import os
from pathlib import Path

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError

__all__ = ['PACKAGE_DIR', 'user_cache_dir', 'cache_dir', 'configure_cache', 'numba', 'BACKENDS', 'COMPILED', 'kernel',
           'bound_kernel', 'checked_backend']

#: The package directory, beside whose modules numba caches the kernels when it may write there.
PACKAGE_DIR = Path(__file__).resolve().parent


def _writable(path):
    """True if this process may create files in ``path`` (its ``__pycache__`` where numba writes, if it
    exists)."""
    pycache = Path(path) / '__pycache__'
    return os.access(pycache if pycache.is_dir() else path, os.W_OK | os.X_OK)


def user_cache_dir(environ=None):
    """``$XDG_CACHE_HOME/robust_control_ros/numba`` (``~/.cache/...`` without ``XDG_CACHE_HOME``)."""
    environ = os.environ if environ is None else environ
    base = environ.get('XDG_CACHE_HOME') or str(Path(environ.get('HOME') or Path.home()) / '.cache')
    return str(Path(base) / 'robust_control_ros' / 'numba')


def cache_dir(package_dir=PACKAGE_DIR, environ=None, writable=_writable):
    """Where numba caches the kernels: the user's ``NUMBA_CACHE_DIR`` if set, None (beside the modules) if the
    package directory is writable, else :func:`user_cache_dir`."""
    environ = os.environ if environ is None else environ
    if environ.get('NUMBA_CACHE_DIR'):
        return environ['NUMBA_CACHE_DIR']
    if writable(package_dir):
        return None
    return user_cache_dir(environ)


def configure_cache(package_dir=PACKAGE_DIR, environ=None, writable=_writable):
    """Set ``NUMBA_CACHE_DIR`` in ``environ`` (``os.environ``) to a user cache directory, created, when the
    package directory is not writable and the user has not chosen one; return the directory set, or None.

    Must run before numba is imported: numba reads the variable once, at import.
    """
    environ = os.environ if environ is None else environ
    if environ.get('NUMBA_CACHE_DIR') or writable(package_dir):
        return None
    directory = user_cache_dir(environ)
    try:
        Path(directory).mkdir(parents=True, exist_ok=True)
    except OSError:     # nowhere to cache: numba then compiles in every process, which still works
        return None
    environ['NUMBA_CACHE_DIR'] = directory
    return directory


_CACHE_DIR_SET = configure_cache()

try:
    import numba
except ImportError:  # the plain-Python fallback still works, only slower
    numba = None
if numba is not None and _CACHE_DIR_SET and numba.config.CACHE_DIR != _CACHE_DIR_SET:
    numba.core.config.reload_config()      # numba was imported before this module: let it read the directory

#: The backends of a compiled kernel: numba, or the same source run by the interpreter.
BACKENDS = ('numba', 'python')
#: True when the kernels are compiled (numba installed and not disabled by NUMBA_DISABLE_JIT).
COMPILED = numba is not None and not numba.config.DISABLE_JIT


def kernel(fn=None, **options):
    """Compile ``fn`` with numba, cached on disk, when numba is available; else return it unchanged.

    Usable as ``kernel(fn)``, ``@kernel`` or ``@kernel(error_model='numpy')``; ``options`` go to
    ``numba.njit`` (``cache=True`` unless given).
    """
    if fn is None:
        return lambda f: kernel(f, **options)
    if numba is None:
        return fn
    options.setdefault('cache', True)
    return numba.njit(**options)(fn)


def bound_kernel(fn, name, helpers):
    """``fn``'s source compiled with the globals ``helpers`` (name -> compiled helper, or a builtin), or None
    without numba.

    The kernel calls its helpers' compiled versions while ``fn`` itself keeps calling the plain ones (the
    ``'python'`` backend).  Not cached on disk: numba cannot reload a function rebuilt this way (it has no
    module); it compiles when the module is imported (about 0.6 s).
    """
    if numba is None:
        return None
    rebuilt = type(fn)(fn.__code__, dict(helpers), name)
    return numba.njit(cache=False)(rebuilt)


def checked_backend(backend, compiled_kernel):
    """``backend`` if it is one of :data:`BACKENDS` and can run; ConfigError naming ``backend`` otherwise."""
    backend = cv.choice(backend, 'backend', BACKENDS)
    if backend == 'numba' and compiled_kernel is None:
        raise ConfigError('backend', 'numba is not installed; use backend="python"')
    return backend
