"""The paper's evaluation of the boom barrier in batch: scenarios S0–S10 × five controllers (docs/evaluation.md).

Every run is built by the code the ROS nodes use — :func:`configure.build_plant` for the plant,
:func:`configure.controller_parts` for the control law and its reference, and
:func:`simulate.simulate_opening` for the closed loop — so a cell of the table is what
``robust-control run`` of that scenario would record, without the transport.

The controllers are frozen across scenarios (docs/evaluation.md): one design artifact supplies the OCP
reference, the feed-forward and the LMI gains; the scenarios vary the plant and the sensing only.
"""
import csv
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import yaml

from robust_control_ros.barrier import configure
from robust_control_ros.barrier.metrics import IMPACT_SPEED_LIMIT
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.barrier.reference import ReferenceSample
from robust_control_ros.barrier.simulate import simulate_opening
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path
from robust_control_ros.scenario import load_scenario

__all__ = ['SCENARIO_IDS', 'NOMINAL_SCENARIO', 'CHECK_TOLERANCE', 'BASELINE_GAINS', 'CHECK_VALUES_FILE',
           'EvaluationController', 'paper_controllers', 's0_check_controllers', 'ErrorSignFlip', 'EvaluationCase',
           'scenario_file_name', 'frozen_design', 'load_case', 'EvaluationTable', 'format_cell', 'evaluate_scenarios',
           'CheckResult', 'load_check_values', 'compare_with_check_values', 'comparison_markdown', 'impact_safety']

#: Scenario ids in the row order of the scenario table of docs/evaluation.md; the files are
#: ``config/scenarios/barrier_<id>.yaml``.
SCENARIO_IDS = ('S0', 'S0avg', 'S1', 'S2', 'S3', 'S4', 'S5', 'S6', 'S7', 'S8', 'S10', 'S9')
#: Scenario whose design artifact freezes the controllers of every scenario (docs/evaluation.md).
NOMINAL_SCENARIO = 'S0'
#: Relative tolerance of a reproduced check value (package rule, docs/evaluation.md).
CHECK_TOLERANCE = 0.15
#: Frozen production baseline (k_pb 1/rad, k_db s/rad) of the scenario table, whatever a re-run of the
#: tuning protocol returns (docs/evaluation.md).
BASELINE_GAINS = (0.16, 0.02)
CHECK_VALUES_FILE = ('barrier', 'check_values_6_5.yaml')


@dataclass(frozen=True)
class EvaluationController:
    """One column of the evaluation: a controller section as the controller node receives it.

    Attributes
    ----------
    key : str
        Identifier used in files and in the check values, e.g. ``'lmi_20_pi6'``.
    title : str
        Column heading, e.g. ``'LMI (20, π/6)'``.
    section : dict
        Resolved ``controller`` section: ``kind`` with either ``k_p``/``k_d``, a ``design_point``
        (``alpha_decay`` 1/s, ``theta_sector`` rad) or ``k_pb``/``k_db``; optional ``bias_correction``.
    proposed : bool
        True for the LMI-tuned feedback-linearising PD, the controller the safety goal is about.
    flip_error : bool
        Run the law on sign-flipped tracking errors (u_fb = −K e), see :class:`ErrorSignFlip`.
    """

    key: str
    title: str
    section: dict
    proposed: bool = False
    flip_error: bool = False


def _design_point(key, title, alpha_decay, theta_sector, bias_correction=False):
    section = {'kind': 'fl_pd', 'design_point': {'alpha_decay': float(alpha_decay),
                                                 'theta_sector': float(theta_sector)},
               'bias_correction': bias_correction}
    return EvaluationController(key, title, section, proposed=True)


def paper_controllers(baseline=BASELINE_GAINS):
    """The five controllers of docs/evaluation.md, in the column order of its scenario table.

    Parameters
    ----------
    baseline : (float, float)
        Production-PD gains (k_pb 1/rad, k_db s/rad); default the frozen (0.16, 0.02).

    Returns
    -------
    tuple of EvaluationController
        FF only (fl_pd with k_p = k_d = 0), LMI (10, π/6), LMI (20, π/6), LMI (30, π/18) (gains of
        the design's operating points, Fig. 10), baseline production PD (Sec. VII).
    """
    k_pb, k_db = baseline
    return (
        EvaluationController('ff', 'FF only', {'kind': 'fl_pd', 'k_p': 0.0, 'k_d': 0.0, 'bias_correction': False}),
        _design_point('lmi_10_pi6', 'LMI (10, π/6)', 10.0, math.pi / 6),
        _design_point('lmi_20_pi6', 'LMI (20, π/6)', 20.0, math.pi / 6),
        _design_point('lmi_30_pi18', 'LMI (30, π/18)', 30.0, math.pi / 18),
        EvaluationController('baseline', f'baseline ({k_pb:g}, {k_db:g})',
                             {'kind': 'production_pd', 'k_pb': float(k_pb), 'k_db': float(k_db)}),
    )


