"""Manual-tuning protocol of the production PD baseline on scenario S0 (docs/evaluation.md).

The paper (Sec. VII) says only that its production controller is a model-free PD, given the same reference
and tuned by hand; this protocol stands in for that hand tuning. It emulates a technician who tunes the
model-free PD δ = clip(k_pb e_θ + k_db e_ω, 0, 1) by trying a 7 × 6 grid of gains on the nominal plant,
keeps the pairs that look acceptable (criteria i–iv) and takes the one that tracks best. The protocol is
generous to the baseline: it is tuned on exactly the plant and reference it is then judged on.
"""
import math
from dataclasses import dataclass

import numpy as np

from robust_control_ros.barrier.evaluation import NOMINAL_SCENARIO, EvaluationController, load_case
from robust_control_ros.barrier.metrics import OPEN_FRACTION

__all__ = ['KP_GRID', 'KD_GRID', 'T99_FACTOR', 'IMPACT_LIMIT', 'CURRENT_FACTOR', 'BaselineTrial', 'BaselineTuning',
           'reference_t99', 'rejections', 'tune_baseline']

#: Position gains k_pb tried, 1/rad (motor side).
KP_GRID = (0.0, 0.005, 0.01, 0.02, 0.04, 0.08, 0.16)
#: Speed gains k_db tried, s/rad.
KD_GRID = (0.0025, 0.005, 0.01, 0.02, 0.04, 0.08)
#: (ii) t99 of the closed loop at most this multiple of the reference's t99.
T99_FACTOR = 1.2
#: (iii) bar speed at the open stop, if it is hit, rad/s.
IMPACT_LIMIT = 0.1
#: (iv) max period-mean current as a multiple of the OCP's current bound 0.5 i_aM.
CURRENT_FACTOR = 1.1


@dataclass(frozen=True)
class BaselineTrial:
    """One gain pair of the grid.

    Attributes
    ----------
    k_pb, k_db : float
        Gains, 1/rad and s/rad.
    metrics : dict
        Metrics of the S0 run (:func:`robust_control_ros.barrier.metrics.opening_metrics`).
    rejections : tuple of str
        The criteria (i)–(iv) the run fails, each with the offending figure; empty if accepted.
    """

    k_pb: float
    k_db: float
    metrics: dict
    rejections: tuple

    @property
    def accepted(self):
        return not self.rejections


@dataclass(frozen=True)
class BaselineTuning:
    """Outcome of the protocol.

    Attributes
    ----------
    trials : tuple of BaselineTrial
        Every pair, k_pb-major in grid order.
    reference_t99 : float
        First t_k with the reference bar angle ≥ 0.99 π/2, s.
    t99_limit, current_limit : float
        Limits of criteria (ii) (s) and (iv) (A).
    """

    trials: tuple
    reference_t99: float
    t99_limit: float
    current_limit: float

    @property
    def accepted(self):
        """Accepted pairs, best (lowest window NRMSE) first."""
        return tuple(sorted((t for t in self.trials if t.accepted), key=lambda t: t.metrics['nrmse_window']))

    @property
    def winner(self):
        """The accepted pair with the lowest window NRMSE, or None if none is accepted."""
        accepted = self.accepted
        return accepted[0] if accepted else None

    def summary(self):
        """One line: how many pairs were accepted and which won."""
        best = self.winner
        if best is None:
            return f'0 of {len(self.trials)} pairs accepted'
        others = ', '.join(f'({t.k_pb:g}, {t.k_db:g}) {t.metrics["nrmse_window"]:.5f}' for t in self.accepted[1:])
        return (f'{len(self.accepted)} of {len(self.trials)} pairs accepted; winner (k_pb, k_db) = '
                f'({best.k_pb:g}, {best.k_db:g}) with window NRMSE {best.metrics["nrmse_window"]:.5f}'
                + (f'; then {others}' if others else ''))

    def to_json(self):
        return {'reference_t99': self.reference_t99, 't99_limit': self.t99_limit,
                'current_limit': self.current_limit,
                'winner': None if self.winner is None else [self.winner.k_pb, self.winner.k_db],
                'accepted': [[t.k_pb, t.k_db] for t in self.accepted],
                'trials': [{'k_pb': t.k_pb, 'k_db': t.k_db, 'accepted': t.accepted, 'rejections': list(t.rejections),
                            'metrics': t.metrics} for t in self.trials]}

    def to_markdown(self):
        """Grid of window NRMSE, accepted pairs in bold, rejected ones with the failed criteria."""
        kds = sorted({t.k_db for t in self.trials})
        kps = sorted({t.k_pb for t in self.trials})
        by_pair = {(t.k_pb, t.k_db): t for t in self.trials}
        lines = ['# Baseline tuning protocol on S0', '', self.summary(), '',
                 f'Limits: (i) one speed peak; (ii) t99 ≤ {self.t99_limit:.3f} s '
                 f'({T99_FACTOR} × reference t99 {self.reference_t99:.2f} s); (iii) impact ≤ {IMPACT_LIMIT} rad/s '
                 f'if the stop is hit; (iv) max period-mean current ≤ {self.current_limit:.2f} A.', '',
                 'Window NRMSE; **accepted**; otherwise the failed criteria.', '',
                 '| k_pb \\ k_db | ' + ' | '.join(f'{kd:g}' for kd in kds) + ' |', '|' + '---|' * (len(kds) + 1)]
        for kp in kps:
            cells = []
            for kd in kds:
                t = by_pair[(kp, kd)]
                value = t.metrics['nrmse_window']
                text = '—' if value is None else f'{value:.4f}'
                failed = ' '.join(r.split(':')[0] for r in t.rejections)
                cells.append(f'**{text}**' if t.accepted else f'{text} {failed}')
            lines.append(f'| {kp:g} | ' + ' | '.join(cells) + ' |')
        return '\n'.join(lines)


