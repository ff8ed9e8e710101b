"""Position reference of the PMSM scenarios: θ_ref(t) = A (1 − cos ωt)² and its first four derivatives (spec §7.1).

The chapter gives no reference; this one starts at rest with θ̇, θ̈, θ⃛ = 0 (so the plant at rest is on the
sliding manifold), reverses at t = π/ω, and is smooth to any order, which the 3- and 4-sliding laws need
(scheme A uses up to θ⃛_ref, scheme B up to θ_ref⁽⁴⁾).
"""
import math

import numpy as np

from robust_control_ros import config_values as cv


def cos_squared_reference(A=0.5 * math.pi, omega=math.pi):
    """Reference generator t ↦ (θ, θ̇, θ̈, θ⃛, θ⁽⁴⁾) of spec §7.1.

    Parameters
    ----------
    A : float
        Amplitude, rad; the peak is 4A at t = π/ω (default π/2 rad: peak 2π rad).
    omega : float
        Angular frequency, rad/s, > 0 (default π rad/s: period 2 s).

    Returns
    -------
    callable
        ``ref(t)`` returning a 5-tuple of floats for a scalar ``t`` (s), or of numpy arrays for an
        array ``t``:
        θ = A(1 − cos ωt)², θ̇ = 2Aω(1 − cos ωt) sin ωt, θ̈ = 2Aω²(cos ωt − cos 2ωt),
        θ⃛ = 2Aω³(−sin ωt + 2 sin 2ωt), θ⁽⁴⁾ = 2Aω⁴(−cos ωt + 4 cos 2ωt).

    Raises
    ------
    ConfigError
        Naming ``A`` (non-finite) or ``omega`` (not > 0).

    Notes
    -----
    With the defaults |θ̇| ≤ 12.8 rad/s, |θ̈| ≤ 62 rad/s², |θ⃛| ≤ 266 rad/s³, |θ⁽⁴⁾| ≤ 1530 rad/s⁴. The
    scalar path uses ``math`` (about 1 µs per call) because the controller evaluates it at every sample.
    """
    A = cv.number(A, 'A')
    omega = cv.number(omega, 'omega', lo=0.0, lo_open=True, unit='rad/s')
    c1 = 2.0 * A * omega
    c2 = c1 * omega
    c3 = c2 * omega
    c4 = c3 * omega

    def ref(t):
        if np.ndim(t) == 0:
            wt = omega * float(t)
            c, s = math.cos(wt), math.sin(wt)
            c2wt, s2wt = math.cos(2.0 * wt), math.sin(2.0 * wt)
        else:
            wt = omega * np.asarray(t, dtype=float)
            c, s = np.cos(wt), np.sin(wt)
            c2wt, s2wt = np.cos(2.0 * wt), np.sin(2.0 * wt)
        one_c = 1.0 - c
        return (A * one_c * one_c, c1 * one_c * s, c2 * (c - c2wt), c3 * (2.0 * s2wt - s),
                c4 * (4.0 * c2wt - c))

    ref.A = A
    ref.omega = omega
    return ref
