"""Reports of a campaign in ``--out``: pass rates with Wilson intervals, the worst samples, plots.

Written (and listed in the manifest): ``campaign.yaml`` (the campaign as run), ``summary.md`` and
``summary.json`` (one row per criterion: passes / N, rate and its 95 % Wilson interval; the overall verdict is
every criterion of a sample, of the first controller for the barrier), ``worst/sample-<i>.yaml`` (the perturbed
scenario of each worst sample, re-runnable), ``histograms.png`` (each criterion value and metric),
``scatter.png`` (pass/fail over the two parameters with the largest rank correlation with the worst margin)
and, for the barrier, ``comparison.png`` (ECDF of each criterion value per controller: proposed vs baseline).
"""
import json
import math
from pathlib import Path

import numpy as np
import yaml

from robust_control_ros.campaigns.stats import spearman, wilson_interval

__all__ = ['summarise', 'write_report', 'replay_command']


def _column(results, name, n):
    values = results.get(name)
    return list(values) if values is not None else [None] * n


def summarise(campaign, results, criteria):
    """The summary document (``summary.json``) of ``results`` (``{column: list}``, see :mod:`.store`)."""
    n = len(results.get('sample', []))
    errors = [e for e in _column(results, 'error', n) if e]
    rows = []
    for label, (text, controller) in sorted(criteria.items(), key=lambda item: _label_order(item[0])):
        passed = [bool(v) for v in _column(results, f'c:{label}:passed', n) if v is not None]
        k = sum(passed)
        lo, hi = wilson_interval(k, n)
        values = np.array([np.nan if v is None else v for v in _column(results, f'c:{label}:value', n)], dtype=float)
        finite = values[np.isfinite(values)]
        rows.append({'label': label, 'criterion': text, 'controller': controller, 'passed': k, 'n': n,
                     'rate': k / n if n else float('nan'), 'wilson95': [lo, hi],
                     'value_p50': float(np.median(finite)) if finite.size else None,
                     'value_worst_margin_sample': _worst_sample(results, label, n)})
    overall = sum(bool(v) for v in _column(results, 'passed', n))
    lo, hi = wilson_interval(overall, n)
    corr = {p: spearman(results.get(f'p:{p}', [np.nan] * n), _floats(results, 'worst_margin', n))
            for p in campaign.paths}
    return {'system': campaign.system, 'scenario': Path(campaign.scenario).stem, 'case': campaign.case,
            'n': n, 'expected_n': campaign.n, 'seed': campaign.seed,
            'controllers': list(campaign.controllers), 'judged_by': (campaign.controllers[:1] or ['all'])[0],
            'overall': {'passed': overall, 'n': n, 'rate': overall / n if n else float('nan'), 'wilson95': [lo, hi]},
            'errors': len(errors), 'first_error': errors[0] if errors else '',
            'criteria': rows, 'rank_correlation_with_worst_margin': corr}


def _label_order(label):
    """``'baseline/k10_emax'`` -> ``('baseline', 10)``: criteria in file order, per controller."""
    controller, _, rest = label.rpartition('/')
    number = rest[1:].split('_', 1)[0]
    return controller, int(number) if number.isdigit() else 0, rest


def _floats(results, name, n):
    return np.array([np.nan if v is None else v for v in _column(results, name, n)], dtype=float)


def _worst_sample(results, label, n):
    m = _floats(results, f'c:{label}:margin', n)
    if not np.isfinite(m).any():
        return None
    return int(results['sample'][int(np.nanargmin(np.where(np.isfinite(m), m, np.nan)))])


def _worst_indices(results, k):
    """Positions of the ``k`` worst rows: errors first, then the smallest worst margin (NaN as worst)."""
    n = len(results.get('sample', []))
    margins = _floats(results, 'worst_margin', n)
    errors = [bool(e) for e in _column(results, 'error', n)]
    order = sorted(range(n), key=lambda i: (not errors[i], margins[i] if np.isfinite(margins[i]) else -math.inf,
                                            results['sample'][i]))
    return order[:k]


def replay_command(out_dir, index):
    """The one command that runs sample ``index`` of the campaign in ``out_dir`` again and prints its verdict."""
    return f'python -m robust_control_ros.campaigns.replay {Path(out_dir) / "campaign.yaml"} {index}'


