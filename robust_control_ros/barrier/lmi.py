"""PD gains of the tracking-error feedback by LMIs: pole region and L2 gain (paper eq. 31-38, Sec. VI-B/C).

The error between the optimal trajectory and the plant obeys the reduced model (34) once the fast
electrical mode is neglected (32). The gain K = [k_p, k_d] of u_fb = K e (35) is the solution of the
convex problem (36): a Lyapunov certificate W, a change of variable X = K W, and LMIs that place the
closed-loop poles in {Re s < −α} ∩ {|s| < ρ} ∩ {damping ≥ cos ϑ} while minimising the certified L2
gain γ from the mismatch torque w to the speed error (37). Remark 2 / (38) adds robustness against a
polytope of (a22, b2).

The LMIs are written block by block with cvxpy, in the paper's notation, and solved with CLARABEL.
Every solution is re-checked independently of the solver (Proposition 3) before it is
returned; a design that does not pass is refused with :class:`LmiDesignError`.
"""
import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import cvxpy as cp
import numpy as np
import scipy.linalg

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

__all__ = ['ROBUST_VARIANTS', 'LmiDesignError', 'ErrorModel', 'error_model', 'OperatingPoint', 'TradeoffGrid',
           'LmiSettings', 'lmi_settings_from_mapping', 'load_lmi_settings', 'default_lmi_settings', 'Prop3Check',
           'PdDesign', 'design_pd_gains', 'hinf_norm_closed_form', 'hinf_norm_numerical', 'operating_point_designs',
           'tradeoff_curve', 'tradeoff_curves', 'max_feasible_alpha_decay', 'DiscreteMargins', 'discrete_margins',
           'plot_tradeoff']

#: Robust variants: ``paper`` is (38) (Remark 2), ``full`` imposes (36b)-(36e) at every vertex.
ROBUST_VARIANTS = ('none', 'paper', 'full')

#: Solver statuses that may be accepted (the second only with ``prop3.accept_inaccurate``).
_OPTIMAL, _INACCURATE = 'optimal', 'optimal_inaccurate'


class LmiDesignError(RuntimeError):
    """The LMI problem has no certified solution: solver failure, infeasibility or a failed Prop-3 check.

    Attributes
    ----------
    check : str
        Name of the failed check (``'status'`` when the solver returned no usable solution).
    value, limit : float or None
        The checked quantity and the limit it had to respect (None for a status failure).
    excess : float or None
        By how much the limit was exceeded, in the unit of ``value``.
    status : str
        Solver status.
    """

    def __init__(self, message, *, check, status, value=None, limit=None, excess=None):
        super().__init__(message)
        self.check = check
        self.status = status
        self.value = value
        self.limit = limit
        self.excess = excess