def s0_check_controllers(wrong_sign_gains=(3.385, 0.2677)):
    """The S0-only checks: bias-corrected inverse and wrong-sign feedback ((32) as printed).

    Parameters
    ----------
    wrong_sign_gains : (float, float)
        |K| of the wrong-sign design, V/rad and V s/rad: the LMI solved with b2 = +k_t/(R_a J_tot)
        returns K = −[3.385, 0.2677] at (10, π/6).

    Returns
    -------
    tuple of EvaluationController
        ``ff_bias`` (K = 0) and ``lmi_10_pi6_bias`` with ``bias_correction`` (request u − c(e) from
        (19), c(e) of ``driver.driver_bias``), and ``wrong_sign`` (K = −|K| through :class:`ErrorSignFlip`).

    Notes
    -----
    The control law refuses negative gains (they are never stabilising: (31) has −u_fb), so the
    wrong-sign loop runs the ordinary law with positive |K| on sign-flipped errors: u_ff + |K|(−e)
    is exactly u_ff + (−|K|) e, with the same feed-forward and the same measured back-EMF.
    """
    k_p, k_d = wrong_sign_gains
    return (
        EvaluationController('ff_bias', 'FF only, bias-corrected',
                             {'kind': 'fl_pd', 'k_p': 0.0, 'k_d': 0.0, 'bias_correction': True}),
        _design_point('lmi_10_pi6_bias', 'LMI (10, π/6), bias-corrected', 10.0, math.pi / 6, bias_correction=True),
        EvaluationController('wrong_sign', f'wrong-sign K = [−{k_p:g}, −{k_d:g}]',
                             {'kind': 'fl_pd', 'k_p': float(k_p), 'k_d': float(k_d), 'bias_correction': False},
                             flip_error=True),
    )


class ErrorSignFlip:
    """A control law run on sign-flipped tracking errors: the closed loop of the gain −K ((32) as printed).

    Parameters
    ----------
    law : FeedbackLinearisingPD
        The law with the positive gains |K|.

    Notes
    -----
    The reference handed to the law is mirrored about the measurement, θ' = 2θ̂ − θ*, ω' = 2ω̂ − ω*,
    with u_ff unchanged, so the law sees e' = −e and requests u = u_ff − |K| e through the same
    inverse (19) at the same measured back-EMF. Used only for the sign check of (31)/(32).
    """

    def __init__(self, law):
        self.law = law

    def update(self, t, measurement, ref):
        """Command of ``law`` for the errors −e (arguments as the law's ``update``)."""
        if hasattr(ref, 'sample'):
            ref = ref.sample(t)
        mirrored = ReferenceSample(ref.t, 2.0 * measurement.theta_m - ref.theta_m,
                                   2.0 * measurement.omega_m - ref.omega_m, ref.u_ff)
        command = self.law.update(t, measurement, mirrored)
        return replace(command, e_theta=-command.e_theta, e_omega=-command.e_omega)