def _sample_scenario(campaign, index, path):
    """The perturbed scenario of sample ``index`` as a scenario file named ``path``."""
    raw = campaign.mapping(campaign.values(index))
    mechanism = raw.pop('mechanism', None)
    raw['name'] = path.stem
    if campaign.system == 'barrier' and not Path(str(raw['reference'].get('design', ''))).is_absolute():
        from robust_control_ros.barrier.configure import design_path
        raw['reference']['design'] = design_path(raw['reference']['design'], Path(campaign.scenario).parent,
                                                 'reference.design')
    header = [f'# Sample {index} of a {campaign.system} campaign on {Path(campaign.scenario).stem} (seed '
              f'{campaign.seed}).', '# Perturbed values:']
    header += [f'#   {p} = {v!r}' for p, v in campaign.values(index).items()]
    if mechanism is not None:
        header.append('# The mechanism.* values are plant-only changes of config/ra_pkm/params.yaml: replay the '
                      'sample to include them.')
    path.write_text('\n'.join(header) + '\n' + yaml.safe_dump(raw, sort_keys=False, allow_unicode=True))
    return path


def _fmt(x):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return '–'
    return f'{x:.4g}' if isinstance(x, float) else str(x)


def _markdown(summary, worst_rows, campaign, out_dir, wall_time_s):
    o = summary['overall']
    lines = [f'# Robustness campaign: {summary["system"]} on {summary["scenario"]}', '',
             f'{summary["n"]} of {summary["expected_n"]} samples (seed {summary["seed"]}), '
             f'{wall_time_s:.1f} s of this run. Perturbed: {", ".join(campaign.paths)}.', '',
             f'**Overall** (every criterion{" of " + summary["judged_by"] if campaign.controllers else ""}): '
             f'{o["passed"]}/{o["n"]} = {o["rate"]:.1%}, 95 % Wilson interval '
             f'[{o["wilson95"][0]:.1%}, {o["wilson95"][1]:.1%}]; {summary["errors"]} samples raised an error.', '',
             '| criterion | controller | passed / N | rate | 95 % Wilson | median value |', '|---|---|---|---|---|---|']
    for r in summary['criteria']:
        lines.append(f'| {r["criterion"]} | {r["controller"] or "–"} | {r["passed"]}/{r["n"]} | {r["rate"]:.1%} | '
                     f'[{r["wilson95"][0]:.1%}, {r["wilson95"][1]:.1%}] | {_fmt(r["value_p50"])} |')
    lines += ['', '## Worst samples', '', '| sample | worst margin | passed | ' + ' | '.join(campaign.paths) +
              ' | scenario file |', '|---' * (4 + len(campaign.paths)) + '|']
    for row, path in worst_rows:
        lines.append(f'| {row["sample"]} | {_fmt(row.get("worst_margin"))} | {row.get("passed")} | '
                     + ' | '.join(_fmt(row.get(f'p:{p}')) for p in campaign.paths) + f' | {path.name} |')
    if worst_rows:
        lines += ['', 'Run one again (batch, prints its criteria): '
                  f'`{replay_command(out_dir, worst_rows[0][0]["sample"])}`']
    corr = summary['rank_correlation_with_worst_margin']
    lines += ['', 'Rank correlation (Spearman) of each parameter with the worst margin: '
              + ', '.join(f'{p} {_fmt(c)}' for p, c in corr.items()), '']
    return '\n'.join(lines)


def _comparison_columns(campaign, criteria):
    """Barrier: ``{figure: column pattern with {key}}`` of every criterion value and metric, per controller."""
    columns = {label.split('/', 1)[1]: 'c:{key}/' + label.split('/', 1)[1] + ':value' for label in sorted(criteria)}
    columns.update({name: 'm:{key}/' + name for name in campaign.metrics})
    return columns


def _comparison_markdown(campaign, results, criteria):
    """Barrier: percentiles (5/50/95 %) and worst of each figure per controller (proposed vs baseline)."""
    n = len(results['sample'])
    lines = ['## Proposed vs baseline', '', '| figure | controller | p5 | p50 | p95 | worst |', '|---|---|---|---|---|---|']
    for figure, column in _comparison_columns(campaign, criteria).items():
        for key in campaign.controllers:
            v = _floats(results, column.format(key=key), n)
            v = v[np.isfinite(v)]
            if not v.size:
                continue
            p5, p50, p95 = np.percentile(v, [5, 50, 95])
            lines.append(f'| {figure} | {key} | {p5:.4g} | {p50:.4g} | {p95:.4g} | {v.max():.4g} |')
    return '\n'.join(lines) + '\n'