# ------------------------------------------------------------------------------------------------
# error model (34)
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ErrorModel:
    """Reduced tracking-error model ė = A e + B u_fb + E w, z = C e (34), (37); Sec. VI-B.

    Attributes
    ----------
    A : ndarray (2, 2)
        [[0, 1], [0, a22]] on e = [e_θ, e_ω] (motor rad, rad/s).
    B : ndarray (2, 1)
        [0, b2]ᵀ, rad/(s² V).
    E : ndarray (2, 1)
        [0, E2]ᵀ, rad/(s² N m): the mismatch torque w enters through 1/J_tot.
    C : ndarray (1, 2)
        [0, 1]: the performance output is the speed error (37).
    a22 : float
        −(k_t² + b̄ R_a)/(R_a J_tot), 1/s.
    b2 : float
        −k_t/(R_a J_tot) (the −u_fb of (31)), rad/(s² V).
    E2 : float
        1/J_tot, 1/(kg m²).
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray
    a22: float
    b2: float
    E2: float

    def vertices(self, a22_spread, b2_spread):
        """Vertices (A_j, B_j) of the polytope a22 → (1 ± a22_spread) a22, b2 → (1 ± b2_spread) b2 (38).

        Returns
        -------
        list of (ndarray, ndarray)
            Four pairs, ordered (−,−), (−,+), (+,−), (+,+) in the factors of (a22, b2).
        """
        pairs = []
        for fa in (1.0 - a22_spread, 1.0 + a22_spread):
            for fb in (1.0 - b2_spread, 1.0 + b2_spread):
                pairs.append((_plant_matrix(fa * self.a22), _input_matrix(fb * self.b2)))
        return pairs

    def closed_loop(self, K):
        """Closed-loop matrix A + B K of (34) with (35)."""
        return self.A + self.B @ np.atleast_2d(K)


def _plant_matrix(a22):
    return np.array([[0.0, 1.0], [0.0, a22]])


def _input_matrix(b2):
    return np.array([[0.0], [b2]])


def error_model(params, *, printed_input_sign=False):
    """Reduced error model (34) of the barrier at the nominal damping b̄ = b_tot(θ_e).

    Parameters
    ----------
    params : BarrierParams
    printed_input_sign : bool
        False (default): b2 = −k_t/(R_a J_tot), the sign that follows from x̃ = x* − x and
        u = u_ff + u_fb (31), (34). True: b2 = +k_t/(R_a J_tot), what (32) as printed
        implies; only for the wrong-sign test, whose gains destabilise the real loop.

    Returns
    -------
    ErrorModel

    Notes
    -----
    With L_a = 0, (31) gives x̃1 = −(u_fb + k_t x̃3)/R_a, hence a22 = −(k_t² + b̄ R_a)/(R_a J_tot)
    (the sign of (34) and Remark 1, not the "k_t² − b R_a" of (33)). The model is linear
    only because b_tot(θ) is frozen at b̄; the ±20 % polytope of (38) covers its range
    (b_tot −35 %…+0.4 % around b̄, a22 −3.7 %…0 %).
    """
    R_a, k_t, J = params.R_a, params.k_t, params.J_tot
    a22 = -(k_t ** 2 + params.b_bar * R_a) / (R_a * J)
    b2 = (1.0 if printed_input_sign else -1.0) * k_t / (R_a * J)
    E2 = 1.0 / J
    return ErrorModel(A=_plant_matrix(a22), B=_input_matrix(b2), E=np.array([[0.0], [E2]]),
                      C=np.array([[0.0, 1.0]]), a22=float(a22), b2=float(b2), E2=float(E2))


# ------------------------------------------------------------------------------------------------
# settings
# ------------------------------------------------------------------------------------------------
class OperatingPoint(NamedTuple):
    """A design point (α, ϑ) of Fig. 10 / Sec. VII: decay rate in rad/s, sector half-angle in rad.

    A tuple, so ``for alpha_decay, theta_sector in settings.operating_points`` works.
    """

    alpha_decay: float
    theta_sector: float


@dataclass(frozen=True)
class TradeoffGrid:
    """The α grid (rad/s) of one trade-off curve γ*(α) at sector half-angle ϑ (rad), Fig. 10."""

    theta_sector: float
    alpha_decay: tuple


@dataclass(frozen=True)
class LmiSettings:
    """Design settings of the LMI tuning (``config/barrier/design.yaml``, section ``lmi``).

    Attributes
    ----------
    strictness_margin : float
        ε_s: every strict LMI F ≺ 0 is imposed as F ⪯ −ε_s I.
    robust : str
        Default robust variant, one of :data:`ROBUST_VARIANTS`.
    a22_spread, b2_spread : float
        Relative half-widths of the polytope of Remark 2 (0.2 = ±20 %).
    scaling_enabled : bool
        Solve for e = S ẽ and w̃ = w / disturbance_scaling (conditioning only); K and γ are mapped back.
    state_scaling : tuple of float
        Diagonal of S.
    disturbance_scaling : float
        Factor on the disturbance input matrix E.
    accept_inaccurate : bool
        Accept the status ``optimal_inaccurate`` when every Prop-3 check passes (CLARABEL returns it
        at (36, π/18), where the solution is correct).
    lmi_residual_tol : float
        An LMI block F passes when λ_max(F) ≤ lmi_residual_tol · max(1, ‖F‖₂).
    region_tol : float
        Slack of the pole-region checks (rad/s for the decay and the disk, plain for the damping).
    hinf_tol : float
        Relative slack of ‖T_wz‖∞ ≤ γ.
    operating_points : tuple of OperatingPoint
        The design points (Fig. 10, Sec. VII), in file order.
    tradeoff : tuple of TradeoffGrid
    """

    strictness_margin: float
    robust: str
    a22_spread: float
    b2_spread: float
    scaling_enabled: bool
    state_scaling: tuple
    disturbance_scaling: float
    accept_inaccurate: bool
    lmi_residual_tol: float
    region_tol: float
    hinf_tol: float
    operating_points: tuple
    tradeoff: tuple


_HALF_PI = 0.5 * math.pi


def lmi_settings_from_mapping(mapping, where='lmi'):
    """Build :class:`LmiSettings` from the ``lmi`` section of a design file.

    Parameters
    ----------
    mapping : dict
        The content of the section (see ``config/barrier/design.yaml``). Numbers may be arithmetic
        strings such as ``"pi/6"``.
    where : str
        Prefix of field names in error messages.

    Returns
    -------
    LmiSettings

    Raises
    ------
    ConfigError
        Naming the field for a missing or unknown key, a wrong type, or a value out of range.
    """
    keys = ('strictness_margin', 'robust', 'vertex_spread', 'scaling', 'prop3', 'operating_points',
            'tradeoff')
    cv.section(mapping, where, required=keys)
    spread = cv.section(mapping['vertex_spread'], f'{where}.vertex_spread', required=('a22', 'b2'))
    scaling = cv.section(mapping['scaling'], f'{where}.scaling', required=('enabled', 'state', 'disturbance'))
    prop3 = cv.section(mapping['prop3'], f'{where}.prop3',
                       required=('accept_inaccurate', 'lmi_residual', 'region', 'hinf'))
    state = scaling['state']
    if not isinstance(state, list) or len(state) != 2:
        raise ConfigError(f'{where}.scaling.state', f'must be a list of 2 positive numbers, got {state!r}')
    state = tuple(cv.number(v, f'{where}.scaling.state[{i}]', lo=0.0, lo_open=True) for i, v in enumerate(state))

    points = cv.items(mapping['operating_points'], f'{where}.operating_points', '{alpha_decay, theta_sector}')
    operating_points = []
    for i, point in enumerate(points):
        field = f'{where}.operating_points[{i}]'
        cv.section(point, field, required=('alpha_decay', 'theta_sector'))
        operating_points.append(OperatingPoint(
            cv.number(point['alpha_decay'], f'{field}.alpha_decay', lo=0.0, unit='rad/s'),
            cv.number(point['theta_sector'], f'{field}.theta_sector', lo=0.0, hi=_HALF_PI, lo_open=True,
                      unit='rad')))

    grids = cv.items(mapping['tradeoff'], f'{where}.tradeoff', '{theta_sector, alpha_decay}')
    tradeoff = []
    for i, grid in enumerate(grids):
        field = f'{where}.tradeoff[{i}]'
        cv.section(grid, field, required=('theta_sector', 'alpha_decay'))
        alphas = grid['alpha_decay']
        if not isinstance(alphas, list) or not alphas:
            raise ConfigError(f'{field}.alpha_decay', f'must be a non-empty list of rates in rad/s, got {alphas!r}')
        tradeoff.append(TradeoffGrid(
            cv.number(grid['theta_sector'], f'{field}.theta_sector', lo=0.0, hi=_HALF_PI, lo_open=True,
                      unit='rad'),
            tuple(cv.number(a, f'{field}.alpha_decay[{j}]', lo=0.0, unit='rad/s') for j, a in enumerate(alphas))))

    return LmiSettings(
        strictness_margin=cv.number(mapping['strictness_margin'], f'{where}.strictness_margin', lo=0.0,
                                    hi=1e-2, lo_open=True),
        robust=cv.choice(mapping['robust'], f'{where}.robust', ROBUST_VARIANTS),
        a22_spread=cv.number(spread['a22'], f'{where}.vertex_spread.a22', lo=0.0, hi=1.0, hi_open=True),
        b2_spread=cv.number(spread['b2'], f'{where}.vertex_spread.b2', lo=0.0, hi=1.0, hi_open=True),
        scaling_enabled=cv.flag(scaling['enabled'], f'{where}.scaling.enabled'),
        state_scaling=state,
        disturbance_scaling=cv.number(scaling['disturbance'], f'{where}.scaling.disturbance', lo=0.0,
                                      lo_open=True),
        accept_inaccurate=cv.flag(prop3['accept_inaccurate'], f'{where}.prop3.accept_inaccurate'),
        lmi_residual_tol=cv.number(prop3['lmi_residual'], f'{where}.prop3.lmi_residual', lo=0.0, hi=1e-2),
        region_tol=cv.number(prop3['region'], f'{where}.prop3.region', lo=0.0, hi=1e-2),
        hinf_tol=cv.number(prop3['hinf'], f'{where}.prop3.hinf', lo=0.0, hi=1e-2),
        operating_points=tuple(operating_points),
        tradeoff=tuple(tradeoff),
    )


def load_lmi_settings(path, where='lmi'):
    """Read the ``lmi`` section of a YAML design file (see ``config/barrier/design.yaml``).

    Raises
    ------
    ConfigError
        For a missing file, invalid YAML, a missing ``lmi`` section or any error of
        :func:`lmi_settings_from_mapping`.
    """
    return lmi_settings_from_mapping(cv.read_yaml_file(path, where, section='lmi'), where=where)


def default_lmi_settings():
    """The settings of the ``lmi`` section of ``config/barrier/design.yaml``."""
    return load_lmi_settings(config_path('barrier', 'design.yaml'))


# ------------------------------------------------------------------------------------------------
# the design and its certificate
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Prop3Check:
    """One check of Proposition 3: ``value`` must satisfy ``value <sense> limit``.

    ``sense`` is ``'<='``, ``'<'`` or ``'>='``; ``excess`` is the violation (≤ 0 when passed).
    """

    name: str
    value: float
    limit: float
    sense: str

    @property
    def excess(self):
        return self.limit - self.value if self.sense == '>=' else self.value - self.limit

    @property
    def passed(self):
        if not math.isfinite(self.value):
            return False
        return self.excess < 0.0 if self.sense == '<' else self.excess <= 0.0


@dataclass(frozen=True, eq=False)
class PdDesign:
    """A certified PD design (35) from the LMI problem (36).

    Attributes
    ----------
    k_p, k_d : float
        Gains of u_fb = k_p e_θ + k_d e_ω, V/rad and V s/rad (motor side).
    gamma : float
        Certified L2 gain from w (N m) to the speed error (rad/s), the optimum γ* of (36).
    alpha_decay, theta_sector, rho : float
        Pole region: Re s < −α (rad/s), damping ≥ cos ϑ (ϑ in rad), |s| < ρ (rad/s).
    robust : str
        Robust variant used.
    status : str
        Solver status (``optimal`` or ``optimal_inaccurate``).
    solve_time_s : float
        Wall time of the solve call (cvxpy canonicalisation + CLARABEL), s.
    closed_loop_poles : ndarray
        Eigenvalues of A + B K (nominal model), rad/s.
    hinf_norm : float
        True H∞ norm of (A + BK, E, C) on the nominal model (closed form E2/(−(a22 + b2 k_d))).
    checks : tuple of Prop3Check
        Every check that was run; all passed.
    """

    k_p: float
    k_d: float
    gamma: float
    alpha_decay: float
    theta_sector: float
    rho: float
    robust: str
    status: str
    solve_time_s: float
    closed_loop_poles: np.ndarray
    hinf_norm: float
    checks: tuple

    @property
    def K(self):
        """Gain row [[k_p, k_d]]."""
        return np.array([[self.k_p, self.k_d]])

    def check(self, name):
        """The check called ``name``."""
        for item in self.checks:
            if item.name == name:
                return item
        raise KeyError(name)


def design_pd_gains(params, alpha_decay, theta_sector, *, settings=None, robust=None, model=None):
    """PD gains from the LMI problem (36), with the robust extension (38), certified by Proposition 3.

    Parameters
    ----------
    params : BarrierParams
        Plant parameters; ``params.rho`` is the disk radius of the pole region (package choice, 40 rad/s).
    alpha_decay : float
        Decay rate α ≥ 0 of (36b), rad/s; must be below ρ.
    theta_sector : float
        Sector half-angle ϑ ∈ (0, π/2], rad, measured from the negative real axis: damping ≥ cos ϑ.
    settings : LmiSettings, optional
        Defaults to :func:`default_lmi_settings`.
    robust : {'none', 'paper', 'full'}, optional
        'none': (36) only. 'paper': (36) plus vertex stability (38) — Remark 2. 'full': (36b)-(36e) at
        every vertex with a common (W, X). Defaults to ``settings.robust``.
    model : ErrorModel, optional
        Error model to design for; defaults to :func:`error_model` of ``params``.

    Returns
    -------
    PdDesign

    Raises
    ------
    ConfigError
        Naming ``alpha_decay`` (outside [0, ρ): the region is empty), ``theta_sector`` (outside
        (0, π/2]: ϑ = 0 makes the strict sector LMI infeasible) or ``robust``.
    LmiDesignError
        When the solver returns no usable solution or a Proposition-3 check fails.

    Notes
    -----
    The constraints are those of :func:`_lmi_blocks`, each imposed as F ⪯ −ε_s I. The formula printed
    as (36c) is the conic sector and the one printed as (36d) the disk; the paper's prose swaps the two
    names. K = X W⁻¹. After the solve, :func:`_prop3_checks` recomputes from the returned
    numbers: the largest eigenvalue of every LMI block, the poles against the region, Hurwitz stability
    of the four vertices and the true H∞ norm against γ (closed form and Hamiltonian bisection); for
    'full' the region and the norm are checked at every vertex too. The vertex stability check runs
    for every variant, 'none' included: a gain that loses stability inside the ±20 % polytope is not
    returned whatever the LMIs imposed.
    """
    settings = default_lmi_settings() if settings is None else settings
    robust = settings.robust if robust is None else cv.choice(robust, 'robust', ROBUST_VARIANTS)
    rho = float(params.rho)
    alpha_decay = _checked_alpha(alpha_decay, rho)
    theta_sector = _checked_theta(theta_sector)
    model = error_model(params) if model is None else model

    S, s_w = _scaling(settings)
    S_inv = np.linalg.inv(S)
    scaled = _scaled_model(model, S, s_w)
    vertices = [(S_inv @ A_j @ S, S_inv @ B_j) for A_j, B_j in model.vertices(settings.a22_spread,
                                                                                 settings.b2_spread)]

    W = cp.Variable((2, 2), symmetric=True, name='W')
    X = cp.Variable((1, 2), name='X')
    gamma = cp.Variable(name='gamma')
    blocks = _lmi_blocks(scaled, vertices, W, X, gamma, alpha_decay, theta_sector, rho, robust)
    eps_s = settings.strictness_margin
    problem = cp.Problem(cp.Minimize(gamma),
                         [F << -eps_s * np.eye(F.shape[0]) for F in blocks.values()])

    where = f'(alpha_decay={alpha_decay:g}, theta_sector={theta_sector:.6g}, robust={robust})'
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', UserWarning)   # "solution may be inaccurate": checked below
            problem.solve(solver=cp.CLARABEL)
        status = problem.status
    except cp.error.SolverError as exc:
        status = f'solver_error ({exc})'
    solve_time = time.perf_counter() - start

    accepted = (_OPTIMAL, _INACCURATE) if settings.accept_inaccurate else (_OPTIMAL,)
    if status not in accepted or W.value is None:
        raise LmiDesignError(f'LMI (36) {where}: solver status {status!r}, no certified design',
                             check='status', status=status)

    K = (X.value @ np.linalg.inv(W.value)) @ S_inv
    gamma_value = float(gamma.value) / s_w
    checks = _prop3_checks(blocks, model, K, gamma_value, alpha_decay, theta_sector, rho, robust, settings)
    for item in checks:
        if not item.passed:
            raise LmiDesignError(
                f'LMI (36) {where}, status {status}: Proposition-3 check {item.name!r} failed: '
                f'{item.value:.9g} {item.sense} {item.limit:.9g} violated by {item.excess:.3g}',
                check=item.name, status=status, value=item.value, limit=item.limit, excess=item.excess)

    poles = np.linalg.eigvals(model.closed_loop(K))
    return PdDesign(k_p=float(K[0, 0]), k_d=float(K[0, 1]), gamma=gamma_value, alpha_decay=alpha_decay,
                    theta_sector=theta_sector, rho=rho, robust=robust, status=status, solve_time_s=solve_time,
                    closed_loop_poles=poles, hinf_norm=hinf_norm_closed_form(model, K), checks=tuple(checks))


def _checked_alpha(alpha_decay, rho):
    alpha = cv.number(alpha_decay, 'alpha_decay', unit='rad/s')
    if not 0.0 <= alpha < rho:
        raise ConfigError('alpha_decay', f'must be in [0, rho) = [0, {rho:g}) rad/s (no pole satisfies '
                                         f'Re s < -alpha and |s| < rho otherwise), got {alpha:g}')
    return alpha


def _checked_theta(theta_sector):
    theta = cv.number(theta_sector, 'theta_sector', unit='rad')
    if not 0.0 < theta <= _HALF_PI:
        raise ConfigError('theta_sector', f'must be in (0, pi/2] rad (theta = 0 leaves the strict sector LMI '
                                          f'infeasible), got {theta:g}')
    return theta


def _scaling(settings):
    """S and the disturbance factor of the optional conditioning (identity and 1 when scaling is off)."""
    if not settings.scaling_enabled:
        return np.eye(2), 1.0
    return np.diag(settings.state_scaling), settings.disturbance_scaling


def _scaled_model(model, S, s_w):
    """(A, B, E, C) for ẽ = S⁻¹ e and w̃ = w / s_w: poles unchanged, K = K̃ S⁻¹, γ = γ̃ / s_w."""
    S_inv = np.linalg.inv(S)
    return ErrorModel(A=S_inv @ model.A @ S, B=S_inv @ model.B, E=S_inv @ model.E * s_w, C=model.C @ S,
                      a22=model.a22, b2=model.b2, E2=model.E2)


def _lmi_blocks(m, vertices, W, X, gamma, alpha, theta, rho, robust):
    """Left-hand side F of every LMI F ≺ 0 of (36) and (38), keyed by its label.

    ``m`` holds (A, B, E, C) of the model the LMIs are written for; ``vertices`` the (A_j, B_j) of
    the polytope in the same coordinates.
    """
    blocks = {'(36a) W > 0': -W}
    if robust == 'full':
        for j, (A_j, B_j) in enumerate(vertices, start=1):
            region = _region_blocks(A_j @ W + B_j @ X, W, m.E, m.C, gamma, alpha, theta, rho)
            blocks.update({f'{label} @ vertex {j}': F for label, F in region.items()})
        return blocks
    blocks.update(_region_blocks(m.A @ W + m.B @ X, W, m.E, m.C, gamma, alpha, theta, rho))
    if robust == 'paper':
        for j, (A_j, B_j) in enumerate(vertices, start=1):
            blocks[f'(38) vertex {j}'] = A_j @ W + B_j @ X + W @ A_j.T + X.T @ B_j.T
    return blocks


def _region_blocks(M, W, E, C, gamma, alpha, theta, rho):
    """(36b)-(36e) for M = A W + B X: decay, conic sector, disk, bounded-real lemma."""
    sin_t, cos_t = math.sin(theta), math.cos(theta)
    g = cp.reshape(gamma, (1, 1), order='C')
    zero = np.zeros((1, 1))
    return {
        '(36b) decay': M + M.T + 2 * alpha * W,
        '(36c) sector': cp.bmat([[sin_t * (M + M.T), cos_t * (M - M.T)],
                                 [cos_t * (M.T - M), sin_t * (M + M.T)]]),
        '(36d) disk': cp.bmat([[-rho * W, M.T],
                               [M, -rho * W]]),
        '(36e) L2 gain': cp.bmat([[M + M.T, E, W @ C.T],
                                  [E.T, -g, zero],
                                  [C @ W, zero, -g]]),
    }


def _prop3_checks(blocks, model, K, gamma, alpha, theta, rho, robust, settings):
    """Every check of Proposition 3 on the returned solution, as a list of :class:`Prop3Check`."""
    checks = []
    for label, F in blocks.items():
        value = np.asarray(F.value, dtype=float)
        sym = 0.5 * (value + value.T)
        asym = float(np.linalg.norm(value - value.T, 2))
        lam_max = float(np.max(np.linalg.eigvalsh(sym)))
        scale = max(1.0, float(np.linalg.norm(sym, 2)))
        # an asymmetric block would mean a mis-written LMI (cvxpy constrains the symmetric part only)
        checks.append(Prop3Check(f'lmi {label}', lam_max + asym, settings.lmi_residual_tol * scale, '<='))

    vertices = model.vertices(settings.a22_spread, settings.b2_spread)
    certified = [('', model.A, model.B)]
    if robust == 'full':
        certified += [(f' @ vertex {j}', A_j, B_j) for j, (A_j, B_j) in enumerate(vertices, start=1)]
    tol = settings.region_tol
    for suffix, A, B in certified:
        poles = np.linalg.eigvals(A + B @ K)
        radius = np.abs(poles)
        damping = np.where(radius > 0.0, -poles.real / np.where(radius > 0.0, radius, 1.0), -np.inf)
        checks.append(Prop3Check(f'decay{suffix}', float(np.max(poles.real)), -alpha + tol, '<='))
        checks.append(Prop3Check(f'disk{suffix}', float(np.max(radius)), rho + tol, '<='))
        checks.append(Prop3Check(f'damping{suffix}', float(np.min(damping)), math.cos(theta) - tol, '>='))
        vertex_model = ErrorModel(A=A, B=B, E=model.E, C=model.C, a22=float(A[1, 1]), b2=float(B[1, 0]),
                                  E2=model.E2)
        closed = hinf_norm_closed_form(vertex_model, K)
        numerical = hinf_norm_numerical(A + B @ K, model.E, model.C)
        limit = gamma * (1.0 + settings.hinf_tol)
        checks.append(Prop3Check(f'hinf closed form{suffix}', closed, limit, '<='))
        checks.append(Prop3Check(f'hinf numerical{suffix}', numerical, limit, '<='))
        checks.append(Prop3Check(f'hinf agreement{suffix}', abs(numerical - closed) / closed
                                 if math.isfinite(closed) else math.inf, settings.hinf_tol, '<='))
    worst = max(float(np.max(np.linalg.eigvals(A_j + B_j @ K).real)) for A_j, B_j in vertices)
    checks.append(Prop3Check('vertices hurwitz', worst, 0.0, '<'))
    return checks


def hinf_norm_closed_form(model, K):
    """True H∞ norm of (A + BK, E, C) for the structure of (34), (37): E2 / (−(a22 + b2 k_d)).

    Parameters
    ----------
    model : ErrorModel
    K : array_like, shape (1, 2) or (2,)

    Returns
    -------
    float
        rad/s per N m; ``inf`` when the closed loop is not Hurwitz.

    Notes
    -----
    The transfer function w → e_ω is E2 s / (s² + c s + ω0²) with c = −(a22 + b2 k_d) and
    ω0² = −b2 k_p. Its modulus E2 / sqrt((ω0²/ω − ω)² + c²) peaks at ω = ω0 with E2/c, whatever the
    damping.
    """
    k_p, k_d = np.ravel(K)
    c = -(model.a22 + model.b2 * k_d)
    if c <= 0.0 or -model.b2 * k_p < 0.0:
        return math.inf
    return float(model.E2 / c)


def hinf_norm_numerical(A_cl, E, C, rel_tol=1e-10):
    """H∞ norm of the SISO system (A_cl, E, C, 0) by Hamiltonian bisection (Boyd-Balakrishnan).

    Parameters
    ----------
    A_cl : ndarray (n, n)
    E : ndarray (n, 1)
    C : ndarray (1, n)
    rel_tol : float
        Relative accuracy of the result.

    Returns
    -------
    float
        ``inf`` for a non-Hurwitz A_cl.

    Notes
    -----
    γ exceeds the norm iff the Hamiltonian [[A, E Eᵀ/γ], [−Cᵀ C/γ, −Aᵀ]] has no eigenvalue on the
    imaginary axis. The lower bound is raised to the largest gain at the midpoints between the
    crossing frequencies until no crossing is left at (1 + 2 rel_tol) times it. Independent of the
    closed form, so it cross-checks the model structure.
    """
    A_cl = np.asarray(A_cl, dtype=float)
    n = A_cl.shape[0]
    poles = np.linalg.eigvals(A_cl)
    if np.max(poles.real) >= 0.0:
        return math.inf

    def gain(omega):
        return float(abs((C @ np.linalg.solve(1j * omega * np.eye(n) - A_cl, E))[0, 0]))

    lower = max(gain(w) for w in [0.0, *np.abs(poles), *np.abs(poles.imag)])
    for _ in range(100):
        trial = (1.0 + 2.0 * rel_tol) * lower
        H = np.block([[A_cl, E @ E.T / trial], [-C.T @ C / trial, -A_cl.T]])
        ev = np.linalg.eigvals(H)
        on_axis = np.sort(ev.imag[np.abs(ev.real) <= 1e-9 * np.maximum(1.0, np.abs(ev))])
        if on_axis.size < 2:
            return lower
        mids = 0.5 * (on_axis[:-1] + on_axis[1:])
        new = max(gain(abs(w)) for w in mids)
        if new <= lower:
            return lower
        lower = new
    return lower


# ------------------------------------------------------------------------------------------------
# sweeps and derived analyses
# ------------------------------------------------------------------------------------------------
def operating_point_designs(params, *, settings=None, robust=None):
    """Certified designs of the operating points (Fig. 10) of the settings, in their order (list of PdDesign)."""
    settings = default_lmi_settings() if settings is None else settings
    return [design_pd_gains(params, alpha, theta, settings=settings, robust=robust)
            for alpha, theta in settings.operating_points]


def tradeoff_curve(params, theta_sector, alphas, *, settings=None, robust=None, model=None):
    """Trade-off γ*(α) of Fig. 10 (right): one design per α at fixed ϑ.

    Parameters
    ----------
    params : BarrierParams
    theta_sector : float
        Sector half-angle ϑ, rad.
    alphas : iterable of float
        Decay rates, rad/s, each in [0, ρ).
    settings, robust, model
        As for :func:`design_pd_gains`.

    Returns
    -------
    list of PdDesign or None
        None where no certified design exists (:class:`LmiDesignError`), e.g. beyond the feasibility
        limit of the 'full' variant.

    Raises
    ------
    ConfigError
        For an α outside [0, ρ) or a ϑ outside (0, π/2].
    """
    settings = default_lmi_settings() if settings is None else settings
    curve = []
    for alpha in alphas:
        try:
            curve.append(design_pd_gains(params, alpha, theta_sector, settings=settings, robust=robust,
                                         model=model))
        except LmiDesignError:
            curve.append(None)
    return curve


def tradeoff_curves(params, *, settings=None, robust=None):
    """Every trade-off curve of the settings (Fig. 10): ``{theta_sector: [PdDesign or None, ...]}``.

    The α grids are those of ``settings.tradeoff`` (docs/evaluation.md, Fig. 10); see :func:`tradeoff_curve`.
    """
    settings = default_lmi_settings() if settings is None else settings
    return {grid.theta_sector: tradeoff_curve(params, grid.theta_sector, grid.alpha_decay, settings=settings,
                                              robust=robust)
            for grid in settings.tradeoff}


def max_feasible_alpha_decay(params, theta_sector, *, lo, hi, tol=1e-3, settings=None, robust=None):
    """Largest α in [lo, hi] with a certified design, by bisection (feasibility limit of the ``full`` variant).

    Parameters
    ----------
    params : BarrierParams
    theta_sector : float
        Sector half-angle ϑ, rad.
    lo, hi : float
        Bracket, rad/s; a certified design must exist at ``lo``.
    tol : float
        Width of the final bracket, rad/s.
    settings, robust
        As for :func:`design_pd_gains`.

    Returns
    -------
    float
        ``hi`` if it is feasible, else the feasible end of a bracket of width ≤ tol around the limit.

    Raises
    ------
    LmiDesignError
        If no certified design exists at ``lo``.

    Notes
    -----
    Assumes feasibility is monotone in α (the region shrinks as α grows), which holds for (36).
    """
    def feasible(alpha):
        try:
            design_pd_gains(params, alpha, theta_sector, settings=settings, robust=robust)
            return True
        except LmiDesignError:
            return False

    design_pd_gains(params, lo, theta_sector, settings=settings, robust=robust)
    if feasible(hi):
        return float(hi)
    lo, hi = float(lo), float(hi)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if feasible(mid) else (lo, mid)
    return lo


@dataclass(frozen=True)
class DiscreteMargins:
    """Sampled-data sanity figures of a PD gain (not in the paper).

    Attributes
    ----------
    spectral_radius : float
        ρ(Ad + Bd K), ZOH of the reduced model (34).
    spectral_radius_delayed : float
        ρ([[Ad, Bd], [K, 0]]): the command computed at kT is applied over the next period.
    gain_margin_delayed : float
        The factor κ at which ρ([[Ad, Bd], [κ K, 0]]) reaches 1 (nearest to κ = 1, bisection).
    """

    spectral_radius: float
    spectral_radius_delayed: float
    gain_margin_delayed: float


def discrete_margins(params, K, T=None):
    """Spectral radii and delayed-loop gain margin of u = K e at the sampling period T.

    Parameters
    ----------
    params : BarrierParams
    K : array_like, shape (1, 2) or (2,)
        [k_p, k_d], V/rad and V s/rad.
    T : float, optional
        Sampling period, s; defaults to ``params.T`` (10 ms).

    Returns
    -------
    DiscreteMargins

    Notes
    -----
    Ad, Bd are the zero-order-hold discretisation of (A, B) of (34). With a one-sample delay the
    state is [e_k, u_k] and u_{k+1} = κ K e_k. The gain margin is found by scanning κ away from 1
    (factor 1.02) until the stability of the delayed loop changes, then bisecting; it is above 1 when
    the loop is stable at κ = 1. Why it matters: large-α designs lose margin to the delay (S8-S10, docs/evaluation.md).
    """
    T = params.T if T is None else cv.number(T, 'T', lo=0.0, lo_open=True, unit='s')
    K = np.atleast_2d(np.asarray(K, dtype=float))
    model = error_model(params)
    block = scipy.linalg.expm(np.block([[model.A, model.B], [np.zeros((1, 3))]]) * T)
    Ad, Bd = block[:2, :2], block[:2, 2:]

    def radius(kappa):
        delayed = np.block([[Ad, Bd], [kappa * K, np.zeros((1, 1))]])
        return float(np.max(np.abs(np.linalg.eigvals(delayed))))

    stable_at_one = radius(1.0) < 1.0
    step = 1.02 if stable_at_one else 1.0 / 1.02
    inside, outside = 1.0, 1.0
    while (radius(outside) < 1.0) == stable_at_one:
        inside, outside = outside, outside * step
        if outside > 1e4 or outside < 1e-6:
            return DiscreteMargins(float(np.max(np.abs(np.linalg.eigvals(Ad + Bd @ K)))), radius(1.0),
                                   math.inf if stable_at_one else 0.0)
    stable, unstable = (inside, outside) if stable_at_one else (outside, inside)
    for _ in range(60):
        mid = 0.5 * (stable + unstable)
        if radius(mid) < 1.0:
            stable = mid
        else:
            unstable = mid
    return DiscreteMargins(spectral_radius=float(np.max(np.abs(np.linalg.eigvals(Ad + Bd @ K)))),
                           spectral_radius_delayed=radius(1.0), gain_margin_delayed=0.5 * (stable + unstable))


# ------------------------------------------------------------------------------------------------
# Fig. 10
# ------------------------------------------------------------------------------------------------
def _sector_label(theta):
    n = math.pi / theta
    return f'ϑ = π/{round(n)}' if abs(n - round(n)) < 1e-9 else f'ϑ = {math.degrees(theta):.1f}°'


def plot_tradeoff(curves, path, *, highlight=()):
    """Fig. 10 (right) as a PNG: γ*(α) and the true H∞ norm per ϑ, and the gains k_p, k_d.

    Parameters
    ----------
    curves : mapping or iterable of lists of PdDesign or None
        One list per ϑ (from :func:`tradeoff_curve`); None entries are skipped.
    path : str or pathlib.Path
        Output file (PNG).
    highlight : iterable of PdDesign
        Operating points drawn as dots (the paper's "coloured dots").

    Returns
    -------
    pathlib.Path
        ``path``.

    Notes
    -----
    The certified bound γ* rises with α while the true H∞ norm falls: the price of a faster decay is
    paid in the certificate (and in delay robustness, :func:`discrete_margins`), not in the nominal disturbance gain.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    curves = list(curves.values()) if isinstance(curves, Mapping) else list(curves)
    fig = Figure(figsize=(11.0, 4.2))
    FigureCanvasAgg(fig)
    ax_g, ax_k = fig.subplots(1, 2)
    ax_kd = ax_k.twinx()
    colours = ['tab:blue', 'tab:orange', 'tab:green', 'tab:red', 'tab:purple']
    for i, curve in enumerate(curves):
        designs = [d for d in curve if d is not None]
        if not designs:
            continue
        colour = colours[i % len(colours)]
        label = _sector_label(designs[0].theta_sector)
        alpha = [d.alpha_decay for d in designs]
        ax_g.plot(alpha, [d.gamma for d in designs], '-o', ms=3, color=colour, label=f'γ*  {label}')
        ax_g.plot(alpha, [d.hinf_norm for d in designs], '--', color=colour, label=f'true H∞  {label}')
        ax_k.plot(alpha, [d.k_p for d in designs], '-o', ms=3, color=colour, label=f'k_p  {label}')
        ax_kd.plot(alpha, [d.k_d for d in designs], ':s', ms=3, color=colour, label=f'k_d  {label}')
    for d in highlight:
        ax_g.plot([d.alpha_decay], [d.gamma], 'o', ms=8, mfc='none', mec='k', mew=1.5)
    ax_g.set_xlabel('α  [rad/s]')
    ax_g.set_ylabel('L2 gain w → e_ω  [rad/s per N m]')
    ax_g.set_title('certified γ*(α) and true H∞ norm')
    ax_g.grid(True, alpha=0.3)
    ax_g.legend(fontsize=8)
    ax_k.set_xlabel('α  [rad/s]')
    ax_k.set_ylabel('k_p  [V/rad]')
    ax_kd.set_ylabel('k_d  [V s/rad]')
    ax_k.set_title('PD gains')
    ax_k.grid(True, alpha=0.3)
    lines = ax_k.get_legend_handles_labels()
    lines_d = ax_kd.get_legend_handles_labels()
    ax_k.legend(lines[0] + lines_d[0], lines[1] + lines_d[1], fontsize=8, loc='upper left')
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path