def reference_t99(reference, params):
    """First sample time at which the reference bar angle N_g θ_m* reaches 0.99 π/2, s (None if never)."""
    hits = np.flatnonzero(params.N_g * np.asarray(reference.theta_m) >= OPEN_FRACTION * 0.5 * math.pi)
    return float(reference.t[hits[0]]) if hits.size else None


def rejections(metrics, t99_limit, current_limit):
    """Criteria (i)–(iv) of the protocol (module constants) that a run fails, each as ``'(n): reason'``.

    Parameters
    ----------
    metrics : dict
        Metrics of the run (:func:`robust_control_ros.barrier.metrics.opening_metrics`).
    t99_limit : float
        Criterion (ii) bound on t99, s.
    current_limit : float
        Criterion (iv) bound on the max period-mean current, A.
    """
    failed = []
    if metrics['speed_peaks'] != 1:
        failed.append(f'(i): {metrics["speed_peaks"]} speed peaks')
    if metrics['t99'] is None or metrics['t99'] > t99_limit:
        failed.append('(ii): never reaches 99 %' if metrics['t99'] is None else f'(ii): t99 {metrics["t99"]:.2f} s')
    if metrics['impact_speed_bar'] is not None and metrics['impact_speed_bar'] > IMPACT_LIMIT:
        failed.append(f'(iii): impact {metrics["impact_speed_bar"]:.3f} rad/s')
    if metrics['max_current_mean'] > current_limit:
        failed.append(f'(iv): {metrics["max_current_mean"]:.2f} A')
    return tuple(failed)


def tune_baseline(scenario=NOMINAL_SCENARIO, *, kp_grid=KP_GRID, kd_grid=KD_GRID, design_dir=None):
    """Run the protocol: every pair of the grid on ``scenario``, judged by criteria (i)–(iv).

    Parameters
    ----------
    scenario : str
        Scenario to tune on; S0 (nominal switched plant, ideal sensing, OCP reference).
    kp_grid, kd_grid : sequence of float
        Gains tried, 1/rad and s/rad; default the 7 × 6 grid :data:`KP_GRID` × :data:`KD_GRID`.
    design_dir : str or Path, optional
        Design directory (reference) to use instead of the scenario's.

    Returns
    -------
    BaselineTuning
        With the nominal design 3 of 42 pairs are accepted: (0.16, 0.02) wins with window NRMSE 0.04385,
        just ahead of (0.08, 0.04) with 0.04387 (docs/evaluation.md). The margin is thin: the grid's best
        tracker (0.16, 0.04) fails criterion (iv) alone, at 11.28 A against 11.0 A. This is why the
        evaluation freezes (0.16, 0.02) whatever this returns.
    """
    case = load_case(scenario, design_dir=design_dir)
    params = case.design.params
    t99_ref = reference_t99(case.design.reference, params)
    t99_limit = T99_FACTOR * t99_ref if t99_ref is not None else math.inf
    current_limit = CURRENT_FACTOR * 0.5 * params.i_aM
    plant = case.build_plant()
    trials = []
    for k_pb in kp_grid:
        for k_db in kd_grid:
            controller = EvaluationController(f'pd_{k_pb:g}_{k_db:g}', f'production PD ({k_pb:g}, {k_db:g})',
                                              {'kind': 'production_pd', 'k_pb': float(k_pb), 'k_db': float(k_db)})
            metrics = case.run(controller, plant).metrics()
            trials.append(BaselineTrial(float(k_pb), float(k_db), metrics,
                                        rejections(metrics, t99_limit, current_limit)))
    return BaselineTuning(tuple(trials), t99_ref, t99_limit, current_limit)
