"""Reference and feed-forward of the opening manoeuvre: the optimal control problem (27)-(30), paper Sec. VI-A.

The paper plans the opening offline with MATMPC: a speed reference r = x3*, the motor angle x2* and
the feed-forward u_ff = u* come out of one OCP on the averaged model (9) with the driver assumed
exactly linearised (u_a := u). Here the same problem is transcribed by multiple shooting (as in the paper:
N = 500 intervals of T_s = 0.01 s, RK4) with CasADi and solved by IPOPT:

* state z = [i_a, θ_m, ω_m, u] (A, rad, rad/s, V), control v = du/dt (V/s), slack ε (A) of the
  soft current floor (26);
* cost (28)-(29) without the T_s factor: (27a) is an integral, but MATMPC sums the stage costs;
* constraints (30): the voltage band of (16) shrunk by 5 % on each side, the current window, the
  speed range that keeps arcsin(e/V̂) real, and (default) the end stop θ ≤ θ_f. The last two are not in
  the paper; without the end stop the optimum runs 10.8 mrad past θ_f = π/2.

The NLP is built once per transcription (N, M, solver options) in :class:`ReferenceOcp`; the model
parameters, weights, T_s and margins enter as NLP parameters and the bounds are solve-time inputs, so
a parameter sweep, a weight change or the paper variant re-solve without rebuilding. IPOPT works on
variables divided by nominal magnitudes (settings ``scaling``), which cuts its iterations by a
quarter to a half without moving the optimum. With a C compiler the NLP functions are compiled once
to a shared library, cached on disk under a key of the structure only (N, M, this module's source,
compiler, flags, CasADi version; :func:`_compiled_library`), so a new parameter set loads it in
milliseconds. The constraint Jacobian and the Lagrangian Hessian of the compiled NLP are written out
per shooting interval (forward sensitivities and the second-order adjoint of the RK4 sub-steps,
:func:`_nlp_functions`): the same numbers as CasADi's generic derivatives, for a quarter of the
evaluation time.

Run ``python -m robust_control_ros.barrier.ocp`` for the build and solve times of both variants.
"""
import dataclasses
import hashlib
import math
import os
import platform
import shutil
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.barrier import driver, mechanism
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

__all__ = ['SUCCESS_STATUSES', 'MU_STRATEGIES', 'MODEL_FIELDS', 'STATE_NAMES', 'OcpError', 'OcpSettings',
           'load_ocp_settings', 'default_ocp_settings', 'symbolic_load_torque_and_damping', 'symbolic_voltage_limits',
           'symbolic_state_derivative', 'initial_guess', 'OcpResult', 'ReferenceOcp', 'reference_ocp',
           'solve_reference_ocp']

#: IPOPT return statuses accepted as a solution (anything else raises :class:`OcpError`).
SUCCESS_STATUSES = ('Solve_Succeeded', 'Solved_To_Acceptable_Level')
MU_STRATEGIES = ('adaptive', 'monotone')

#: Model quantities the NLP takes as parameters, as attributes of
#: :class:`~robust_control_ros.barrier.params.BarrierParams` (derived ones included).
MODEL_FIELDS = ('R_a', 'L_a', 'k_t', 'N_g', 'eta', 'J_tot', 'b_mg', 'tau_c', 'omega_eps', 'k_s', 'l_s0', 's0',
                'l_l', 'd', 'beta', 'phi', 'b_s', 'G', 'V_hat', 'theta_f')
#: Settings that enter the NLP as parameters as well (no rebuild when they change).
_SETTING_FIELDS = ('Ts', 'W1', 'W2', 'W3', 'W4', 'Wf1', 'Wf2', 'voltage_margin', 'stage_factor',
                   'scale_i_a', 'scale_theta_m', 'scale_omega_m', 'scale_u', 'scale_v')
#: Names of the state components, in the order of z.
STATE_NAMES = ('i_a', 'theta_m', 'omega_m', 'u')


class OcpError(RuntimeError):
    """IPOPT did not solve the reference OCP.

    Attributes
    ----------
    status : str
        IPOPT's return status, e.g. ``'Maximum_Iterations_Exceeded'``, ``'Infeasible_Problem_Detected'``.
    iterations : int
    result : OcpResult
        The last iterate, for diagnosis (``success`` is False).
    """

    def __init__(self, status, iterations, result=None):
        self.status = status
        self.iterations = iterations
        self.result = result
        super().__init__(f'reference OCP not solved: IPOPT status {status} after {iterations} iterations')


# --------------------------------------------------------------------------------------------- settings