@dataclass(frozen=True, eq=False)
class EvaluationCase:
    """A scenario ready to run: its plant and the frozen design the controllers take.

    Attributes
    ----------
    scenario_id : str
        Row label, e.g. ``'S3'``.
    scenario : Scenario
        The loaded, validated scenario file.
    plant_params : BarrierParams
        The scenario's parameter set (mismatch is applied on top by :func:`configure.build_plant`).
    design : BarrierDesign
        Reference, feed-forward and gains; its ``params`` are the controllers' model.
    """

    scenario_id: str
    scenario: object
    plant_params: object
    design: object

    @property
    def duration(self):
        return self.scenario.duration

    def build_plant(self):
        """The scenario's simulated plant (numba integrator), as the plant-simulator node builds it."""
        return configure.build_plant(self.plant_params, self.scenario.sections['plant'])

    def build_law(self, controller):
        """Control law and reference of ``controller`` on this case, as the controller node builds them."""
        sections = dict(self.scenario.sections, controller=controller.section)
        law, reference, _ = configure.controller_parts(self.design.params, sections, self.duration, self.design)
        return (ErrorSignFlip(law) if controller.flip_error else law), reference

    def run(self, controller, plant=None):
        """Closed-loop opening of ``controller``; ``plant`` (reset here) saves rebuilding it.

        Returns
        -------
        ClosedLoopLog
        """
        law, reference = self.build_law(controller)
        plant = plant or self.build_plant()
        plant.reset()
        return simulate_opening(plant, law, reference, self.duration)


def scenario_file_name(scenario):
    """``'S3'`` -> ``'barrier_S3'``; names and paths are returned unchanged."""
    return f'barrier_{scenario}' if scenario in SCENARIO_IDS else scenario


def _scenario_id(scenario):
    name = scenario.name
    return name[len('barrier_'):] if name.startswith('barrier_') else name


def _load(name, design_dir=None):
    """Load a scenario, with ``reference.design`` pointed at ``design_dir`` if given."""
    overrides = {'reference': {'design': str(Path(design_dir).resolve())}} if design_dir is not None else None
    return load_scenario(scenario_file_name(name), overrides=overrides)


def frozen_design(design_dir=None):
    """The design every evaluation run uses: ``design_dir``, else the artifact named by scenario S0.

    Raises
    ------
    ConfigError
        If the artifact is missing or made for other parameters than S0's.
    """
    scenario = _load(NOMINAL_SCENARIO, design_dir)
    params = BarrierParams.from_mapping(scenario.sections['params'])
    design = configure.load_reference_design(params, scenario.sections['reference'])
    if design is None:
        raise ConfigError('reference.design', f'scenario {scenario.name} must name a design artifact, not "fresh"')
    return design


def load_case(name, design=None, design_dir=None):
    """Prepare one scenario of the evaluation.

    Parameters
    ----------
    name : str
        Scenario id (``'S7'``), scenario name (``'barrier_S7'``) or path to a scenario file.
    design : BarrierDesign, optional
        The frozen design; default :func:`frozen_design` (``design_dir``).
    design_dir : str or Path, optional
        A design directory that replaces the one the scenario files name.

    Returns
    -------
    EvaluationCase

    Notes
    -----
    A scenario that names a design artifact is checked against it by the loader (same parameter
    hash) and runs with its own artifact. A scenario with ``design: fresh`` runs with the frozen
    design: the controllers stay those of S0 and only the plant takes the scenario's parameters
    (docs/evaluation.md). Plant-only changes such as S7's n_br are ``plant.params_override`` entries.
    """
    scenario = _load(name, design_dir)
    params = BarrierParams.from_mapping(scenario.sections['params'])
    own = configure.load_reference_design(params, scenario.sections['reference'])
    design = own or design or frozen_design(design_dir)
    return EvaluationCase(_scenario_id(scenario), scenario, params, design)


