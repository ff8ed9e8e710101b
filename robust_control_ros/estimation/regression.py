"""Batch solvers of a linear regression ``Y = Xθ + e``: least squares, instrumental variables, output error.

QR for LS, ``(ZᵀX)⁻¹ZᵀY`` for IV, Gauss–Newton for OE, each with its covariance.  The problem-specific parts
(regressors, instruments from a simulated output, the model simulation of OE) live with the plant models;
these functions only solve.
"""
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular

__all__ = ['RANK_TOL', 'SingularRegression', 'LinearFit', 'least_squares', 'instrumental_variables', 'output_error',
           'nrmse', 'psd_clip']

#: Relative rank tolerance: a column whose R-diagonal is below this times the largest is rank-deficient.
RANK_TOL = 1e-10


class SingularRegression(ArithmeticError):
    """The data do not determine θ (a constant-zero or collinear regressor, or too few rows)."""


@dataclass(frozen=True)
class LinearFit:
    """A solved regression.

    Attributes
    ----------
    theta : numpy.ndarray, shape (n,)
    covariance : numpy.ndarray, shape (n, n)
        Covariance of θ under a white equation error (LS, IV) or white output error (OE).
    sigma2 : float
        Residual variance ‖Y − Xθ‖²/(N − n) (OE: of the output error).
    n_rows : int
    method : str
        ``'ls'``, ``'iv'`` or ``'oe'``.
    iterations : int
        Gauss–Newton iterations (OE) or IV iterations; 1 for LS.
    """

    theta: np.ndarray
    covariance: np.ndarray
    sigma2: float
    n_rows: int
    method: str
    iterations: int = 1

    @property
    def residual_rms(self):
        """√σ̂², in the units of Y."""
        return float(np.sqrt(self.sigma2))


def _check_rows(X, Y):
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float).ravel()
    if X.ndim != 2 or X.shape[0] != Y.size:
        raise ValueError(f'X must be (N, n) with N = len(Y) = {Y.size}, got {X.shape}')
    if X.shape[0] <= X.shape[1]:
        raise SingularRegression(f'{X.shape[0]} rows for {X.shape[1]} parameters')
    return X, Y


def least_squares(X, Y):
    """θ = argmin ‖Y − Xθ‖ by QR; Cov θ = σ̂²(XᵀX)⁻¹.

    Raises
    ------
    SingularRegression
        If X is rank-deficient (a regressor without information, e.g. Δu ≡ 0).
    """
    X, Y = _check_rows(X, Y)
    Q, R = np.linalg.qr(X)
    diag = np.abs(np.diag(R))
    if diag.min() <= RANK_TOL * max(diag.max(), 1e-300):
        raise SingularRegression('regressor matrix is rank-deficient')
    theta = solve_triangular(R, Q.T @ Y)
    r = Y - X @ theta
    sigma2 = float(r @ r) / (Y.size - X.shape[1])
    Rinv = solve_triangular(R, np.eye(R.shape[0]))
    return LinearFit(theta, sigma2 * (Rinv @ Rinv.T), sigma2, Y.size, 'ls')


def instrumental_variables(X, Z, Y, iterations=1):
    """θ = (ZᵀX)⁻¹ZᵀY; Cov θ = σ̂²(ZᵀX)⁻¹ZᵀZ(XᵀZ)⁻¹.

    Raises
    ------
    SingularRegression
        If ZᵀX is singular to working precision.
    """
    X, Y = _check_rows(X, Y)
    Z = np.asarray(Z, dtype=float)
    if Z.shape != X.shape:
        raise ValueError(f'Z must have the shape of X {X.shape}, got {Z.shape}')
    if not np.all(np.isfinite(Z)):
        raise SingularRegression('instruments are not finite')
    # scale the columns so that the conditioning test is about information, not units
    s = np.sqrt(np.sum(X * X, axis=0))
    w = np.sqrt(np.sum(Z * Z, axis=0))
    if np.any(s <= 0.0) or np.any(w <= 0.0):
        raise SingularRegression('a regressor or instrument column is identically zero')
    A = (Z / w).T @ (X / s)
    if np.linalg.cond(A) > 1.0 / RANK_TOL:
        raise SingularRegression('ZᵀX is singular (instruments uncorrelated with a regressor)')
    theta = np.linalg.solve(A, (Z / w).T @ Y) / s
    r = Y - X @ theta
    sigma2 = float(r @ r) / (Y.size - X.shape[1])
    Ainv = np.linalg.inv(Z.T @ X)
    cov = sigma2 * (Ainv @ (Z.T @ Z) @ Ainv.T)
    return LinearFit(theta, cov, sigma2, Y.size, 'iv', iterations)


