"""``robust-control evaluate barrier``: the evaluation of :mod:`robust_control_ros.barrier.evaluation` and the
baseline tuning protocol (:mod:`robust_control_ros.barrier.baseline_tuning`) run, compared with the check values,
written out and plotted (docs/evaluation.md).
"""
import json
import sys
from pathlib import Path

from robust_control_ros.barrier import evaluation_plots
from robust_control_ros.barrier.baseline_tuning import tune_baseline
from robust_control_ros.barrier.evaluation import (CHECK_TOLERANCE, NOMINAL_SCENARIO, format_cell, compare_with_check_values,
                                                   comparison_markdown, evaluate_scenarios, impact_safety,
                                                   load_check_values, paper_controllers, s0_check_controllers)
from robust_control_ros.barrier.metrics import IMPACT_SPEED_LIMIT

__all__ = ['run_evaluation_command', 'main']


def run_evaluation_command(out_dir, scenarios=None, progress=True):
    """``robust-control evaluate barrier``: the NRMSE table, its comparison with the check values, S0 checks, plots.

    Parameters
    ----------
    out_dir : str or Path
        Written: ``table.md``, ``table.csv``, ``table.json``, ``comparison.md``, ``comparison.json``,
        ``s0_checks.csv``, ``baseline_tuning.md``/``.json`` and ``fig11_*.png``, ``fig12_*.png``.
    scenarios : sequence of str, optional
        Scenario ids or names; default all of :data:`SCENARIO_IDS`.
    progress : bool
        Print a progress line per scenario.

    Returns
    -------
    int
        0 when every check value is reproduced within ±15 % and the proposed controllers meet the
        impact target in every scenario; 1 otherwise (the files are written either way).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    say = (lambda text: print(text, flush=True)) if progress else None
    check_values = load_check_values()
    rel_tol = float(check_values.get('tolerance', CHECK_TOLERANCE))

    table = evaluate_scenarios(scenarios, paper_controllers(), progress=say)
    s0_checks = evaluate_scenarios([NOMINAL_SCENARIO], s0_check_controllers(), keep_logs=False)
    if say:
        say('[evaluate] baseline tuning protocol: 42 gain pairs on S0')
    tuning = tune_baseline()
    results = (compare_with_check_values(table, check_values['table'], rel_tol)
               + compare_with_check_values(s0_checks, check_values['s0_checks'], rel_tol))
    unsafe = impact_safety(table)
    failed = [r for r in results if not r.passed]

    table.write_csv(out_dir / 'table.csv')
    s0_checks.write_csv(out_dir / 's0_checks.csv')
    (out_dir / 'table.json').write_text(json.dumps(
        dict(table.to_json(), s0_checks=s0_checks.to_json(), impact_violations=unsafe), indent=2) + '\n')
    (out_dir / 'comparison.json').write_text(json.dumps(
        {'tolerance': rel_tol, 'passed': not failed, 'results': [r.__dict__ for r in results]}, indent=2) + '\n')
    (out_dir / 'comparison.md').write_text(comparison_markdown(results, rel_tol) + '\n')
    (out_dir / 'baseline_tuning.json').write_text(json.dumps(tuning.to_json(), indent=2) + '\n')
    (out_dir / 'baseline_tuning.md').write_text(tuning.to_markdown() + '\n')
    plots = evaluation_plots.evaluation_figures(table, out_dir)
    report = _report_markdown(table, s0_checks, results, rel_tol, unsafe, tuning, plots)
    (out_dir / 'table.md').write_text(report)

    print()
    print(table.paper_layout())
    print()
    print(f'check values: {len(results) - len(failed)}/{len(results)} within ±{rel_tol:.0%}'
          + ('' if not failed else '; outside: ' + ', '.join(
              f'{r.scenario}/{r.controller}/{r.metric} {format_cell(r.rel_error, "{:+.1%}")}' for r in failed)))
    print(f'impact target ≤ {IMPACT_SPEED_LIMIT} rad/s for the proposed controllers: '
          + ('met in every scenario' if not unsafe else f'VIOLATED in {unsafe}'))
    print(f'baseline protocol: {tuning.summary()}')
    print(f'results in {out_dir.resolve()} ({table.wall_time_s:.1f} s of simulation)')
    return 0 if not failed and not unsafe else 1


def _report_markdown(table, s0_checks, results, rel_tol, unsafe, tuning, plots):
    failed = [r for r in results if not r.passed]
    parts = [
        "# Boom barrier: the paper's evaluation (NRMSE (39), Sec. VII) over scenarios S0-S10",
        '',
        'NRMSE (39) over the motion window {k: r_k > 0.01 max r} (/ literal set r_k ≠ 0 on S0, S0avg); '
        'FF-only cells add the first open-stop contact (bar speed, time).',
        '',
        table.paper_layout(),
        '',
        f'Check values: {len(results) - len(failed)}/{len(results)} within ±{rel_tol:.0%} '
        '(see comparison.md).',
        '',
        f'Impact target ≤ {IMPACT_SPEED_LIMIT} rad/s at the bar for the proposed (LMI) controllers: '
        + ('met in every scenario.' if not unsafe else f'VIOLATED: {unsafe}.'),
        '',
        '## S0 checks: inverse (19) corrected for the bias of (14), and wrong-sign feedback (K of (35) negated)',
        '',
        s0_checks.details(),
        '',
        '| controller | NRMSE window | NRMSE literal |',
        '|---|---|---|',
    ]
    for c in s0_checks.controllers:
        m = s0_checks.metrics[(s0_checks.scenarios[0], c.key)]
        parts.append(f'| {c.title} | {format_cell(m["nrmse_window"], "{:.4f}")} | {format_cell(m["nrmse_literal"], "{:.4f}")} |')
    parts += ['', '## Baseline tuning protocol', '', tuning.summary(), '',
              '## All cells', '', table.details(), '', '## Figures', '']
    parts += [f'![{p.stem}]({p.name})' for p in plots]
    return '\n'.join(parts) + '\n'


def main(argv=None):
    """``python -m robust_control_ros.barrier.evaluation_command OUT_DIR``."""
    argv = sys.argv[1:] if argv is None else argv
    return run_evaluation_command(argv[0] if argv else 'results/evaluation')


if __name__ == '__main__':
    sys.exit(main())
