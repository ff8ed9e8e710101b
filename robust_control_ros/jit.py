"""Compiled per-sample kernels with numba, and the plain-Python fallback, for every system.

The plants' integrators, the estimators' updates and the RA-PKM's kinematics, dynamics and laws are written in the
subset of Python and numpy that numba compiles, so the very same source runs uncompiled when numba is missing or
``NUMBA_DISABLE_JIT=1`` is set (the ``'python'`` backend of a plant or an estimator: the reference the compiled
kernel is tested against).  Compiled kernels are cached on disk beside their module, so a process that finds
them there does not compile again.
"""
from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError

try:
    import numba
except ImportError:  # the plain-Python fallback still works, only slower
    numba = None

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
