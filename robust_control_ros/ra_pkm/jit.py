"""Compilation of the per-sample kernels with numba, and the plain-numpy fallback.

The kernels (kinematics, dynamics, estimator, control laws, plant step) run once or several times per
1 kHz sample; uncompiled they cost about 20–30 s per 8 s scenario run (spec §3.6). They are written in
the subset of numpy that numba compiles, so the very same source runs uncompiled when numba is missing
or ``NUMBA_DISABLE_JIT=1`` is set; every compiled kernel keeps its source as ``kernel.py_func``.
"""
try:
    import numba
except ImportError:  # the plain-numpy fallback still works, only slower
    numba = None

#: True when the kernels are compiled (numba installed and not disabled by NUMBA_DISABLE_JIT).
COMPILED = numba is not None and not numba.config.DISABLE_JIT


def kernel(fn):
    """Compile ``fn`` with numba (cached on disk) when numba is available; else return it unchanged."""
    if numba is None:
        return fn
    # error_model='numpy': a division by zero gives inf/nan (then caught by the callers' checks), as in numpy,
    # instead of raising ZeroDivisionError only in the compiled version.
    return numba.njit(cache=True, error_model='numpy')(fn)
