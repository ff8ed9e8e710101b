"""The RA-PKM's per-sample kernels (kinematics, dynamics, estimator, control laws, plant step) compile through the
package's one numba module, :mod:`robust_control_ros.jit`; uncompiled they cost about 20–30 s per 8 s scenario run.
Every compiled kernel keeps its source as ``kernel.py_func``.
"""
from robust_control_ros import jit as _jit

__all__ = ['COMPILED', 'kernel']

#: True when the kernels are compiled (numba installed and not disabled by NUMBA_DISABLE_JIT).
COMPILED = _jit.COMPILED


def kernel(fn):
    """``fn`` compiled and cached on disk (:func:`robust_control_ros.jit.kernel`), with numpy's error model: a
    division by zero gives inf/nan (then caught by the callers' checks), as uncompiled, instead of raising
    ZeroDivisionError only in the compiled version."""
    return _jit.kernel(fn, error_model='numpy')
