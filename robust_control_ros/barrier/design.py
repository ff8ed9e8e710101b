"""Design artifacts of the boom barrier: the paper's design procedure run once, saved, and deployed.

``run_design`` solves the reference/feed-forward OCP (Sec. VI-A, eq. 27–30) and the PD-gain LMIs
(Sec. VI-C, eq. 36/38) for one parameter set; ``save_design`` writes the result as a directory
that the controller node loads:

``design.json``
    gains of every (α, ϑ) design point with its region, γ*, H∞ norm, poles and solver status; OCP
    statistics; the parameter set and its hash; format version.
``reference.csv``
    t, θ_m*, ω_m* (= r), u_ff (= u*), i_a* on the 10 ms grid.

A design is only valid for the parameters it was made for (the feed-forward inverts that model and
the gains are certified for that error model), so :func:`check_design_params` refuses an
artifact whose parameter hash differs from the plant model in use, and says which entries differ.
"""
import csv
import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.barrier.reference import BarrierReference
from robust_control_ros.errors import ConfigError

__all__ = ['FORMAT_VERSION', 'REFERENCE_COLUMNS', 'params_hash', 'BarrierDesign', 'run_design', 'save_design',
           'load_design', 'check_design_params']

FORMAT_VERSION = 1
REFERENCE_COLUMNS = ('t', 'theta_m', 'omega_m', 'u_ff', 'i_a')


def params_hash(params):
    """Hash of a parameter set: sha256 of its canonical JSON (every value to full float precision).

    Parameters
    ----------
    params : BarrierParams

    Returns
    -------
    str
        ``'sha256:<hex>'``; equal for equal parameter values, whatever file or expression they
        were written with.
    """
    canonical = json.dumps({k: repr(float(v)) for k, v in sorted(params.to_mapping().items())},
                           sort_keys=True, separators=(',', ':'))
    return 'sha256:' + hashlib.sha256(canonical.encode()).hexdigest()


@dataclass
class BarrierDesign:
    """Reference, feed-forward and PD gains designed for one parameter set.

    Attributes
    ----------
    params : BarrierParams
        The model the design was made for.
    reference : BarrierReference
        θ_m*, ω_m*, u_ff on the period grid (the OCP solution).
    i_a : ndarray
        Planned armature current i_a*, A (for plots; not used by the controller).
    gains : list of dict
        One entry per design point: ``alpha_decay`` (1/s), ``theta_sector`` (rad), ``rho`` (rad/s),
        ``robust``, ``k_p`` (V/rad), ``k_d`` (V s/rad), ``gamma``, ``hinf_norm``, ``poles``
        (list of [re, im]), ``status``, ``solve_time_s``.
    ocp : dict
        OCP statistics: status, iterations, cost, solve_time_s, build_time_s, theta_ub, and the
        settings it was solved with (current floor, margins, weights, ...).
    created : str
        UTC time of the design.
    ocp_result : OcpResult or None
        The full OCP solution when designed in this process (for warm starts); not saved.
    """

    params: BarrierParams
    reference: BarrierReference
    i_a: np.ndarray
    gains: list
    ocp: dict
    created: str = field(default_factory=lambda: time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()))
    ocp_result: object = None  # the full OcpResult when designed in this process (warm starts); not saved

    @property
    def params_hash(self):
        return params_hash(self.params)

    def gains_for(self, alpha_decay, theta_sector, where='controller.design_point'):
        """``(k_p, k_d)`` of the design point (α, ϑ); ConfigError listing the available points if absent."""
        for point in self.gains:
            if math.isclose(point['alpha_decay'], alpha_decay, rel_tol=1e-9, abs_tol=1e-9) and \
                    math.isclose(point['theta_sector'], theta_sector, rel_tol=1e-9, abs_tol=1e-9):
                return point['k_p'], point['k_d']
        available = ', '.join(f'({p["alpha_decay"]:g}, {p["theta_sector"]:.6g})' for p in self.gains)
        raise ConfigError(where, f'no design point (alpha_decay={alpha_decay:g}, theta_sector={theta_sector:.6g}) '
                                 f'in the design; available: {available}')


