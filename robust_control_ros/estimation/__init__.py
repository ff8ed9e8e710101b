"""Parameter estimation: identify a plant from experiments.

Sources: [BB] D. Cunico et al., "Nonlinear modeling and feedback control of boom barrier automation"
(identification in Sec. IV-B); [M] P. Mercorelli, "A Robust Decoupling Estimator to Identify Electrical
Parameters for Three-Phase Permanent Magnet Synchronous Motors" (book chapter).  "(M-n)" is [M] eq. (n) in
the package's corrected form.

Pure numpy/scipy (numba for the RLS kernel and the PMSM test-stand simulator, with plain-Python fallbacks);
nothing here imports rclpy.

Modules
-------
config
    Estimator settings: defaults per plant model (``config/estimation/estimator.yaml``), strict overrides.
regression, recursive, excitation
    Batch LS / IV / OE; RLS / RIV with (conditional) forgetting; persistency-of-excitation metrics.
samples, signals
    Input-delay alignment and the bad-sample rules (docs/interfaces.md); which recorded label feeds which role.
dc_motor
    [BB] §IV-B: locked-rotor (10)-(11) → R_a, L_a (the delay cancels); gear-motor (12) → b_mg, J_mg
    (+ τ_c, extension); in-service electrical regression → k_t (extension).
pmsm_dq
    [M] decoupling estimator: Mode B (coupling gain identified, RIV; default) and Mode A (faithful);
    flux observer (M-50c).
online
    The object a node feeds: ``update(t, sample) -> Estimate``, ``reset()``, ``freeze()``.
batch, offline
    Fits of a recorded run with the delay scan, PE, NRMSE, reports.
barrier_identification, barrier_experiments, rig
    The barrier's two identification experiments, the parameter file for ``robust-control design``.
pmsm_experiment
    PMSM d-axis injection runs (imposed-speed test stand; the package's PMSM plant).
scenarios, simulate
    Scenarios S1–S5 as data (``config/scenarios/estimation_s*.yaml``) and their batch check.
"""

__all__ = []
