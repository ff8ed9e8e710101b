"""The short table printed after a run of a scenario with pass criteria (PMSM, RA-PKM, ...)."""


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
                     + (' (criteria of an expected failure)' if expect == 'failure' else ''))
    return '\n'.join(lines)


def _value(value):
    if value is None:
        return 'n/a'
    if isinstance(value, list):
        return '[' + ', '.join('n/a' if v is None else f'{v:.3g}' for v in value) + ']'
    return f'{value:.4g}'