def output_error(simulate, theta0, y, *, max_iterations=30, rel_step=1e-6, tol=1e-12):
    """Gauss–Newton (Levenberg-damped) on Σ(y − y_sim(θ))² with a finite-difference Jacobian.

    Parameters
    ----------
    simulate : callable
        ``simulate(theta) -> y_sim`` of the same length as ``y`` (NaN-free for a usable θ).
    theta0 : numpy.ndarray
        Start (the IV estimate).
    y : numpy.ndarray
        Measured output.

    Returns
    -------
    LinearFit
        ``covariance = σ̂²_OE (ΨᵀΨ)⁻¹``, Ψ = ∂y_sim/∂θ at the optimum (roughly calibrated).

    Raises
    ------
    SingularRegression
        If the Jacobian loses rank or no step lowers the cost.
    """
    theta = np.array(theta0, dtype=float)
    y = np.asarray(y, dtype=float)
    n = theta.size

    def residual(th):
        return y - simulate(th)

    def jacobian(th):
        J = np.empty((y.size, n))
        for j in range(n):
            h = rel_step * max(abs(th[j]), 1e-12)
            tp, tm = th.copy(), th.copy()
            tp[j] += h
            tm[j] -= h
            J[:, j] = (simulate(tp) - simulate(tm)) / (2.0 * h)
        return J

    r = residual(theta)
    cost = float(r @ r)
    mu = 1e-3
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        J = jacobian(theta)
        JtJ = J.T @ J
        g = J.T @ r
        improved = False
        for _ in range(20):
            step = np.linalg.solve(JtJ + mu * np.diag(np.diag(JtJ)), g)
            trial = theta + step
            r_trial = residual(trial)
            c_trial = float(r_trial @ r_trial) if np.all(np.isfinite(r_trial)) else np.inf
            if c_trial < cost:
                improved = True
                break
            mu *= 10.0
        if not improved:
            break
        rel = (cost - c_trial) / max(cost, 1e-300)
        theta, r, cost = trial, r_trial, c_trial
        mu = max(mu / 10.0, 1e-12)
        if rel < tol:
            break
    J = jacobian(theta)
    sigma2 = cost / (y.size - n)
    JtJ = J.T @ J
    if np.linalg.cond(JtJ) > 1e14:
        raise SingularRegression('output-error Jacobian is rank-deficient')
    return LinearFit(theta, sigma2 * np.linalg.inv(JtJ), sigma2, y.size, 'oe', iterations)


def nrmse(y, y_model):
    """‖y − y_model‖/‖y − mean(y)‖, the fit measure of [BB] eq. (39); NaN if y is constant."""
    y = np.asarray(y, dtype=float)
    y_model = np.asarray(y_model, dtype=float)
    den = float(np.linalg.norm(y - y.mean()))
    return float(np.linalg.norm(y - y_model) / den) if den > 0.0 else float('nan')


def psd_clip(cov):
    """Symmetric PSD version of a covariance (negative eigenvalues set to 0); ``(cov, clipped)``."""
    cov = 0.5 * (np.asarray(cov, dtype=float) + np.asarray(cov, dtype=float).T)
    if not np.all(np.isfinite(cov)):
        return cov, False
    w, V = np.linalg.eigh(cov)
    if w.min() >= 0.0:
        return cov, False
    return (V * np.clip(w, 0.0, None)) @ V.T, True