@dataclass
class EvaluationTable:
    """Metrics of every (scenario, controller) cell.

    Attributes
    ----------
    scenarios : tuple of str
        Scenario ids in row order.
    controllers : tuple of EvaluationController
        Columns.
    metrics : dict
        ``(scenario_id, controller_key) -> dict`` of opening metrics
        (see :func:`~robust_control_ros.barrier.metrics.opening_metrics`).
    logs : dict
        ``(scenario_id, controller_key) -> ClosedLoopLog`` (empty if not kept).
    descriptions : dict
        ``scenario_id -> description`` of the scenario file.
    wall_time_s : float
        Wall time of the whole evaluation, s.
    """

    scenarios: tuple
    controllers: tuple
    metrics: dict
    logs: dict = field(default_factory=dict)
    descriptions: dict = field(default_factory=dict)
    wall_time_s: float = 0.0

    def cell(self, scenario, controller):
        """Metrics of one cell (``controller`` by key)."""
        return self.metrics[(scenario, controller)]

    def controller(self, key):
        for controller in self.controllers:
            if controller.key == key:
                return controller
        raise KeyError(key)

    def rows(self):
        """One flat dict per cell: ``scenario``, ``controller``, then every metric."""
        return [dict(scenario=s, controller=c.key, **self.metrics[(s, c.key)])
                for s in self.scenarios for c in self.controllers]

    def to_json(self):
        """JSON-serialisable content (no logs)."""
        return {'scenarios': list(self.scenarios),
                'controllers': [{'key': c.key, 'title': c.title, 'section': c.section, 'proposed': c.proposed,
                                 'flip_error': c.flip_error} for c in self.controllers],
                'descriptions': self.descriptions, 'cells': self.rows(), 'wall_time_s': self.wall_time_s}

    def write_csv(self, path):
        rows = self.rows()
        with open(path, 'w', newline='') as stream:
            writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
            writer.writeheader()
            for row in rows:
                writer.writerow({k: ('' if v is None else v) for k, v in row.items()})
        return path

    def paper_layout(self):
        """Markdown table in the layout of docs/evaluation.md: NRMSE window (/ literal on S0, S0avg); FF impacts."""
        head = '| scenario | ' + ' | '.join(c.title for c in self.controllers) + ' |'
        lines = [head, '|' + '---|' * (len(self.controllers) + 1)]
        for s in self.scenarios:
            cells = [_paper_cell(self.metrics[(s, c.key)], literal=s in ('S0', 'S0avg')) for c in self.controllers]
            lines.append(f'| {s} | ' + ' | '.join(cells) + ' |')
        return '\n'.join(lines)

    def details(self):
        """Markdown table of the timing, impact, current and oscillation figures of every cell."""
        lines = ['| scenario | controller | t99 [s] | t_stop [s] | impact [rad/s] | max mean i [A] | '
                 'max inst. i [A] | speed peaks | final angle [deg] |', '|' + '---|' * 9]
        for s in self.scenarios:
            for c in self.controllers:
                m = self.metrics[(s, c.key)]
                lines.append(f'| {s} | {c.title} | {format_cell(m["t99"], "{:.2f}")} | {format_cell(m["t_stop"], "{:.2f}")} | '
                             f'{format_cell(m["impact_speed_bar"], "{:.4f}")} | {format_cell(m["max_current_mean"], "{:.1f}")} | '
                             f'{format_cell(m["max_current_inst"], "{:.1f}")} | {format_cell(m["speed_peaks"], "{}")} | '
                             f'{format_cell(m["final_angle_deg"], "{:.2f}")} |')
        return '\n'.join(lines)


def format_cell(value, fmt):
    """``value`` formatted by ``fmt`` for a table cell, or an em dash for a metric that does not exist."""
    return '—' if value is None else fmt.format(value)


def _paper_cell(m, literal):
    text = format_cell(m['nrmse_window'], '{:.4f}')
    if literal:
        text += ' / ' + format_cell(m['nrmse_literal'], '{:.4f}')
    if m['impact_speed_bar'] is not None and m['impact_speed_bar'] > IMPACT_SPEED_LIMIT:
        text += f', stop {m["impact_speed_bar"]:.3f} rad/s at {m["t_stop"]:.2f} s'
    return text


def evaluate_scenarios(names=None, controllers=None, *, design_dir=None, keep_logs=True, progress=None):
    """Run every (scenario, controller) pair and collect the opening metrics (:mod:`.metrics`).

    Parameters
    ----------
    names : sequence of str, optional
        Scenario ids, names or paths; default :data:`SCENARIO_IDS` (S0, S0avg, S1–S10).
    controllers : sequence of EvaluationController, optional
        Default :func:`paper_controllers`.
    design_dir : str or Path, optional
        Design directory to use instead of the one the scenario files name.
    keep_logs : bool
        Keep every per-period log (for plots); about 70 kB per cell.
    progress : callable, optional
        Receives one line per scenario.

    Returns
    -------
    EvaluationTable

    Raises
    ------
    ConfigError
        For an unknown scenario, a missing or mismatching design artifact, or a design point the
        artifact does not hold.
    """
    names = tuple(names or SCENARIO_IDS)
    controllers = tuple(controllers or paper_controllers())
    say = progress or (lambda text: None)
    start = time.perf_counter()
    design = frozen_design(design_dir)
    metrics, logs, descriptions, order = {}, {}, {}, []
    for index, name in enumerate(names, 1):
        t0 = time.perf_counter()
        case = load_case(name, design, design_dir)
        plant = case.build_plant()
        order.append(case.scenario_id)
        descriptions[case.scenario_id] = case.scenario.description
        for controller in controllers:
            log = case.run(controller, plant)
            metrics[(case.scenario_id, controller.key)] = log.metrics()
            if keep_logs:
                logs[(case.scenario_id, controller.key)] = log
        say(f'[evaluate] {index}/{len(names)} {case.scenario_id}: {len(controllers)} controllers in '
            f'{time.perf_counter() - t0:.2f} s')
    return EvaluationTable(tuple(order), controllers, metrics, logs, descriptions, time.perf_counter() - start)