def run_design(params, *, ocp_settings=None, lmi_settings=None, points=None, warm_start=None, log=None):
    """Run the design procedure: OCP (27) then one LMI design per (α, ϑ) point (36)/(38).

    Parameters
    ----------
    params : BarrierParams
        The barrier model to design for.
    ocp_settings, lmi_settings : optional
        Settings objects of :mod:`~robust_control_ros.barrier.ocp` and
        :mod:`~robust_control_ros.barrier.lmi`; default: ``config/barrier/design.yaml``.
    points : sequence of (float, float), optional
        (α, ϑ) design points; default: the operating points of the LMI settings.
    warm_start : OcpResult, optional
        A previous OCP solution to start from (parameter sweeps).
    log : callable, optional
        Receives one-line progress messages.

    Returns
    -------
    BarrierDesign

    Raises
    ------
    OcpError, LmiDesignError
        The OCP did not converge, or an LMI result failed the Proposition-3 check.
    """
    from robust_control_ros.barrier import lmi, ocp

    say = log or (lambda text: None)
    result = ocp.solve_reference_ocp(params, ocp_settings, warm_start=warm_start)
    say(f'OCP {result.status}: {result.iterations} iterations, {result.solve_time_s:.2f} s solve '
        f'(+{result.build_time_s:.2f} s build), cost {result.cost:.4g}')
    lmi_settings = lmi_settings or lmi.default_lmi_settings()
    gains = []
    for alpha_decay, theta_sector in (points or lmi_settings.operating_points):
        design = lmi.design_pd_gains(params, alpha_decay, theta_sector, settings=lmi_settings)
        say(f'LMI (alpha={alpha_decay:g}, theta={theta_sector:.4f}): K = [{design.k_p:.4f}, {design.k_d:.4f}], '
            f'gamma = {design.gamma:.3f}, {design.solve_time_s * 1e3:.0f} ms')
        gains.append(_gain_record(design))
    settings = {key: value for key, value in dataclasses.asdict(result.settings).items()
                if not key.startswith(('codegen', 'ipopt_print'))}
    ocp_stats = {'status': result.status, 'iterations': int(result.iterations), 'cost': float(result.cost),
                 'solve_time_s': float(result.solve_time_s), 'build_time_s': float(result.build_time_s),
                 'theta_ub': bool(result.theta_ub), 'settings': json.loads(json.dumps(settings, default=str))}
    return BarrierDesign(params=params, reference=BarrierReference.from_ocp(result), i_a=np.asarray(result.i_a),
                         gains=gains, ocp=ocp_stats, ocp_result=result)


def _gain_record(design):
    return {'alpha_decay': float(design.alpha_decay), 'theta_sector': float(design.theta_sector),
            'rho': float(design.rho), 'robust': str(design.robust), 'k_p': float(design.k_p),
            'k_d': float(design.k_d), 'gamma': float(design.gamma), 'hinf_norm': float(design.hinf_norm),
            'poles': [[float(np.real(p)), float(np.imag(p))] for p in design.closed_loop_poles],
            'status': str(design.status), 'solve_time_s': float(design.solve_time_s)}


def save_design(design, out_dir):
    """Write ``design.json`` and ``reference.csv`` into ``out_dir``; return the directory."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ref = design.reference
    with open(out_dir / 'reference.csv', 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(REFERENCE_COLUMNS)
        for row in zip(ref.t, ref.theta_m, ref.omega_m, ref.u_ff, design.i_a):
            writer.writerow([repr(float(v)) for v in row])
    document = {
        'format': FORMAT_VERSION,
        'system': 'barrier',
        'created': design.created,
        'params_hash': design.params_hash,
        'params': design.params.to_mapping(),
        'ocp': design.ocp,
        'gains': design.gains,
        'reference_file': 'reference.csv',
    }
    (out_dir / 'design.json').write_text(json.dumps(document, indent=2) + '\n')
    return out_dir


def load_design(path, where='reference.design'):
    """Read a design directory (or its ``design.json``).

    Raises
    ------
    ConfigError
        Naming ``where`` for a missing or malformed artifact.
    """
    path = Path(path)
    directory = path.parent if path.name == 'design.json' else path
    json_path = directory / 'design.json'
    if not directory.is_dir():
        raise ConfigError(where, f'no design directory {directory} (make one there with '
                                 f'`robust-control design barrier --out {directory}`)')
    try:
        document = json.loads(json_path.read_text())
    except FileNotFoundError:
        raise ConfigError(where, f'no design artifact in {directory} (expected design.json; make one with '
                                 f'`robust-control design barrier --out {directory}`)') from None
    except json.JSONDecodeError as exc:
        raise ConfigError(where, f'{json_path} is not valid JSON: {exc}') from None
    if document.get('format') != FORMAT_VERSION or document.get('system') != 'barrier':
        raise ConfigError(where, f'{json_path} is not a barrier design of format {FORMAT_VERSION}')
    try:
        params = BarrierParams.from_mapping(document['params'], where=f'{where}.params')
        columns = np.loadtxt(directory / document['reference_file'], delimiter=',', skiprows=1, ndmin=2)
        if columns.shape[1] != len(REFERENCE_COLUMNS):
            raise ValueError(f'expected {len(REFERENCE_COLUMNS)} columns, got {columns.shape[1]}')
        reference = BarrierReference(*columns[:, :4].T)
        design = BarrierDesign(params=params, reference=reference, i_a=columns[:, 4], gains=document['gains'],
                               ocp=document['ocp'], created=document.get('created', ''))
    except (KeyError, ValueError, OSError) as exc:
        raise ConfigError(where, f'{directory} is not a readable design artifact: {exc}') from None
    if document.get('params_hash') != design.params_hash:
        raise ConfigError(where, f'{json_path}: stored parameter hash does not match its parameters '
                                 '(the file was edited by hand?)')
    return design


def check_design_params(design, params, where='reference.design'):
    """Refuse a design made for other parameters than ``params``, naming the entries that differ."""
    if design.params_hash == params_hash(params):
        return
    mine, theirs = params.to_mapping(), design.params.to_mapping()
    differ = [f'{k} = {mine[k]:.6g} (design: {theirs[k]:.6g})' for k in mine if mine[k] != theirs[k]]
    raise ConfigError(where, f'the design was made for other parameters (hash {design.params_hash[:19]}..., '
                             f'these are {params_hash(params)[:19]}...); differing: {"; ".join(differ[:6])}'
                             f'{" ..." if len(differ) > 6 else ""}. Run `robust-control design barrier` for them.')