@dataclass(frozen=True)
class OcpSettings:
    """Transcription, cost, constraint and solver settings of the reference OCP (paper Sec. VI-A).

    The values live in the ``ocp:`` section of ``config/barrier/design.yaml``; there are no defaults
    in code. Direct construction (and :func:`dataclasses.replace`) checks every range too.

    Attributes
    ----------
    N : int
        Number of shooting intervals (500 in the paper).
    Ts : float
        Shooting interval, s; the reference comes out on the grid t_k = k Ts.
    M : int
        RK4 sub-steps per interval. One RK4 step of 10 ms is unstable for the electrical pole −R_a/L_a
        (h R_a/L_a = 10 > 2.785, the real-axis limit of RK4), hence several.
    W : tuple of 4 float
        Stage weights on i_a (1/A²), θ − θ_f (1/rad², bar angle), v (s²/V²) and ε (1/A²) ((28)-(29)).
    Wf : tuple of 2 float
        Terminal weights on i_a and θ − θ_f (29).
    stage_cost_times_Ts : bool
        Multiply the stage sum by Ts (the integral of (27a)) instead of the MATMPC sum.
    voltage_margin : float
        μ/(ū_a,M − ū_a,m): fraction of the voltage band (16) kept free on each side (μ of (26)).
    current_max_fraction, current_floor_fraction, slack_max_fraction : float
        i_a ≤ f_max i_aM; i_a ≥ f_floor i_aM − ε from k = 1 (i_a(0) = 0); 0 ≤ ε ≤ f_slack i_aM ((26)).
    speed_max_fraction : float
        0 ≤ ω_m ≤ f V̂/k_t (not in the paper; keeps arcsin(e/V̂) real).
    theta_ub : bool
        Impose the end stop N_g θ_m ≤ θ_f (default; not in the paper); False is the paper variant.
    scale_state : tuple of 4 float
        Nominal magnitudes of i_a (A), θ_m (rad), ω_m (rad/s) and u (V): IPOPT works on z/scale and
        on dynamics defects divided by the same scales. Conditioning only; the optimum is the same.
    scale_v : float
        Nominal magnitude of v, V/s.
    guess_ramp_time, guess_current, guess_voltage_offset : float
        Initial guess: smoothstep θ over ``guess_ramp_time`` s, i_a = ``guess_current`` A,
        u = k_t ω + R_a i_guess + ``guess_voltage_offset`` V.
    ipopt_tol, ipopt_mu_strategy, ipopt_max_iter, ipopt_print_level
        IPOPT options ``tol``, ``mu_strategy``, ``max_iter``, ``print_level``.
    warm_start_bound_push, warm_start_mu_init : float
        IPOPT's ``warm_start_{bound,slack_bound,mult_bound}_push`` and ``mu_init`` for a warm start.
    codegen : bool
        Compile the NLP functions with the system C compiler (fallback: CasADi's virtual machine).
    codegen_compiler : str
        Compiler executable (looked up on PATH).
    codegen_flags : tuple of str
        Compiler flags added to ``-fPIC -shared``.
    codegen_timeout : float
        Longest compilation waited for, s.
    codegen_cache_dir : str or None
        Directory of the compiled libraries; None: ``$XDG_CACHE_HOME/robust_control_ros/ocp``
        (``~/.cache/robust_control_ros/ocp`` without that variable).
    """

    N: int
    Ts: float
    M: int
    W: tuple
    Wf: tuple
    stage_cost_times_Ts: bool
    voltage_margin: float
    current_max_fraction: float
    current_floor_fraction: float
    slack_max_fraction: float
    speed_max_fraction: float
    theta_ub: bool
    scale_state: tuple
    scale_v: float
    guess_ramp_time: float
    guess_current: float
    guess_voltage_offset: float
    ipopt_tol: float
    ipopt_mu_strategy: str
    ipopt_max_iter: int
    ipopt_print_level: int
    warm_start_bound_push: float
    warm_start_mu_init: float
    codegen: bool
    codegen_compiler: str
    codegen_flags: tuple
    codegen_timeout: float
    codegen_cache_dir: str

    def __post_init__(self):
        values = _checked_settings({f.name: getattr(self, f.name) for f in dataclasses.fields(self)},
                                   {name: f'OcpSettings.{name}' for name in _FIELD_PATHS})
        for name, value in values.items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_mapping(cls, mapping, where='ocp'):
        """Settings from the ``ocp:`` section of a design file.

        Parameters
        ----------
        mapping : dict
            The section's content: every key of ``config/barrier/design.yaml``'s ``ocp:`` section,
            with the sub-sections ``scaling``, ``initial_guess``, ``ipopt`` and ``codegen``. Numbers may be
            arithmetic strings (``"1/100"``).
        where : str
            Prefix of the field names in error messages.

        Returns
        -------
        OcpSettings

        Raises
        ------
        ConfigError
            Naming ``f'{where}.<key>'`` (e.g. ``ocp.ipopt.tol``) for a missing or unknown key, a
            value of the wrong type or outside its range (the message states the range), or a
            current floor not below the current maximum.
        """
        raw = {}
        cv.section(mapping, where, required=_TOP_KEYS + list(_SUBSECTIONS))
        for sub, keys in _SUBSECTIONS.items():
            cv.section(mapping[sub], f'{where}.{sub}', required=keys)
        for name, path in _FIELD_PATHS.items():
            node = mapping
            for part in path:
                node = node[part]
            raw[name] = node
        checked = _checked_settings(raw, {name: f'{where}.' + '.'.join(path) for name, path in _FIELD_PATHS.items()})
        return cls(**checked)

    def _structure(self):
        """What the built solver depends on; everything else is a parameter or a bound."""
        return (self.N, self.M, self.ipopt_tol, self.ipopt_mu_strategy, self.ipopt_max_iter, self.ipopt_print_level,
                self.warm_start_bound_push, self.warm_start_mu_init, self.codegen, self.codegen_compiler,
                self.codegen_flags, self.codegen_cache_dir)


#: Dataclass field -> key path in the ``ocp:`` section.
_FIELD_PATHS = {
    'N': ('N',), 'Ts': ('Ts',), 'M': ('M',), 'W': ('W',), 'Wf': ('Wf',),
    'stage_cost_times_Ts': ('stage_cost_times_Ts',), 'voltage_margin': ('voltage_margin',),
    'current_max_fraction': ('current_max_fraction',), 'current_floor_fraction': ('current_floor_fraction',),
    'slack_max_fraction': ('slack_max_fraction',), 'speed_max_fraction': ('speed_max_fraction',),
    'theta_ub': ('theta_ub',), 'scale_state': ('scaling', 'state'), 'scale_v': ('scaling', 'v'),
    'guess_ramp_time': ('initial_guess', 'ramp_time'), 'guess_current': ('initial_guess', 'current'),
    'guess_voltage_offset': ('initial_guess', 'voltage_offset'),
    'ipopt_tol': ('ipopt', 'tol'), 'ipopt_mu_strategy': ('ipopt', 'mu_strategy'),
    'ipopt_max_iter': ('ipopt', 'max_iter'), 'ipopt_print_level': ('ipopt', 'print_level'),
    'warm_start_bound_push': ('ipopt', 'warm_start_bound_push'), 'warm_start_mu_init': ('ipopt', 'warm_start_mu_init'),
    'codegen': ('codegen', 'enabled'), 'codegen_compiler': ('codegen', 'compiler'),
    'codegen_flags': ('codegen', 'flags'), 'codegen_timeout': ('codegen', 'timeout'),
    'codegen_cache_dir': ('codegen', 'cache_dir'),
}
_TOP_KEYS = [path[0] for path in _FIELD_PATHS.values() if len(path) == 1]
_SUBSECTIONS = {sub: [path[1] for path in _FIELD_PATHS.values() if path[0] == sub and len(path) == 2]
                for sub in ('scaling', 'initial_guess', 'ipopt', 'codegen')}


def _numbers(value, field, n, what, lo_open=False):
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(field, f'must be a list of {n} {what}, got {value!r}')
    return tuple(cv.number(w, f'{field}[{j}]', lo=0.0, lo_open=lo_open) for j, w in enumerate(value))