def _plots(campaign, results, criteria, out_dir):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    n = len(results['sample'])
    written = []
    columns = [c for c in results if (c.startswith('c:') and c.endswith(':value')) or c.startswith('m:')]
    if columns:
        cols = min(3, len(columns))
        rows = math.ceil(len(columns) / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.8 * rows), squeeze=False)
        for ax, name in zip(axes.flat, columns):
            v = _floats(results, name, n)
            v = v[np.isfinite(v)]
            if v.size:
                ax.hist(v, bins=min(40, max(5, int(np.sqrt(v.size)))))
            label = name[2:-6] if name.startswith('c:') else name[2:]
            if name.startswith('c:'):
                text, controller = criteria.get(label, (label, ''))
                text = f'{controller}: {text}' if controller else text
            else:
                text = label
            ax.set_title(text if len(text) < 60 else text[:57] + '...', fontsize=7)
        for ax in list(axes.flat)[len(columns):]:
            ax.axis('off')
        fig.tight_layout()
        written.append(out_dir / 'histograms.png')
        fig.savefig(written[-1])
        plt.close(fig)
    corr = {p: spearman(_floats(results, f'p:{p}', n), _floats(results, 'worst_margin', n)) for p in campaign.paths}
    ranked = sorted(campaign.paths, key=lambda p: -abs(corr[p]) if corr[p] == corr[p] else 0.0)
    if ranked:
        x = _floats(results, f'p:{ranked[0]}', n)
        y = _floats(results, f'p:{ranked[1]}', n) if len(ranked) > 1 else np.zeros(n)
        ok = np.array([bool(v) for v in _column(results, 'passed', n)])
        fig, ax = plt.subplots(figsize=(5, 4))
        ax.scatter(x[ok], y[ok], s=10, c='tab:green', label=f'pass ({ok.sum()})')
        ax.scatter(x[~ok], y[~ok], s=14, c='tab:red', marker='x', label=f'fail ({(~ok).sum()})')
        ax.set_xlabel(f'{ranked[0]} (ρ = {_fmt(corr[ranked[0]])})', fontsize=8)
        ax.set_ylabel(f'{ranked[1]} (ρ = {_fmt(corr[ranked[1]])})' if len(ranked) > 1 else '', fontsize=8)
        ax.legend(fontsize=7)
        fig.tight_layout()
        written.append(out_dir / 'scatter.png')
        fig.savefig(written[-1])
        plt.close(fig)
    if campaign.system == 'barrier' and len(campaign.controllers) > 1:
        metrics = _comparison_columns(campaign, criteria)
        fig, axes = plt.subplots(1, len(metrics), figsize=(4.5 * len(metrics), 3.5), squeeze=False)
        for ax, (metric, column) in zip(axes.flat, metrics.items()):
            for key in campaign.controllers:
                v = np.sort(_floats(results, column.format(key=key), n))
                v = v[np.isfinite(v)]
                if v.size:
                    ax.step(v, np.arange(1, v.size + 1) / v.size, where='post', label=key)
            ax.set_title(metric, fontsize=8)
            ax.set_ylabel('fraction of plants', fontsize=8)
            ax.legend(fontsize=7)
        fig.tight_layout()
        written.append(out_dir / 'comparison.png')
        fig.savefig(written[-1])
        plt.close(fig)
    return written


def write_report(campaign, out_dir, results, criteria, manifest, wall_time_s=0.0):
    """Write every report file; returns the summary document."""
    out_dir = Path(out_dir)
    manifest.check_free(['campaign.yaml', 'summary.md', 'summary.json', 'histograms.png', 'scatter.png',
                         'comparison.png'])
    summary = summarise(campaign, results, criteria)
    (out_dir / 'campaign.yaml').write_text(yaml.safe_dump(campaign.document, sort_keys=False, allow_unicode=True))
    worst_dir = out_dir / 'worst'
    worst_dir.mkdir(exist_ok=True)
    worst_rows, written = [], [out_dir / 'campaign.yaml']
    for i in _worst_indices(results, campaign.worst):
        row = {k: v[i] for k, v in results.items()}
        path = worst_dir / f'sample-{row["sample"]}.yaml'
        manifest.check_free([f'worst/{path.name}'])
        worst_rows.append((row, _sample_scenario(campaign, row['sample'], path)))
        written.append(path)
    for name in sorted(manifest.files):           # worst samples of an earlier report that are no longer worst
        if name.startswith('worst/') and (out_dir / name) not in written:
            (out_dir / name).unlink(missing_ok=True)
            manifest.data['files'].remove(name)
    summary['worst'] = [{'sample': row['sample'], 'worst_margin': row.get('worst_margin'), 'error': row.get('error'),
                         'parameters': {p: row.get(f'p:{p}') for p in campaign.paths},
                         'scenario_file': str(path), 'command': replay_command(out_dir, row['sample'])}
                        for row, path in worst_rows]
    (out_dir / 'summary.json').write_text(json.dumps(summary, indent=1, default=float) + '\n')
    text = _markdown(summary, worst_rows, campaign, out_dir, wall_time_s)
    if campaign.system == 'barrier' and len(campaign.controllers) > 1 and results.get('sample'):
        text += '\n' + _comparison_markdown(campaign, results, criteria)
    (out_dir / 'summary.md').write_text(text)
    written += [out_dir / 'summary.json', out_dir / 'summary.md']
    if results.get('sample'):
        written += _plots(campaign, results, criteria, out_dir)
    manifest.add(*written)
    manifest.save()
    return summary
