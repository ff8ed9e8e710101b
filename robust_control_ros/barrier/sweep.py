"""Robustness sweep: the frozen controllers on random barriers (the S-scenarios' mismatch, docs/evaluation.md, widened to a population).

Each random plant is S0's switched plant with the inertia (J_scale), the friction (fr_scale), the
torque constant k_t and the armature resistance R_a each drawn uniformly within ±20 % of nominal,
and a constant wind torque drawn uniformly in ±10 N·m at the bar. The controllers keep the nominal
model and the nominal design (reference, feed-forward and LMI gains): every change is a plant-only
change, as in the scenarios. Each plant runs the three LMI operating points and the frozen
production baseline; the headline "proposed" controller is LMI (20, π/6), the point the paper's
S0 run and the nodes' default scenario use.
"""
import csv
import json
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from robust_control_ros.barrier.evaluation import NOMINAL_SCENARIO, load_case, paper_controllers
from robust_control_ros.barrier.metrics import IMPACT_SPEED_LIMIT
from robust_control_ros.errors import ConfigError

__all__ = ['PARAMETER_SPREAD', 'WIND_SPREAD', 'PROPOSED', 'SUMMARY_METRICS', 'PERCENTILES', 'MAX_PLANTS', 'SweepPlant',
           'draw_plants', 'SweepResult', 'run_sweep', 'checked_design_dir', 'run_sweep_command', 'main']

#: Half-width of the uniform relative spread of J, friction, k_t and R_a.
PARAMETER_SPREAD = 0.20
#: Half-width of the uniform constant wind torque at the bar, N·m (positive opposes the opening).
WIND_SPREAD = 10.0
#: Controller whose figures headline the sweep.
PROPOSED = 'lmi_20_pi6'
#: Figures summarised by percentiles and worst case.
SUMMARY_METRICS = ('nrmse_window', 'impact_speed_bar', 'max_current_mean')
PERCENTILES = (5, 50, 95)
MAX_PLANTS = 100000


@dataclass(frozen=True)
class SweepPlant:
    """One random plant.

    Attributes
    ----------
    J_scale, fr_scale : float
        Inertia and friction multipliers (the plant mismatch of the scenarios, docs/scenarios.md).
    k_t_scale, R_a_scale : float
        Multipliers of the plant's torque constant and armature resistance.
    tau_w0 : float
        Constant wind torque at the bar, N·m, positive opposing the opening.
    """

    J_scale: float
    fr_scale: float
    k_t_scale: float
    R_a_scale: float
    tau_w0: float

    def apply(self, case):
        """``case`` with this plant: k_t, R_a replaced in the plant's parameters, mismatch and wind set.

        The controllers of the returned case keep ``case.design`` (the nominal model).
        """
        params = replace(case.plant_params, k_t=case.plant_params.k_t * self.k_t_scale,
                         R_a=case.plant_params.R_a * self.R_a_scale)
        plant = dict(case.scenario.sections['plant'],
                     mismatch={'J_scale': self.J_scale, 'fr_scale': self.fr_scale},
                     wind={'tau_w0': self.tau_w0, 'tau_w1': 0.0, 'f_w': 0.5})
        scenario = replace(case.scenario, sections=dict(case.scenario.sections, plant=plant))
        return replace(case, scenario=scenario, plant_params=params)