def _checked_settings(raw, fields):
    """Every settings value parsed and range-checked; ``fields`` maps names to error-message names."""
    f = fields
    out = {
        'N': cv.integer(raw['N'], f['N'], lo=1, hi=100000),
        'Ts': cv.number(raw['Ts'], f['Ts'], lo=0.0, hi=10.0, lo_open=True, unit='s'),
        'M': cv.integer(raw['M'], f['M'], lo=1, hi=1000),
        'W': _numbers(raw['W'], f['W'], 4, 'weights >= 0'),
        'Wf': _numbers(raw['Wf'], f['Wf'], 2, 'weights >= 0'),
        'stage_cost_times_Ts': cv.flag(raw['stage_cost_times_Ts'], f['stage_cost_times_Ts']),
        'voltage_margin': cv.number(raw['voltage_margin'], f['voltage_margin'], lo=0.0, hi=0.5, hi_open=True),
        'current_max_fraction': cv.number(raw['current_max_fraction'], f['current_max_fraction'], lo=0.0, hi=1.0,
                                          lo_open=True),
        'current_floor_fraction': cv.number(raw['current_floor_fraction'], f['current_floor_fraction'], lo=0.0,
                                            hi=1.0, hi_open=True),
        'slack_max_fraction': cv.number(raw['slack_max_fraction'], f['slack_max_fraction'], lo=0.0, hi=1.0),
        'speed_max_fraction': cv.number(raw['speed_max_fraction'], f['speed_max_fraction'], lo=0.0, hi=1.0,
                                        lo_open=True, hi_open=True),
        'theta_ub': cv.flag(raw['theta_ub'], f['theta_ub']),
        'scale_state': _numbers(raw['scale_state'], f['scale_state'], 4, 'scales > 0', lo_open=True),
        'scale_v': cv.number(raw['scale_v'], f['scale_v'], lo=0.0, lo_open=True, unit='V/s'),
        'guess_ramp_time': cv.number(raw['guess_ramp_time'], f['guess_ramp_time'], lo=0.0, hi=3600.0,
                                     lo_open=True, unit='s'),
        'guess_current': cv.number(raw['guess_current'], f['guess_current'], lo=0.0, hi=1000.0, unit='A'),
        'guess_voltage_offset': cv.number(raw['guess_voltage_offset'], f['guess_voltage_offset'], lo=-1000.0,
                                          hi=1000.0, unit='V'),
        'ipopt_tol': cv.number(raw['ipopt_tol'], f['ipopt_tol'], lo=0.0, hi=1.0, lo_open=True),
        'ipopt_mu_strategy': cv.choice(raw['ipopt_mu_strategy'], f['ipopt_mu_strategy'], MU_STRATEGIES),
        'ipopt_max_iter': cv.integer(raw['ipopt_max_iter'], f['ipopt_max_iter'], lo=0, hi=1000000),
        'ipopt_print_level': cv.integer(raw['ipopt_print_level'], f['ipopt_print_level'], lo=0, hi=12),
        'warm_start_bound_push': cv.number(raw['warm_start_bound_push'], f['warm_start_bound_push'], lo=0.0,
                                           hi=0.5, lo_open=True),
        'warm_start_mu_init': cv.number(raw['warm_start_mu_init'], f['warm_start_mu_init'], lo=0.0, hi=1.0,
                                        lo_open=True),
        'codegen': cv.flag(raw['codegen'], f['codegen']),
        'codegen_timeout': cv.number(raw['codegen_timeout'], f['codegen_timeout'], lo=0.0, hi=86400.0,
                                     lo_open=True, unit='s'),
    }
    compiler = raw['codegen_compiler']
    if not isinstance(compiler, str) or not compiler.strip():
        raise ConfigError(f['codegen_compiler'], f'must be the name or path of a C compiler, got {compiler!r}')
    out['codegen_compiler'] = compiler.strip()
    flags = raw['codegen_flags']
    if not isinstance(flags, (list, tuple)) or not all(isinstance(x, str) and x.strip() for x in flags):
        raise ConfigError(f['codegen_flags'], f'must be a list of compiler flags (strings), got {flags!r}')
    out['codegen_flags'] = tuple(x.strip() for x in flags)
    cache_dir = raw['codegen_cache_dir']
    if cache_dir is not None and not (isinstance(cache_dir, (str, os.PathLike)) and str(cache_dir).strip()):
        raise ConfigError(f['codegen_cache_dir'], f'must be a directory path or null, got {cache_dir!r}')
    out['codegen_cache_dir'] = None if cache_dir is None else str(cache_dir)
    if out['current_floor_fraction'] >= out['current_max_fraction']:
        raise ConfigError(f['current_floor_fraction'],
                          f'must be below current_max_fraction ({out["current_max_fraction"]:g}), '
                          f'got {out["current_floor_fraction"]:g}')
    return out


def load_ocp_settings(path, where='ocp'):
    """Read the ``ocp:`` section of a design file (other sections, e.g. ``lmi:``, are not looked at).

    Raises
    ------
    ConfigError
        For a missing file, invalid YAML, a missing ``ocp`` section or any error of
        :meth:`OcpSettings.from_mapping`.
    """
    return OcpSettings.from_mapping(cv.read_yaml_file(path, where, section='ocp'), where=where)


def default_ocp_settings():
    """The OCP settings from ``config/barrier/design.yaml``."""
    return load_ocp_settings(config_path('barrier', 'design.yaml'))


# --------------------------------------------------------------------------------------------- model

def symbolic_load_torque_and_damping(p, theta_bar):
    """Bar load torque τ_r(θ) (N m, (4b) corrected) and motor-side damping b_tot(θ) (N m s/rad, (8)).

    Parameters
    ----------
    p : BarrierParams or namespace of CasADi symbols
        Needs the attributes of :data:`MODEL_FIELDS`.
    theta_bar : float or casadi.SX / MX
        Bar angle θ, rad.

    Notes
    -----
    The equations of :mod:`~robust_control_ros.barrier.mechanism` (paper Sec. III-B), written with CasADi
    operations because those functions convert their argument to a float array: γ = β − φ + π − θ,
    l_s = √(d² + l_ℓ² − 2 d l_ℓ cos γ), h = l_ℓ d sin γ / l_s, s = l_s0 − l_s + s0,
    τ_r = k_s s h + G cos θ, b_tot = b_mg + b_s h² N_g²/η. Tests check them against that module.
    """
    gamma = p.beta - p.phi + math.pi - theta_bar
    l_s = ca.sqrt(p.d ** 2 + p.l_l ** 2 - 2.0 * p.d * p.l_l * ca.cos(gamma))
    h = p.l_l * p.d * ca.sin(gamma) / l_s
    s = p.l_s0 - l_s + p.s0
    tau_r = p.k_s * s * h + p.G * ca.cos(theta_bar)
    b_tot = p.b_mg + p.b_s * h ** 2 * p.N_g ** 2 / p.eta
    return tau_r, b_tot


def symbolic_voltage_limits(e, V_hat):
    """Extreme average voltages (ū_a,m(e), ū_a,M(e)) of the driver, V (15)-(16), in CasADi operations.

    Same equations as :func:`driver.voltage_min` / :func:`driver.voltage_max`: δ_m = arcsin(e/V̂)/π,
    ū_a,m = V̂[(1 − δ_m) sin πδ_m + (1 − cos πδ_m)/π], ū_a,M = V̂[δ_m sin πδ_m + (1 + cos πδ_m)/π].
    Valid for e ∈ [0, V̂]; the OCP keeps e ≤ 0.95 V̂ through the speed bound.
    """
    dm = ca.asin(e / V_hat) / math.pi
    s, c = ca.sin(math.pi * dm), ca.cos(math.pi * dm)
    return V_hat * ((1.0 - dm) * s + (1.0 - c) / math.pi), V_hat * (dm * s + (1.0 + c) / math.pi)


def symbolic_state_derivative(p, z, v):
    """Right-hand side of the OCP model dz/dt, z = [i_a, θ_m, ω_m, u], v = du/dt ((9) and (27b)).

    Eq. (9) with u_a := u (the feedback linearisation taken as exact), τ_w = 0 and the Coulomb term
    τ_c tanh(ω_m/ω_ε) in place of τ_c sign(ω_m) of (6), which has no value at ω_m = 0; no projection
    i_a ≥ 0, the current floor keeps i_a positive. The input integrator du/dt = v is the paper's dynamic
    augmentation that keeps u continuous.
    """
    i_a, theta_m, omega_m, u = z[0], z[1], z[2], z[3]
    tau_r, b_tot = symbolic_load_torque_and_damping(p, p.N_g * theta_m)
    di = (-p.R_a * i_a - p.k_t * omega_m + u) / p.L_a
    tau_load = tau_r * p.N_g / p.eta + p.tau_c * ca.tanh(omega_m / p.omega_eps)
    domega = (p.k_t * i_a - b_tot * omega_m - tau_load) / p.J_tot
    return ca.vertcat(di, omega_m, domega, v)


