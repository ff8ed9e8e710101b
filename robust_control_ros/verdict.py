"""A run's verdict: what the runner adds to a system's criteria, and the short table printed after a run.

A system's summariser judges the recorded run by its criteria (``criteria``, ``passed``; for an expected failure
``passed`` means the criteria of the failure held).  :func:`runner_verdict` then turns ``passed`` false, and says
why in ``verdict_reason``, when the recording cannot be judged or something unsafe happened: the run was
interrupted, it failed (``error``), plant periods are missing from the bag, or the controller latched a fault.
"""

__all__ = ['EXPECTED_FAILURE_FAULTS', 'runner_verdict', 'cases_verdict', 'verdict_table']

#: The fault an expected failure raises itself (its law runs away and trips the following-error window): in a
#: scenario with ``expect: failure`` it is listed in ``controller_faults`` but does not fail the run.
EXPECTED_FAILURE_FAULTS = ('following_error',)


def runner_verdict(summary, duration, *, interrupted=False, elapsed=None):
    """Turn ``summary['passed']`` false where the run itself says the criteria cannot stand; return ``summary``.

    Parameters
    ----------
    summary : dict
        One case's run summary after the system's summariser: ``error``, ``recording``, ``controller_faults``
        (name -> rows) and ``foreign_publishers`` (:func:`robust_control_ros.records.foreign_publishers`) are read
        if present, ``passed`` and ``verdict_reason`` (the reasons, ``'; '``-joined) set.
    duration : float
        The scenario's duration, s of plant time.
    interrupted : bool
        The run was stopped early.
    elapsed : float, optional
        Plant time of the experiment when the run stopped, s (None: the experiment never began).

    Notes
    -----
    A summary without ``passed`` (a summariser that reached no verdict) fails too.
    """
    reasons = []
    if interrupted:
        done = 'before the experiment began' if elapsed is None else f'after {max(elapsed, 0.0):.2f} s'
        reasons.append(f'interrupted {done} of plant time of {duration:g} s')
    if 'error' in summary:
        reasons.append(f'the run failed: {str(summary["error"]).splitlines()[0]}')
    missing = (summary.get('recording') or {}).get('missing')
    if missing:
        reasons.append(f'{missing} plant periods missing from the bag')
    tolerated = EXPECTED_FAILURE_FAULTS if summary.get('expect') == 'failure' else ()
    faults = {name: rows for name, rows in (summary.get('controller_faults') or {}).items() if name not in tolerated}
    if faults:
        named = ', '.join(f'{name} ({rows} rows)' for name, rows in faults.items())
        reasons.append(f'latched controller faults: {named}')
    foreign = summary.get('foreign_publishers') or {}
    if foreign:     # another node commanded or fed this run: whatever it shows, it is not this controller's result
        named = ', '.join(f'{status} {stream}: {entry["refused"]} from {entry["from"]}'
                          for status, streams in foreign.items() for stream, entry in streams.items())
        reasons.append(f'messages of foreign publishers refused: {named}')
    if not reasons and 'passed' not in summary:
        reasons.append('no verdict was reached')
    if reasons:
        summary['passed'] = False
        summary['verdict_reason'] = '; '.join(reasons)
    return summary


def cases_verdict(summary, n_cases):
    """The runner's part of a multi-case verdict: ``passed`` false if a case has a ``verdict_reason`` or a case did
    not run; return ``summary`` (its ``cases`` are the case summaries that ran, in order)."""
    cases = summary['cases']
    reasons = [f'{name}: {case["verdict_reason"]}' for name, case in cases.items() if case.get('verdict_reason')]
    if len(cases) < n_cases:
        stopped = ' (interrupted)' if summary.get('interrupted') else ''
        reasons.append(f'{len(cases)} of {n_cases} cases ran{stopped}')
    if reasons:
        summary['passed'] = False
        summary['verdict_reason'] = '; '.join(reasons)
    return summary


def verdict_table(summary):
    """Plain text: each criterion with its value and result, per case, then the scenario's verdict.

    ``summary`` is a run summary: one case (``criteria`` entries without a case), or a multi-case summary
    whose ``criteria`` (when the system evaluates them across cases) or ``cases`` hold the results.
    """
    lines = [f'{"case":<20} {"criterion":<52} {"value":>12}  result']
    if summary.get('criteria') is not None:
        groups = {None: summary}
    else:
        groups = summary.get('cases') or {summary.get('case', ''): summary}
    for name, s in groups.items():
        if 'criteria' not in s:
            lines.append(f'{name:<20} {s.get("error", "no result")}')
            continue
        for c in s['criteria']:
            case = c.get('case', name) or name or ''
            lines.append(f'{case:<20} {c["criterion"]:<52} {_value(c["value"]):>12}  '
                         f'{"pass" if c["passed"] else "FAIL"}')
    cases = summary.get('cases') or {summary.get('case', ''): summary}
    for name, s in cases.items():
        if s.get('late_commands') is not None:
            lines.append(f'{name:<20} {"late replies (held one period)":<52} {s["late_commands"]:>12}')
        missing = (s.get('recording') or {}).get('missing')
        if missing is not None:
            lines.append(f'{name:<20} {"plant_state periods missing from the bag":<52} {missing:>12}  '
                         f'{"pass" if missing == 0 else "FAIL"}')
    if summary.get('passed') is not None:
        expect = summary.get('expect') or next(iter(cases.values())).get('expect', 'pass')
        lines.append(f'scenario: {"PASS" if summary["passed"] else "FAIL"}'
                     + (' (criteria of an expected failure)' if expect == 'failure' else '')
                     + (f': {summary["verdict_reason"]}' if summary.get('verdict_reason') else ''))
    return '\n'.join(lines)


def _value(value):
    if value is None:
        return 'n/a'
    if isinstance(value, list):
        return '[' + ', '.join('n/a' if v is None else f'{v:.3g}' for v in value) + ']'
    return f'{value:.4g}'
