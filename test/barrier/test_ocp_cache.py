"""Compiled reference OCP: structure-keyed library cache and the hand-structured derivatives (docs/performance.md).

A short horizon (N = 20) keeps each compilation to a few seconds; the cache and the derivative functions do not
depend on N except through the sizes.
"""
import dataclasses
import os
import shutil

import casadi as ca
import numpy as np
import pytest

from robust_control_ros.barrier import ocp
from robust_control_ros.barrier.params import default_barrier_params

pytestmark = pytest.mark.slow

N_SHORT = 20


@pytest.fixture(scope='module')
def p():
    return default_barrier_params()


@pytest.fixture(scope='module')
def short_settings(tmp_path_factory):
    """Nominal settings on a 20-interval horizon of 25 ms (0.5 s: the current-limited start)."""
    return dataclasses.replace(ocp.default_ocp_settings(), N=N_SHORT, Ts=0.025,
                               codegen_cache_dir=str(tmp_path_factory.mktemp('ocp_cache')))


@pytest.fixture(scope='module')
def built(short_settings):
    if shutil.which(short_settings.codegen_compiler) is None:
        pytest.skip(f'no {short_settings.codegen_compiler} on this machine')
    solver = ocp.ReferenceOcp(short_settings)
    assert solver.backend == 'compiled' and not solver.library_from_cache
    return solver


def _other_barrier(p):
    """A heavier bar with more Coulomb friction: another parameter set of the same structure."""
    return dataclasses.replace(p, m_a=p.m_a * 1.1, tau_c=p.tau_c * 1.2)


def _random_point(settings, p, seed):
    rng = np.random.default_rng(seed)
    _, z0, v0, e0 = ocp.initial_guess(p, settings)
    w_scale, _ = ocp._scales(settings)
    x = np.concatenate([z0.T.ravel(), v0 + rng.normal(size=settings.N), e0 + 0.1]) / w_scale
    return x * (1.0 + 0.05 * rng.normal(size=x.size)), rng


# ------------------------------------------------------------------------------------------ derivatives

@pytest.mark.parametrize('variant', ['nominal', 'other barrier'])
def test_structured_jacobian_and_hessian_equal_casadis_own(short_settings, p, variant):
    params = p if variant == 'nominal' else _other_barrier(p)
    s = short_settings
    nlp, derivatives = ocp._nlp_functions(s.N, s.M)
    generic = ca.nlpsol('generic', 'ipopt', nlp, {'ipopt': {'sb': 'yes'}, 'print_time': False})
    x, rng = _random_point(s, params, seed=3)
    pv = ocp._parameter_values(params, s)
    lam_g = rng.normal(size=nlp['g'].shape[0])

    g_ref, jac_ref = generic.get_function('nlp_jac_g')(x, pv)
    g, jac = derivatives['jac_g'](x, pv)
    assert jac.sparsity() == jac_ref.sparsity()
    np.testing.assert_allclose(np.array(g).ravel(), np.array(g_ref).ravel(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ca.densify(jac).full(), ca.densify(jac_ref).full(), rtol=1e-10, atol=1e-12)

    hess_ref = generic.get_function('nlp_hess_l')(x, pv, 0.7, lam_g)
    hess = derivatives['hess_lag'](x, pv, 0.7, lam_g)
    assert hess.sparsity() == hess_ref.sparsity()
    scale = float(ca.mmax(ca.fabs(hess_ref)))
    np.testing.assert_allclose(ca.densify(hess).full(), ca.densify(hess_ref).full(), rtol=1e-9,
                               atol=1e-12 * scale)


def test_compiled_solve_equals_the_virtual_machine_with_casadis_derivatives(built, short_settings, p):
    with pytest.warns(RuntimeWarning, match='code generation failed'):
        vm = ocp.ReferenceOcp(dataclasses.replace(short_settings, codegen_compiler='no-such-c-compiler-on-path'))
    a, b = built.solve(p), vm.solve(p)
    assert a.backend == 'compiled' and b.backend == 'casadi-vm'
    for name in ('i_a', 'theta_m', 'omega_m', 'u', 'v', 'eps'):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-7, atol=1e-7, err_msg=name)
    assert a.cost == pytest.approx(b.cost, rel=1e-9)


# ------------------------------------------------------------------------------------------ cache

def test_new_parameter_set_reuses_the_library_without_building_the_graph(built, short_settings, p, monkeypatch):
    def no_graph(*args):
        raise AssertionError('the NLP graph was built although the library is cached')

    monkeypatch.setattr(ocp, '_nlp_functions', no_graph)
    again = ocp.ReferenceOcp(short_settings)
    assert again.library_from_cache and again.library == built.library
    other = _other_barrier(p)
    result = again.solve(other)
    assert result.success and result.params is other
    # the other parameters really entered the solve: a heavier bar draws more current
    assert result.cost != pytest.approx(built.solve(p).cost, rel=1e-6)


def test_key_depends_on_structure_not_on_parameters_or_weights(short_settings):
    gcc = '/usr/bin/gcc'
    key = ocp._structure_key(short_settings, gcc)
    same = dataclasses.replace(short_settings, Ts=0.05, W=(1.0, 1.0, 1.0, 1.0), theta_ub=False, ipopt_tol=1e-6)
    assert ocp._structure_key(same, gcc) == key
    for change in ({'N': N_SHORT + 1}, {'M': 9}, {'codegen_flags': ('-O2',)}):
        assert ocp._structure_key(dataclasses.replace(short_settings, **change), gcc) != key, change
    assert ocp._structure_key(short_settings, '/usr/bin/clang') != key


def _replace(path, content):
    staged = path.with_name(path.name + '.staged')
    staged.write_bytes(content)
    os.replace(staged, path)


@pytest.mark.parametrize('damage', ['truncated library', 'garbage library', 'missing checksum', 'wrong checksum'])
def test_damaged_cache_entry_is_rebuilt(built, short_settings, p, damage, tmp_path):
    settings = dataclasses.replace(short_settings, codegen_cache_dir=str(tmp_path / 'cache'))
    first = ocp.ReferenceOcp(settings)
    library, checksum = first.library, first.library.with_name(first.library.name + '.sha256')
    assert library.is_file() and checksum.is_file()
    # damaged files are new files (as written by another process): this process still maps the old library
    if damage == 'truncated library':
        _replace(library, library.read_bytes()[:4096])
    elif damage == 'garbage library':
        _replace(library, b'\0not a shared library\0' * 100)
    elif damage == 'missing checksum':
        checksum.unlink()
    else:
        checksum.write_text('0' * 64 + '\n')
    again = ocp.ReferenceOcp(settings)
    assert again.backend == 'compiled' and not again.library_from_cache and again.library == library
    assert ocp._cached_library(library)
    assert again.solve(p).success
    assert sorted(path.name for path in library.parent.iterdir()) == [library.name, checksum.name]