def _rk4_step(p, z, v, h):
    k1 = symbolic_state_derivative(p, z, v)
    k2 = symbolic_state_derivative(p, z + 0.5 * h * k1, v)
    k3 = symbolic_state_derivative(p, z + 0.5 * h * k2, v)
    k4 = symbolic_state_derivative(p, z + h * k3, v)
    return z + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _parameter_symbols():
    """The NLP parameter vector (SX) and a namespace with one attribute per entry."""
    names = MODEL_FIELDS + _SETTING_FIELDS
    P = ca.SX.sym('P', len(names))
    return P, SimpleNamespace(**dict(zip(names, ca.vertsplit(P))))


def _named_parameters(P):
    """Namespace with one attribute per entry of the MX parameter vector P (order of :func:`_parameter_symbols`)."""
    return SimpleNamespace(**dict(zip(MODEL_FIELDS + _SETTING_FIELDS, ca.vertsplit(P))))


def _parameter_values(params, settings):
    """Numeric NLP parameter vector in the order of :func:`_parameter_symbols`."""
    model = [float(getattr(params, name)) for name in MODEL_FIELDS]
    W, Wf = settings.W, settings.Wf
    extra = [settings.Ts, *W, *Wf, settings.voltage_margin, settings.Ts if settings.stage_cost_times_Ts else 1.0,
             *settings.scale_state, settings.scale_v]
    return np.array(model + [float(x) for x in extra])


def _interval_map(N, M, unrolled):
    """Φ mapped over the N intervals: z_{k+1} = Φ(z_k, v_k; P), M RK4 steps of Ts/M.

    ``unrolled``: Φ is one SX function with the M steps inlined (fastest in the virtual machine).
    Otherwise Φ is an MX function calling one SX RK4 step M times: the generated C code then holds
    the step and its derivatives once instead of M times, which compiles in seconds instead of a
    minute and runs as fast.
    """
    P, q = _parameter_symbols()
    z, v = ca.SX.sym('z', 4), ca.SX.sym('v')
    h = q.Ts / M
    if unrolled:
        zk = z
        for _ in range(M):
            zk = _rk4_step(q, zk, v, h)
        phi = ca.Function('Phi', [z, v, P], [zk])
    else:
        step = ca.Function('rk4_step', [z, v, P], [_rk4_step(q, z, v, h)])
        zm, vm, Pm = ca.MX.sym('z', 4), ca.MX.sym('v'), ca.MX.sym('P', P.shape[0])
        zk = zm
        for _ in range(M):
            zk = step(zk, vm, Pm)
        phi = ca.Function('Phi', [zm, vm, Pm], [zk])
    band = ca.Function('band', [z, P], [_band_residuals(q, z)])
    return phi.map(N), band.map(N + 1), P.shape[0]


def _band_residuals(q, z):
    """[u − ū_a,m − μ, ū_a,M − μ − u] ≥ 0 with μ = margin (ū_a,M − ū_a,m) ((26))."""
    u_m, u_M = symbolic_voltage_limits(q.k_t * z[2], q.V_hat)
    mu = q.voltage_margin * (u_M - u_m)
    return ca.vertcat(z[3] - u_m - mu, u_M - mu - z[3])


def _nlp_parts(N, M, unrolled):
    """Symbols and expressions of the multiple-shooting NLP of (27)-(30) (see :func:`_transcription`)."""
    phi_map, band_map, n_p = _interval_map(N, M, unrolled)
    Zs, Vs, E = ca.MX.sym('Z', 4, N + 1), ca.MX.sym('V', 1, N), ca.MX.sym('E', 1, N + 1)
    P = ca.MX.sym('P', n_p)
    q = _named_parameters(P)
    scale = ca.vertcat(q.scale_i_a, q.scale_theta_m, q.scale_omega_m, q.scale_u)
    Z, V = ca.repmat(scale, 1, N + 1) * Zs, q.scale_v * Vs
    defects = (Z[:, 1:] - phi_map(Z[:, :N], V, ca.repmat(P, 1, N))) / ca.repmat(scale, 1, N)
    band = band_map(Z, ca.repmat(P, 1, N + 1))
    floor = Z[0, 1:] + E[0, 1:]
    theta_err = q.N_g * Z[1, :] - q.theta_f
    stage = ca.sum2(q.W1 * Z[0, :N] ** 2 + q.W2 * theta_err[:N] ** 2 + q.W3 * V ** 2 + q.W4 * E[:N] ** 2)
    terminal = q.Wf1 * Z[0, N] ** 2 + q.Wf2 * theta_err[N] ** 2 + q.W4 * E[N] ** 2
    return SimpleNamespace(x=ca.vertcat(ca.vec(Zs), ca.vec(Vs), ca.vec(E)), p=P, Z=Z, V=V, scale=scale,
                           f=q.stage_factor * stage + terminal, defects=ca.vec(defects),
                           others=ca.vertcat(ca.vec(band), ca.vec(floor)))


def _transcription(N, M, unrolled):
    """The multiple-shooting NLP of (27)-(30) as a CasADi dict {x, p, f, g}.

    Decision vector w = [vec(Z) (4(N+1)), V (N), E (N+1)] in scaled units (Z column k = z_k / scale);
    g = [dynamics defects / scale (4N), voltage band (2(N+1)), current floor x1_k + ε_k (N, k = 1…N)].
    """
    parts = _nlp_parts(N, M, unrolled)
    return {'x': parts.x, 'p': parts.p, 'f': parts.f, 'g': ca.vertcat(parts.defects, parts.others)}


def _step_sensitivity_functions(M):
    """SX functions of one RK4 sub-step Ts/M on y = [z; v] (v constant over the interval).

    ``rk4_forward(y, X, P) -> (y⁺, J X)`` carries the sensitivity X = ∂y_j/∂y_0 (5 × 5) along;
    ``rk4_backward(y, X, a, H, P) -> (∂(aᵀS)/∂z, H + Xᵀ ∇²(aᵀS) X)`` takes the adjoint a (4) of the
    step output S back and adds the step's second-order term to the accumulated Hessian H.
    """
    P, q = _parameter_symbols()
    y = ca.SX.sym('y', 5)
    z, v = y[:4], y[4]
    step = _rk4_step(q, z, v, q.Ts / M)
    step_y = ca.vertcat(step, v)
    X, a, H = ca.SX.sym('X', 5, 5), ca.SX.sym('a', 4), ca.SX.sym('H', 5, 5)
    forward = ca.Function('rk4_forward', [y, X, P], [step_y, ca.mtimes(ca.jacobian(step_y, y), X)], {'cse': True})
    hess, grad = ca.hessian(ca.dot(a, step), y)
    backward = ca.Function('rk4_backward', [y, X, a, H, P], [grad[:4], H + ca.mtimes([X.T, hess, X])],
                           {'cse': True})
    return forward, backward