def draw_plants(n, seed=0):
    """``n`` random plants from ``numpy.random.default_rng(seed)``.

    The same seed gives the same plants, and the first k plants of a sweep of n > k are those of
    the sweep of k, so a short run reproduces the start of a long one.

    Raises
    ------
    ConfigError
        Naming ``n`` if it is not an integer in [1, 100000].
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_PLANTS:
        raise ConfigError('n', f'must be an integer in [1, {MAX_PLANTS}], got {n!r}')
    unit = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, 5))   # one row per plant: prefix-stable
    return tuple(SweepPlant(*(1.0 + PARAMETER_SPREAD * row[:4]).tolist(), float(WIND_SPREAD * row[4])) for row in unit)


def _percentiles(values):
    a = np.asarray(values, dtype=float)
    stats = {f'p{q}': float(np.percentile(a, q)) for q in PERCENTILES}
    stats['worst'] = float(np.max(a))
    return stats


@dataclass
class SweepResult:
    """Metrics of every controller on every random plant.

    Attributes
    ----------
    plants : tuple of SweepPlant
    controllers : tuple of EvaluationController
    metrics : dict
        ``controller key -> list`` of opening metric dicts (docs/evaluation.md), one per plant.
    seed : int
    wall_time_s : float
        Wall time of the sweep, s.
    """

    plants: tuple
    controllers: tuple
    metrics: dict
    seed: int = 0
    wall_time_s: float = 0.0
    proposed: str = PROPOSED
    _stats: dict = field(default=None, repr=False)

    def values(self, key, metric):
        """Array of ``metric`` over the plants for controller ``key``; a missing stop contact counts as 0 rad/s."""
        rows = self.metrics[key]
        if metric == 'impact_speed_bar':
            return np.array([m[metric] or 0.0 for m in rows])
        return np.array([np.nan if m[metric] is None else m[metric] for m in rows], dtype=float)

    def statistics(self):
        """``controller key -> {metric: {p5, p50, p95, worst}, 'contacts': n, 'impact_violations': n}``."""
        if self._stats is None:
            stats = {}
            for c in self.controllers:
                entry = {metric: _percentiles(self.values(c.key, metric)) for metric in SUMMARY_METRICS}
                entry['contacts'] = int(sum(m['impact_speed_bar'] is not None for m in self.metrics[c.key]))
                entry['impact_violations'] = int(sum(not m['impact_ok'] for m in self.metrics[c.key]))
                entry['oscillating'] = int(sum((m['speed_peaks'] or 0) > 1 for m in self.metrics[c.key]))
                stats[c.key] = entry
            self._stats = stats
        return self._stats

    def impact_violations(self, proposed_only=True):
        """``(plant index, controller key, impact speed)`` of every contact faster than 0.05 rad/s."""
        return [(i, c.key, m['impact_speed_bar']) for c in self.controllers if c.proposed or not proposed_only
                for i, m in enumerate(self.metrics[c.key]) if not m['impact_ok']]

    def to_markdown(self):
        """Percentile table (5/50/95 % and worst case) of every controller."""
        lines = [f'Sweep of {len(self.plants)} random plants (seed {self.seed}): J, friction, k_t, R_a each '
                 f'uniform in ±{PARAMETER_SPREAD:.0%}, constant wind uniform in ±{WIND_SPREAD:g} N·m; '
                 f'{self.wall_time_s:.1f} s.', '',
                 '| controller | NRMSE window p5 / p50 / p95 / worst | impact speed [rad/s] p50 / p95 / worst '
                 '(contacts) | max mean current [A] p5 / p50 / p95 / worst | > 0.05 rad/s | oscillating |',
                 '|---|---|---|---|---|---|']
        for c in self.controllers:
            s = self.statistics()[c.key]
            n, i, cur = s['nrmse_window'], s['impact_speed_bar'], s['max_current_mean']
            lines.append(f'| {c.title} | {n["p5"]:.4f} / {n["p50"]:.4f} / {n["p95"]:.4f} / {n["worst"]:.4f} | '
                         f'{i["p50"]:.4f} / {i["p95"]:.4f} / {i["worst"]:.4f} ({s["contacts"]}) | '
                         f'{cur["p5"]:.1f} / {cur["p50"]:.1f} / {cur["p95"]:.1f} / {cur["worst"]:.1f} | '
                         f'{s["impact_violations"]} | {s["oscillating"]} |')
        return '\n'.join(lines)

    def to_json(self):
        return {'n': len(self.plants), 'seed': self.seed, 'wall_time_s': self.wall_time_s, 'proposed': self.proposed,
                'parameter_spread': PARAMETER_SPREAD, 'wind_spread_Nm': WIND_SPREAD,
                'impact_speed_limit': IMPACT_SPEED_LIMIT, 'statistics': self.statistics(),
                'impact_violations': self.impact_violations(),
                'controllers': [{'key': c.key, 'title': c.title, 'section': c.section} for c in self.controllers]}

    def write_csv(self, path):
        """One row per (plant, controller): the plant's draws, then its metrics."""
        keys = list(self.metrics[self.controllers[0].key][0])
        with open(path, 'w', newline='') as stream:
            writer = csv.writer(stream)
            writer.writerow(['plant', 'controller', *asdict(self.plants[0]), *keys])
            for c in self.controllers:
                for i, (plant, m) in enumerate(zip(self.plants, self.metrics[c.key])):
                    writer.writerow([i, c.key, *asdict(plant).values(),
                                     *('' if m[k] is None else m[k] for k in keys)])
        return path


