"""The one operator set, criterion and result of robust_control_ros.criteria."""
import math

import numpy as np
import pytest

from robust_control_ros.criteria import OPS, Criterion, CriterionResult, Style, numbers

# op -> (limit, a value that passes, a value that fails); tol 0.1 for near, rtol/atol for approx
CASES = {
    'le': (1.0, 1.0, 1.0001),
    'lt': (1.0, 0.999, 1.0),
    'ge': (1.0, 1.0, 0.999),
    'gt': (1.0, 1.0001, 1.0),
    'eq': (2.0, 2.0, 2.0001),
    'near': (2.0, 2.09, 2.11),
    'approx': (2.0, 2.19, 2.21),
}


def _criterion(op, limit, **kw):
    tol = {'tol': 0.1} if op == 'near' else {}
    tol.update({'rtol': 0.05, 'atol': 0.1} if op == 'approx' else {})
    return Criterion('m', op, limit, **tol, **kw)


def test_the_table_holds_every_operator_with_its_symbol():
    assert set(OPS) == set(CASES)
    assert {op: sym for op, (sym, _) in OPS.items()} == {'le': '<=', 'lt': '<', 'ge': '>=', 'gt': '>', 'eq': '==',
                                                         'near': '=', 'approx': '≈'}


@pytest.mark.parametrize('op', sorted(CASES))
def test_each_operator_passes_and_fails(op):
    limit, good, bad = CASES[op]
    c = _criterion(op, limit)
    assert c.check(good) is True
    assert c.check(bad) is False


@pytest.mark.parametrize('op', sorted(CASES))
def test_nan_fails_every_operator_even_where_infinity_compares(op):
    limit, _, _ = CASES[op]
    for allow_inf in (False, True):
        c = _criterion(op, limit, allow_inf=allow_inf)
        assert not c.check(math.nan)
        assert not c.check(np.array([limit, math.nan, limit]) if op != 'approx' else np.array(math.nan))


@pytest.mark.parametrize('op', sorted(CASES))
def test_infinity_fails_unless_the_criterion_compares_it(op):
    limit, _, _ = CASES[op]
    assert not _criterion(op, limit).check(math.inf)
    assert not _criterion(op, limit).check(-math.inf)
    # compared as a number: inf > 1 holds, inf <= 1 does not
    expected = {'le': False, 'lt': False, 'ge': True, 'gt': True, 'eq': False, 'near': False, 'approx': False}
    assert _criterion(op, limit, allow_inf=True).check(math.inf) is expected[op]


def test_vectors_pass_only_if_every_element_passes():
    c = Criterion('m', 'le', (1.0, 2.0, 3.0))
    assert c.check([1.0, 2.0, 3.0]) and not c.check([1.0, 2.1, 3.0])
    assert Criterion('m', 'le', 3.0).check(np.array([1.0, 2.0, 3.0]))            # one limit for every element
    near = Criterion('m', 'near', (1.0, 2.0, 3.0), tol=(0.1, 0.2, 0.3))
    assert near.check([1.09, 1.81, 3.29]) and not near.check([1.09, 1.81, 3.31])
    assert not Criterion('m', 'le', (1.0, 2.0, 3.0)).check([1.0, 2.0])          # shapes that do not broadcast


def test_approx_needs_the_shape_of_its_target():
    c = Criterion('m', 'approx', (1.0, -2.0, 0.1), rtol=0.03, atol=1e-3)
    assert c.check(np.array([1.02, -2.05, 0.1005]))
    assert not c.check(np.array([1.04, -2.0, 0.1]))
    assert not c.check(np.array([1.0, -2.0]))
    assert not c.check(1.0)
    assert Criterion('m', 'approx', 9.0, atol=0.5).check(9.4)


def test_a_failed_run_passes_only_criteria_that_allow_it():
    assert Criterion('m', 'le', 1.0, passes_on_failure=True).check(math.nan, failed=True)
    assert Criterion('m', 'le', 1.0, passes_on_failure=True).check(5.0, failed=True)
    assert not Criterion('m', 'le', 1.0).check(0.5, failed=True)


def test_operator_and_arguments_are_checked():
    with pytest.raises(ValueError, match='unknown operator'):
        Criterion('m', 'below', 1.0)
    with pytest.raises(ValueError, match='tol'):
        Criterion('m', 'near', 1.0)
    c = Criterion('m', 'le', 1.0, args={'run': 'iv', 'param': None}, cases=['a'])
    assert c.args == (('run', 'iv'),) and c.arg('run') == 'iv' and c.arg('param') is None
    assert c.arg('param', 'R_a') == 'R_a' and c.cases == ('a',)
    assert c.applies_to('a') and not c.applies_to('b') and Criterion('m', 'le', 1.0).applies_to('b')
    hash(c)


def test_text_of_criteria_and_results():
    assert str(Criterion('emax', 'le', 0.01)) == 'emax <= 0.01'
    closed = Style(window=' on [{:g}, {:g}] s', on_failure=' (or divergence)')
    c = Criterion('emax', 'gt', 1e5, window=(1.75, 3.0), passes_on_failure=True, style=closed)
    assert str(c) == 'emax on [1.75, 3] s > 100000 (or divergence)'
    assert str(CriterionResult(c, 0.123456, False)) == 'FAIL emax on [1.75, 3] s > 100000 (or divergence): 0.1235'
    assert str(Criterion('tau', 'near', (1.0, 0.83944, 0.5), tol=0.01, style=Style(number=numbers))) == \
        'tau = [1, 0.8394, 0.5] ± 0.01'
    approx = Criterion('rest_torque', 'approx', (1.0, -2.0), rtol=0.03, atol=0.0)
    assert str(approx) == 'rest_torque ≈ [ 1. -2.] (rtol 0.03, atol 0)'
    cased = Style(result='{verdict} {case}: {criterion} -> {value}')
    r = CriterionResult(Criterion('t', 'ge', 4.0, style=cased), math.inf, True, case='nominal', values=[math.inf])
    assert str(r) == 'PASS nominal: t >= 4 -> inf' and r.values == [math.inf]
    assert numbers([1.0, 2.5]) == '[1, 2.5]' and numbers(3.14159) == '3.142'