def _interval_hessian(M):
    """MX function (y_k, λ_k, P) -> the 15 upper-triangle entries of ∇²_{(z,v)} of λ_kᵀ (dynamics defect k).

    Exact second derivative of the defect (z_{k+1} − Φ(z_k, v_k)) / scale in the scaled variables, by
    the second-order adjoint of the M RK4 sub-steps: H = Σ_j X_jᵀ ∇²(a_{j+1}ᵀ S)(y_j) X_j with the
    forward sensitivities X_j and the adjoints a_j = (∂S/∂z)ᵀ a_{j+1}, a_M = −λ/scale. The same
    numbers as CasADi's forward-over-reverse Hessian of the whole NLP (up to rounding) for a quarter
    of the evaluation time: one sensitivity sweep and small symbolic step Hessians instead of one
    forward-over-reverse sweep per Hessian colour.
    """
    forward, backward = _step_sensitivity_functions(M)
    n_p = forward.size1_in(2)
    y, lam, P = ca.MX.sym('y', 5), ca.MX.sym('lam', 4), ca.MX.sym('P', n_p)
    q = _named_parameters(P)
    scale = ca.vertcat(q.scale_i_a, q.scale_theta_m, q.scale_omega_m, q.scale_u, q.scale_v)
    ys, Xs = [y], [ca.MX.eye(5)]
    for _ in range(M):
        y_next, X_next = forward(ys[-1], Xs[-1], P)
        ys.append(y_next)
        Xs.append(X_next)
    a, H = -lam / scale[:4], ca.MX.zeros(5, 5)
    for j in reversed(range(M)):
        a, H = backward(ys[j], Xs[j], a, H, P)
    H = H * ca.mtimes(scale, scale.T)                    # d²/d(y/scale)²
    return ca.Function('interval_hessian', [y, lam, P], [ca.vertcat(*[H[r, c] for r, c in _TRIU5])])


def _interval_jacobian(M):
    """MX function (y_k, P) -> (Φ(z_k, v_k) (4), the non-zeros of ∂(Φ/scale)/∂(y_k/scale), column-major).

    One forward sensitivity sweep X_{j+1} = (∂S/∂y) X_j over the M RK4 sub-steps.
    """
    forward, _ = _step_sensitivity_functions(M)
    n_p = forward.size1_in(2)
    y, P = ca.MX.sym('y', 5), ca.MX.sym('P', n_p)
    q = _named_parameters(P)
    scale = ca.vertcat(q.scale_i_a, q.scale_theta_m, q.scale_omega_m, q.scale_u, q.scale_v)
    y_j, X = y, ca.MX.eye(5)
    for _ in range(M):
        y_j, X = forward(y_j, X, P)
    block = X[:4, :] * ca.mtimes(1.0 / scale[:4], scale.T)
    entries = _interval_jacobian_entries(M)
    return ca.Function('interval_jacobian', [y, P], [y_j[:4], ca.vertcat(*[block[i, j] for i, j in entries])])


def _interval_jacobian_entries(M):
    """(row, column) of the structural non-zeros of ∂Φ/∂(z, v), column-major (u⁺ = u + T_s v has no z terms)."""
    phi_map, _, n_p = _interval_map(1, M, unrolled=False)
    y, P = ca.MX.sym('y', 5), ca.MX.sym('P', n_p)
    pattern = ca.jacobian_sparsity(phi_map(y[:4], y[4], P), y)
    return tuple((i, j) for j in range(5) for i in range(4) if pattern.has_nz(i, j))


def _sparse(n_rows, n_cols, rows, cols, values):
    """Sparse MX with the given (row, column) entries; ``values`` (MX vector) in the order of the lists."""
    order = np.lexsort((rows, cols))                    # CasADi stores nonzeros column by column
    pattern = ca.Sparsity.triplet(n_rows, n_cols, [int(rows[i]) for i in order], [int(cols[i]) for i in order])
    return ca.MX(pattern, values[[int(i) for i in order]])


#: (row, column) of the upper triangle of a 5 × 5 block, in the order of :func:`_interval_hessian`.
_TRIU5 = tuple((r, c) for c in range(5) for r in range(c + 1))


def _nlp_functions(N, M):
    """The NLP with its exact constraint Jacobian and Lagrangian Hessian as separate functions.

    Returns
    -------
    (dict, dict)
        The NLP of :func:`_transcription` and the nlpsol options ``jac_g``
        (``nlp_jac_g(x, p) -> (g, ∂g/∂x)``) and ``hess_lag`` (``nlp_hess_l(x, p, lam_f, lam_g) ->
        triu(∇²L)``). The objective, band and floor terms are differentiated by CasADi (they are
        cheap); the dynamics rows come from :func:`_interval_jacobian` and :func:`_interval_hessian`,
        one 4 × 5 Jacobian and one 5 × 5 Hessian block per interval on (z_k, v_k), which no other
        term shares off the diagonal. Same values as CasADi's own derivatives of the NLP, fewer
        operations.
    """
    parts = _nlp_parts(N, M, unrolled=False)
    nlp = {'x': parts.x, 'p': parts.p, 'f': parts.f, 'g': ca.vertcat(parts.defects, parts.others)}
    n_x, n_other = parts.x.shape[0], parts.others.shape[0]
    Y, Ps = ca.vertcat(parts.Z[:, :N], parts.V), ca.repmat(parts.p, 1, N)
    variables = [(4 * k, 4 * k + 1, 4 * k + 2, 4 * k + 3, 4 * (N + 1) + k) for k in range(N)]

    phi, jac_blocks = _interval_jacobian(M).map(N)(Y, Ps)
    defects = ca.vec((parts.Z[:, 1:] - phi) / ca.repmat(parts.scale, 1, N))
    rows = [4 * k + i for k in range(N) for i in range(4)]
    cols = [4 * (k + 1) + i for k in range(N) for i in range(4)]          # ∂/∂z_{k+1}: identity
    entries = _interval_jacobian_entries(M)
    for k, index in enumerate(variables):
        rows.extend(4 * k + i for i, _ in entries)
        cols.extend(index[j] for _, j in entries)
    values = ca.vertcat(ca.MX.ones(4 * N), -ca.vec(jac_blocks))
    jac_dyn = _sparse(4 * N, n_x, rows, cols, values)
    jac_g = ca.Function('nlp_jac_g', [parts.x, parts.p],
                        [ca.vertcat(defects, parts.others), ca.vertcat(jac_dyn, ca.jacobian(parts.others, parts.x))],
                        ['x', 'p'], ['g', 'jac_g_x'])

    lam_f, lam_g = ca.MX.sym('lam_f'), ca.MX.sym('lam_g', 4 * N + n_other)
    other = lam_f * parts.f + ca.dot(lam_g[4 * N:], parts.others)
    hess_other = ca.triu(ca.hessian(other, parts.x)[0])
    hess_blocks = _interval_hessian(M).map(N)(Y, ca.reshape(lam_g[:4 * N], 4, N), Ps)
    rows = [index[r] for index in variables for r, _ in _TRIU5]
    cols = [index[c] for index in variables for _, c in _TRIU5]
    hess_dyn = _sparse(n_x, n_x, rows, cols, ca.vec(hess_blocks))
    hess_lag = ca.Function('nlp_hess_l', [parts.x, parts.p, lam_f, lam_g], [hess_other + hess_dyn],
                           ['x', 'p', 'lam_f', 'lam_g'], ['triu_hess_gamma_x_x'])
    return nlp, {'jac_g': jac_g, 'hess_lag': hess_lag}


def _scales(settings):
    """(scale of w, scale of g): physical = scale × solver value, for the layout of :func:`_transcription`."""
    N = settings.N
    state = np.asarray(settings.scale_state)
    w = np.concatenate([np.tile(state, N + 1), np.full(N, settings.scale_v), np.ones(N + 1)])
    g = np.concatenate([np.tile(state, N), np.ones(2 * (N + 1) + N)])
    return w, g