def run_sweep(n=200, seed=0, *, controllers=None, design_dir=None, progress=None):
    """Run the frozen controllers on ``n`` random plants (see the module notes).

    Parameters
    ----------
    n : int
        Number of plants, in [1, 100000].
    seed : int
        Seed of the plant draws.
    controllers : sequence of EvaluationController, optional
        Default: LMI (10, π/6), LMI (20, π/6), LMI (30, π/18) and the baseline (0.16, 0.02).
    design_dir : str or Path, optional
        Design directory to use instead of S0's.
    progress : callable, optional
        Receives a line every 10 % of the plants.

    Returns
    -------
    SweepResult

    Raises
    ------
    ConfigError
        For a bad ``n`` or a missing design artifact.
    """
    if design_dir is not None:
        checked_design_dir(design_dir)
    plants = draw_plants(n, seed)
    controllers = tuple(controllers or (c for c in paper_controllers() if c.key != 'ff'))
    say = progress or (lambda text: None)
    start = time.perf_counter()
    nominal = load_case(NOMINAL_SCENARIO, design_dir=design_dir)
    metrics = {c.key: [] for c in controllers}
    step = max(1, n // 10)
    for index, sample in enumerate(plants, 1):
        case = sample.apply(nominal)
        plant = case.build_plant()
        for controller in controllers:
            metrics[controller.key].append(case.run(controller, plant).metrics())
        if index % step == 0 or index == n:
            say(f'[sweep] {index}/{n} plants, {time.perf_counter() - start:.1f} s')
    return SweepResult(plants, controllers, metrics, seed, time.perf_counter() - start)


def checked_design_dir(design_dir, field='--design'):
    """``design_dir`` as a Path if it exists; ConfigError naming it and the command that makes it otherwise."""
    path = Path(design_dir)
    if not path.exists():
        raise ConfigError(field, f'no design directory {path} (make one there with '
                                 f'`robust-control design barrier --out {path}`)')
    return path


def _violations_markdown(result, violations):
    if not violations:
        return ''
    lines = ['| plant | controller | impact [rad/s] | J_scale | fr_scale | k_t_scale | R_a_scale | tau_w0 [N·m] |',
             '|---|---|---|---|---|---|---|---|']
    for i, key, speed in sorted(violations):
        p = result.plants[i]
        lines.append(f'| {i} | {key} | {speed:.3f} | {p.J_scale:.3f} | {p.fr_scale:.3f} | {p.k_t_scale:.3f} | '
                     f'{p.R_a_scale:.3f} | {p.tau_w0:+.2f} |')
    return '\n'.join(lines) + '\n\n'


def run_sweep_command(n, out_dir, seed=0, design_dir=None):
    """``robust-control sweep barrier``: run :func:`run_sweep`, write the results, print the summary.

    Parameters
    ----------
    n : int
        Number of random plants.
    out_dir : str or Path
        Written: ``sweep.md``, ``sweep.json``, ``sweep.csv`` and ``sweep.png`` (ECDFs).
    seed : int
        Seed of the draws.
    design_dir : str or Path, optional
        Design artifact to run instead of the one scenario S0 names.

    Returns
    -------
    int
        0 if no proposed (LMI) controller reaches the open stop faster than 0.05 rad/s on any
        plant, 1 otherwise.
    """
    from robust_control_ros.barrier.evaluation_plots import plot_sweep

    if design_dir is not None:
        checked_design_dir(design_dir)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    result = run_sweep(n, seed, design_dir=design_dir, progress=lambda text: print(text, flush=True))
    (out_dir / 'sweep.json').write_text(json.dumps(result.to_json(), indent=2) + '\n')
    result.write_csv(out_dir / 'sweep.csv')
    figure = plot_sweep(result, out_dir / 'sweep.png')
    violations = result.impact_violations()
    plants = sorted({i for i, _, _ in violations})
    verdict = ('the proposed controllers never reach the open stop faster than '
               f'{IMPACT_SPEED_LIMIT} rad/s' if not violations else
               f'impact target {IMPACT_SPEED_LIMIT} rad/s MISSED by the proposed controllers on {len(plants)} of '
               f'{len(result.plants)} plants ({len(violations)} runs, worst '
               f'{max(v for _, _, v in violations):.3f} rad/s; listed in sweep.md)')
    (out_dir / 'sweep.md').write_text(f'# Robustness sweep\n\n{result.to_markdown()}\n\nSafety: {verdict}.\n\n'
                                      + _violations_markdown(result, violations)
                                      + f'![sweep]({figure.name})\n')
    print()
    print(result.to_markdown())
    print()
    print(f'safety: {verdict}')
    print(f'results in {out_dir.resolve()}')
    return 0 if not violations else 1


def main(argv=None):
    """``python -m robust_control_ros.barrier.sweep [N] [OUT_DIR] [SEED]``."""
    argv = sys.argv[1:] if argv is None else argv
    n = int(argv[0]) if argv else 200
    return run_sweep_command(n, argv[1] if len(argv) > 1 else 'results/sweep', int(argv[2]) if len(argv) > 2 else 0)


if __name__ == '__main__':
    sys.exit(main())