# ---------------------------------------------------------------------------------------------- check values
@dataclass(frozen=True)
class CheckResult:
    """One reproduced check value.

    Attributes
    ----------
    scenario, controller, metric : str
        Cell and metric name (as in :func:`opening_metrics`).
    expected : float
        Expected (check) value.
    measured : float or None
        Reproduced value (None if the metric is undefined, e.g. no stop contact).
    rel_error : float or None
        (measured − expected)/|expected|.
    passed : bool
        |rel_error| ≤ tolerance.
    """

    scenario: str
    controller: str
    metric: str
    expected: float
    measured: object
    rel_error: object
    passed: bool


def load_check_values(path=None):
    """The package's check values: scenario table, S0 checks, baseline (``config/barrier/check_values_6_5.yaml``).

    Returns
    -------
    dict
        ``tolerance``, ``table`` and ``s0_checks`` (``scenario -> controller key -> metric -> value``),
        ``baseline_protocol``.
    """
    path = Path(path) if path is not None else config_path(*CHECK_VALUES_FILE)
    try:
        return yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError('check_values', f'cannot read {path}: {exc}') from None


def compare_with_check_values(table, expected=None, rel_tol=None):
    """Relative error of every cell of ``table`` that has a check value.

    Parameters
    ----------
    table : EvaluationTable
    expected : dict, optional
        ``scenario -> controller key -> metric -> value``; default the scenario table of
        :func:`load_check_values`. Cells absent from ``table`` are skipped.
    rel_tol : float, optional
        Accepted |relative error|; default the file's tolerance, 0.15 (docs/evaluation.md).

    Returns
    -------
    list of CheckResult
    """
    if expected is None or rel_tol is None:
        values = load_check_values()
        expected = values['table'] if expected is None else expected
        rel_tol = float(values.get('tolerance', CHECK_TOLERANCE)) if rel_tol is None else rel_tol
    results = []
    for scenario, by_controller in expected.items():
        for controller, by_metric in by_controller.items():
            if (scenario, controller) not in table.metrics:
                continue
            cell = table.metrics[(scenario, controller)]
            for metric, value in by_metric.items():
                measured = cell.get(metric)
                if measured is None:
                    results.append(CheckResult(scenario, controller, metric, float(value), None, None, False))
                    continue
                rel = (float(measured) - float(value)) / abs(float(value))
                results.append(CheckResult(scenario, controller, metric, float(value), float(measured), rel,
                                           abs(rel) <= rel_tol))
    return results


def comparison_markdown(results, rel_tol=CHECK_TOLERANCE):
    """Markdown table of check results, pass/fail at ±``rel_tol``."""
    lines = [f'| scenario | controller | metric | value | reproduced | rel. error | ±{rel_tol:.0%} |', '|' + '---|' * 7]
    for r in results:
        lines.append(f'| {r.scenario} | {r.controller} | {r.metric} | {r.expected:g} | '
                     f'{format_cell(r.measured, "{:.4g}")} | {format_cell(r.rel_error, "{:+.1%}")} | '
                     f'{"pass" if r.passed else "FAIL"} |')
    return '\n'.join(lines)


def impact_safety(table):
    """Cells of the proposed controllers whose first open-stop contact exceeds 0.05 rad/s (safety target,
    docs/evaluation.md).

    Returns
    -------
    list of (scenario, controller key, impact speed rad/s)
        Empty when the PROPOSED safety target holds everywhere.
    """
    return [(s, c.key, table.metrics[(s, c.key)]['impact_speed_bar'])
            for s in table.scenarios for c in table.controllers
            if c.proposed and not table.metrics[(s, c.key)]['impact_ok']]