def _bounds(params, settings):
    """Bounds on w and g ((26), (30), speed range, end stop); numeric, so a variant or a parameter change needs
    no rebuild."""
    N = settings.N
    Zl = np.full((4, N + 1), -np.inf)
    Zu = np.full((4, N + 1), np.inf)
    Zu[0] = settings.current_max_fraction * params.i_aM                    # current bound of (26)
    Zl[2], Zu[2] = 0.0, settings.speed_max_fraction * params.V_hat / params.k_t   # speed range
    if settings.theta_ub:
        Zu[1] = params.theta_f / params.N_g                                 # end stop
    Zl[:3, 0] = Zu[:3, 0] = 0.0                                             # x(0) = 0, u_0 free
    eps_max = settings.slack_max_fraction * params.i_aM
    lbx = np.concatenate([Zl.T.ravel(), np.full(N, -np.inf), np.zeros(N + 1)])
    ubx = np.concatenate([Zu.T.ravel(), np.full(N, np.inf), np.full(N + 1, eps_max)])
    floor = settings.current_floor_fraction * params.i_aM
    lbg = np.concatenate([np.zeros(4 * N), np.zeros(2 * (N + 1)), np.full(N, floor)])
    ubg = np.concatenate([np.zeros(4 * N), np.full(2 * (N + 1), np.inf), np.full(N, np.inf)])
    return lbx, ubx, lbg, ubg


def initial_guess(params, settings):
    """Initial guess as arrays (t, z (4 × (N+1)), v (N), ε (N+1)).

    θ(t) = θ_f (3τ² − 2τ³), τ = min(t/t_ramp, 1); ω_m = dθ/dt / N_g; i_a constant; u from the
    steady electrical balance u = k_t ω + R_a i_a plus an offset; v = ε = 0.
    """
    N, T_r = settings.N, settings.guess_ramp_time
    t = np.arange(N + 1) * settings.Ts
    tau = np.minimum(t / T_r, 1.0)
    theta_bar = params.theta_f * (3.0 * tau ** 2 - 2.0 * tau ** 3)
    omega_m = np.where(t < T_r, params.theta_f * 6.0 * tau * (1.0 - tau) / T_r, 0.0) / params.N_g
    i_a = np.full(N + 1, settings.guess_current)
    u = params.k_t * omega_m + params.R_a * settings.guess_current + settings.guess_voltage_offset
    return t, np.vstack([i_a, theta_bar / params.N_g, omega_m, u]), np.zeros(N), np.zeros(N + 1)


# --------------------------------------------------------------------------------------------- result

@dataclass(frozen=True, eq=False)
class OcpResult:
    """Solution of the reference OCP on the grid t_k = k Ts, k = 0…N.

    Attributes
    ----------
    t : ndarray (N+1)
        Node times, s.
    i_a, theta_m, omega_m, u : ndarray (N+1)
        Optimal current x1* (A), motor angle x2* (rad), motor speed x3* = r (rad/s) and average
        voltage u* = u_ff (V).
    v : ndarray (N)
        du/dt on each interval, V/s.
    eps : ndarray (N+1)
        Slack of the soft current floor, A (≈ 0 when the floor is met).
    cost : float
        J of (27a) as configured (sum without Ts by default).
    status : str
        IPOPT return status.
    success : bool
        ``status`` in :data:`SUCCESS_STATUSES`.
    iterations : int
        IPOPT iterations (informative only: they vary between builds).
    solve_time_s : float
        IPOPT wall time of this solve, s.
    build_time_s : float
        Time spent building the solver for this solve, s (0.0 when a built solver was reused).
    theta_ub : bool
        Whether the end-stop bound N_g θ_m ≤ θ_f was imposed.
    warm_started : bool
        Whether the solve started from a previous solution.
    backend : str
        ``'compiled'`` or ``'casadi-vm'``.
    params, settings : BarrierParams, OcpSettings
        The problem that was solved.
    w, lam_w, lam_g : ndarray
        Raw primal vector and bound / constraint multipliers (for warm starts).
    """

    t: np.ndarray
    i_a: np.ndarray
    theta_m: np.ndarray
    omega_m: np.ndarray
    u: np.ndarray
    v: np.ndarray
    eps: np.ndarray
    cost: float
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    build_time_s: float
    theta_ub: bool
    warm_started: bool
    backend: str
    params: object
    settings: OcpSettings
    w: np.ndarray
    lam_w: np.ndarray
    lam_g: np.ndarray

    @property
    def theta_bar(self):
        """Bar angle N_g θ_m*, rad."""
        return self.params.N_g * self.theta_m

    @property
    def e_a(self):
        """Back-EMF k_t ω_m*, V."""
        return self.params.k_t * self.omega_m

    def opening_time(self, fraction):
        """First node time with θ* ≥ fraction θ_f, s (t99: fraction 0.99), or None if never reached."""
        hits = np.flatnonzero(self.theta_bar >= fraction * self.params.theta_f)
        return float(self.t[hits[0]]) if hits.size else None

    def max_violation(self):
        """Largest violation of every constraint of the OCP over all nodes (0.0 = satisfied).

        Recomputed in numpy from the solution with the functions of
        :mod:`~robust_control_ros.barrier.mechanism` and :mod:`~robust_control_ros.barrier.driver`,
        independently of the CasADi model: the dynamics defects integrate the same M RK4 steps.

        Returns
        -------
        dict
            ``initial_state`` (max |x_0|, mixed units), ``dynamics_i_a`` (A), ``dynamics_theta_m``
            (rad), ``dynamics_omega_m`` (rad/s), ``dynamics_u`` (V) — max |z_{k+1} − Φ(z_k, v_k)|;
            ``voltage_min``, ``voltage_max`` (V, the band of (16) with its margin); ``current_max``,
            ``current_floor`` (A, k = 1…N, with the slack), ``slack_range`` (A); ``speed_min``,
            ``speed_max`` (rad/s); ``theta_max`` (bar rad, only when ``theta_ub``, else 0.0).
        """
        p, s = self.params, self.settings
        z = np.vstack([self.i_a, self.theta_m, self.omega_m, self.u])
        zk, h = z[:, :-1], s.Ts / s.M
        for _ in range(s.M):
            k1 = _numpy_state_derivative(p, zk, self.v)
            k2 = _numpy_state_derivative(p, zk + 0.5 * h * k1, self.v)
            k3 = _numpy_state_derivative(p, zk + 0.5 * h * k2, self.v)
            k4 = _numpy_state_derivative(p, zk + h * k3, self.v)
            zk = zk + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        defect = np.max(np.abs(z[:, 1:] - zk), axis=1)
        e = self.e_a
        u_m, u_M = driver.voltage_min(e, p.V_hat), driver.voltage_max(e, p.V_hat)
        mu = s.voltage_margin * (u_M - u_m)
        eps_max = s.slack_max_fraction * p.i_aM
        pos = lambda x: float(max(0.0, np.max(x)))  # noqa: E731
        out = {'initial_state': float(np.max(np.abs(z[:3, 0])))}
        out.update({f'dynamics_{name}': float(d) for name, d in zip(STATE_NAMES, defect)})
        out.update({
            'voltage_min': pos(u_m + mu - self.u),
            'voltage_max': pos(self.u - (u_M - mu)),
            'current_max': pos(self.i_a - s.current_max_fraction * p.i_aM),
            'current_floor': pos(s.current_floor_fraction * p.i_aM - self.eps[1:] - self.i_a[1:]),
            'slack_range': pos(np.concatenate([-self.eps, self.eps - eps_max])),
            'speed_min': pos(-self.omega_m),
            'speed_max': pos(self.omega_m - s.speed_max_fraction * p.V_hat / p.k_t),
            'theta_max': pos(self.theta_bar - p.theta_f) if self.theta_ub else 0.0,
        })
        return out


def _numpy_state_derivative(p, z, v):
    """dz/dt of the OCP model in numpy, from :func:`mechanism.motor_side_load_torque` (check of the CasADi model)."""
    i_a, theta_m, omega_m, u = z
    load = mechanism.motor_side_load_torque(p, theta_m, omega_m) + p.tau_c * np.tanh(omega_m / p.omega_eps)
    return np.vstack([(-p.R_a * i_a - p.k_t * omega_m + u) / p.L_a, omega_m,
                      (p.k_t * i_a - load) / p.J_tot, v])


# --------------------------------------------------------------------------------------------- solver

class ReferenceOcp:
    """The reference OCP (27)-(30) built once, solved for any parameter set.

    Parameters
    ----------
    settings : OcpSettings, optional
        Default: :func:`default_ocp_settings`.

    Attributes
    ----------
    settings : OcpSettings
    backend : str
        ``'compiled'`` (NLP functions in a shared library built by the C compiler) or
        ``'casadi-vm'`` (CasADi's virtual machine, when code generation is off or failed).
    library : pathlib.Path or None
        The compiled library.
    library_from_cache : bool
        The library was found on disk and not compiled now.
    build_time_s : float
        Wall time of the construction, s (graph, code generation, compilation, solver set-up).

    Notes
    -----
    Only N, M and the solver options are frozen into the built NLP. Model parameters, T_s, weights
    and the voltage margin are NLP parameters; the current, speed, slack and end-stop bounds are
    passed at solve time. :meth:`solve` therefore accepts any settings with the same structure.
    """

    def __init__(self, settings=None):
        started = time.perf_counter()
        self.settings = settings or default_ocp_settings()
        s = self.settings
        self.library = None
        self.library_from_cache = False
        self.backend = 'casadi-vm'
        if s.codegen:
            try:
                library, from_cache = _compiled_library(s)
                try:
                    self._cold, self._warm = _solvers(str(library), s)
                except RuntimeError:
                    if not from_cache:
                        raise
                    # a cached library that passed its checksum but does not load (other architecture,
                    # missing symbols): rebuild it once
                    _discard(library)
                    library, from_cache = _compiled_library(s)
                    self._cold, self._warm = _solvers(str(library), s)
                self.library, self.library_from_cache, self.backend = library, from_cache, 'compiled'
            except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
                warnings.warn(f'reference OCP: C code generation failed ({exc}); using the CasADi virtual '
                              'machine (slower solves)', RuntimeWarning, stacklevel=2)
        if self.backend == 'casadi-vm':
            self._cold, self._warm = _solvers(_transcription(s.N, s.M, unrolled=True), s)
        self.build_time_s = time.perf_counter() - started
        self._build_time_unreported = self.build_time_s

    def solve(self, params, *, warm_start=None, settings=None):
        """Solve for one parameter set.

        Parameters
        ----------
        params : BarrierParams
            Nominal model.
        warm_start : OcpResult, optional
            A previous solution (same N) to start from: primal and dual variables, with IPOPT's
            warm-start options of the settings. Converges in a few iterations for the same or a
            nearby problem (parameter sweeps).
        settings : OcpSettings, optional
            Bounds, weights, T_s, margins and variant for this solve; must have the structure the
            OCP was built with (N, M, solver options). Default: the build settings.

        Returns
        -------
        OcpResult

        Raises
        ------
        ConfigError
            Naming ``settings`` or ``warm_start`` when they do not fit the built OCP.
        OcpError
            If IPOPT ends with a status outside :data:`SUCCESS_STATUSES`; carries the status and
            the last iterate.
        """
        s = settings or self.settings
        if s._structure() != self.settings._structure():
            raise ConfigError('settings', 'differ from the built OCP in N, M, the IPOPT or the codegen options; '
                                          'build a new ReferenceOcp for them')
        lbx, ubx, lbg, ubg = _bounds(params, s)
        w_scale, g_scale = _scales(s)
        args = {'p': _parameter_values(params, s), 'lbx': lbx / w_scale, 'ubx': ubx / w_scale,
                'lbg': lbg / g_scale, 'ubg': ubg / g_scale}
        if warm_start is not None:
            if not isinstance(warm_start, OcpResult) or warm_start.w.size != lbx.size:
                raise ConfigError('warm_start', f'must be an OcpResult with N = {s.N}')
            solver = self._warm
            # physical multipliers -> multipliers of the scaled variables and constraints
            args.update(x0=warm_start.w / w_scale, lam_x0=warm_start.lam_w * w_scale,
                        lam_g0=warm_start.lam_g * g_scale)
        else:
            solver = self._cold
            _, z0, v0, e0 = initial_guess(params, s)
            args['x0'] = np.concatenate([z0.T.ravel(), v0, e0]) / w_scale
        started = time.perf_counter()
        sol = solver(**args)
        elapsed = time.perf_counter() - started
        stats = solver.stats()
        build, self._build_time_unreported = self._build_time_unreported, 0.0
        physical = {'x': np.array(sol['x']).ravel() * w_scale, 'f': float(sol['f']),
                    'lam_x': np.array(sol['lam_x']).ravel() / w_scale,
                    'lam_g': np.array(sol['lam_g']).ravel() / g_scale}
        result = _result(params, s, physical, stats, elapsed, build, warm_start is not None, self.backend)
        if not result.success:
            raise OcpError(result.status, result.iterations, result)
        return result


def _solvers(problem, s):
    """IPOPT instances for cold and warm starts of the NLP (a CasADi dict or a compiled library path)."""
    return (ca.nlpsol('reference_ocp', 'ipopt', problem, _solver_options(s, warm=False)),
            ca.nlpsol('reference_ocp_warm', 'ipopt', problem, _solver_options(s, warm=True)))


def _solver_options(s, warm):
    ipopt = {'tol': s.ipopt_tol, 'mu_strategy': s.ipopt_mu_strategy, 'max_iter': s.ipopt_max_iter,
             'print_level': s.ipopt_print_level, 'sb': 'yes'}
    if warm:
        push = s.warm_start_bound_push
        ipopt.update(warm_start_init_point='yes', warm_start_bound_push=push, warm_start_slack_bound_push=push,
                     warm_start_mult_bound_push=push, mu_init=s.warm_start_mu_init)
    return {'ipopt': ipopt, 'print_time': False, 'record_time': True, 'error_on_fail': False}


def _result(params, s, sol, stats, elapsed, build, warm, backend):
    N = s.N
    w = sol['x']
    Z = w[:4 * (N + 1)].reshape(N + 1, 4).T.copy()
    status = str(stats['return_status'])
    arrays = [Z[0], Z[1], Z[2], Z[3], w[4 * (N + 1):4 * (N + 1) + N].copy(), w[4 * (N + 1) + N:].copy()]
    for a in arrays:
        a.setflags(write=False)
    return OcpResult(
        np.arange(N + 1) * s.Ts, *arrays, cost=float(sol['f']), status=status, success=status in SUCCESS_STATUSES,
        iterations=int(stats['iter_count']), solve_time_s=float(stats.get('t_wall_total', elapsed)),
        build_time_s=float(build), theta_ub=s.theta_ub, warm_started=warm, backend=backend, params=params,
        settings=s, w=w, lam_w=sol['lam_x'], lam_g=sol['lam_g'])


def _cache_dir(s):
    if s.codegen_cache_dir is not None:
        return Path(s.codegen_cache_dir).expanduser()
    base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
    return Path(base) / 'robust_control_ros' / 'ocp'


def _structure_key(s, compiler):
    """Cache key of the compiled NLP: everything the generated code depends on, and nothing else.

    The code depends on N, M, the formulation (the source of this module, which holds the model,
    the transcription and the Hessian), the compiler and its flags and the CasADi version; model
    parameters, weights, T_s and bounds are run-time inputs, so a new parameter set reuses the library.
    """
    digest = hashlib.sha256(Path(__file__).read_bytes())
    digest.update('\0'.join((str(s.N), str(s.M), Path(compiler).name, *s.codegen_flags,
                             ca.__version__, platform.machine())).encode())
    return digest.hexdigest()[:20]


def _file_digest(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _checksum_path(library):
    return library.with_name(library.name + '.sha256')


def _discard(library):
    """Remove a cache entry (library and checksum); another process may have removed it already."""
    for path in (library, _checksum_path(library)):
        path.unlink(missing_ok=True)


def _cached_library(library):
    """Whether ``library`` is a complete cache entry: present, with a checksum file that matches it."""
    try:
        return _checksum_path(library).read_text().strip() == _file_digest(library)
    except (OSError, UnicodeDecodeError):
        return False


def _compiled_library(s):
    """Shared library of the NLP functions: from the cache when a valid entry exists, else compiled now.

    Returns
    -------
    (pathlib.Path, bool)
        The library and whether it came from the cache.

    Notes
    -----
    The file name carries :func:`_structure_key`, so a new parameter set finds the library of its
    structure without building the expression graph, and a change of N, M, the formulation, the
    compiler or CasADi can never load a stale library. Each library has a ``.sha256`` file next to
    it; an entry whose checksum is missing or wrong (truncated, overwritten) is rebuilt. A new
    library is compiled in a private temporary directory and moved into place atomically (library
    first, checksum last), so concurrent processes never load a half-written file.
    """
    compiler = shutil.which(s.codegen_compiler)
    if compiler is None:
        raise RuntimeError(f'C compiler {s.codegen_compiler!r} not found on PATH')
    cache = _cache_dir(s)
    library = cache / f'reference_ocp_N{s.N}_M{s.M}_{_structure_key(s, compiler)}.so'
    if _cached_library(library):
        return library, True
    nlp, derivatives = _nlp_functions(s.N, s.M)
    # IPOPT options do not enter the generated code; only the NLP functions do
    generator = ca.nlpsol('reference_ocp_codegen', 'ipopt', nlp,
                          {'print_time': False, 'ipopt': {'sb': 'yes'}, **derivatives})
    cache.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache, prefix='build-') as tmp:
        code = ca.CodeGenerator('reference_ocp.c')
        code.add(generator.oracle())
        for name in generator.get_function():
            code.add(generator.get_function(name))
        source = Path(code.generate(tmp + os.sep))
        built = Path(tmp) / library.name
        run = subprocess.run([compiler, *s.codegen_flags, '-fPIC', '-shared', str(source), '-o', str(built), '-lm'],
                             capture_output=True, text=True, timeout=s.codegen_timeout)
        if run.returncode != 0 or not built.is_file():
            raise RuntimeError(f'{Path(compiler).name} failed ({run.returncode}): {run.stderr.strip()[-500:]}')
        checksum = Path(tmp) / _checksum_path(library).name
        checksum.write_text(_file_digest(built) + '\n')
        os.replace(built, library)
        os.replace(checksum, _checksum_path(library))
    return library, False


_SOLVERS = {}


def reference_ocp(settings=None):
    """The :class:`ReferenceOcp` for these settings' structure, built on first use and kept for the process."""
    settings = settings or default_ocp_settings()
    key = settings._structure()
    if key not in _SOLVERS:
        _SOLVERS[key] = ReferenceOcp(settings)
    return _SOLVERS[key]


def solve_reference_ocp(params, settings=None, *, warm_start=None):
    """Reference r = ω_m*, θ_m* and feed-forward u_ff = u* of the opening (paper Sec. VI-A, eq. 27-30).

    Parameters
    ----------
    params : BarrierParams
        Nominal model.
    settings : OcpSettings, optional
        Default: ``config/barrier/design.yaml``. ``dataclasses.replace(settings, theta_ub=False)``
        gives the paper variant (no end-stop bound).
    warm_start : OcpResult, optional
        A previous solution to start from (see :meth:`ReferenceOcp.solve`).

    Returns
    -------
    OcpResult
        ``build_time_s`` is non-zero only for the call that built the solver.

    Raises
    ------
    OcpError
        If IPOPT does not report success.
    """
    settings = settings or default_ocp_settings()
    return reference_ocp(settings).solve(params, warm_start=warm_start, settings=settings)


def _main(argv=None):
    """Build and solve both variants, cold and warm, and print the timings (``python -m ...barrier.ocp``)."""
    import argparse

    from robust_control_ros.barrier.params import default_barrier_params

    parser = argparse.ArgumentParser(description='Solve the boom-barrier reference OCP (27)-(30) and time it.')
    parser.add_argument('--no-codegen', action='store_true', help="use CasADi's virtual machine")
    parser.add_argument('--cache-dir', help='directory of the compiled library (default: the settings)')
    args = parser.parse_args(argv)
    settings = default_ocp_settings()
    if args.no_codegen:
        settings = dataclasses.replace(settings, codegen=False)
    if args.cache_dir:
        settings = dataclasses.replace(settings, codegen_cache_dir=args.cache_dir)
    params = default_barrier_params()
    solver = ReferenceOcp(settings)
    source = 'cache' if solver.library_from_cache else 'compiled now' if solver.library else 'no library'
    print(f'build {solver.build_time_s:.2f} s ({solver.backend}, {source})')
    previous = None
    for theta_ub in (True, False):
        variant = dataclasses.replace(settings, theta_ub=theta_ub)
        cold = solver.solve(params, settings=variant)
        warm_same = solver.solve(params, settings=variant, warm_start=cold)
        line = (f'theta_ub={theta_ub!s:5}  cold {cold.solve_time_s:5.2f} s / {cold.iterations:3d} it   '
                f'warm (same problem) {warm_same.solve_time_s:5.2f} s / {warm_same.iterations:2d} it')
        if previous is not None:
            warm_other = solver.solve(params, settings=variant, warm_start=previous)
            line += (f'   warm (from the other variant) {warm_other.solve_time_s:5.2f} s / '
                     f'{warm_other.iterations:2d} it')
        print(line)
        print(f'    J = {cold.cost:.5g}, t99 = {cold.opening_time(0.99):.2f} s, '
              f't99.9 = {cold.opening_time(0.999):.2f} s, peak i_a = {cold.i_a.max():.3f} A, '
              f'peak omega_m = {cold.omega_m.max():.1f} rad/s, '
              f'max theta - theta_f = {1e3 * (cold.theta_bar.max() - params.theta_f):.2f} mrad')
        previous = cold
    return 0


if __name__ == '__main__':
    raise SystemExit(_main())
