"""Reference / feed-forward OCP (paper eq. 27-30): settings, model, check values, warm start.

Each variant is solved once per test run (module fixtures); the compiled NLP library is built once into a
temporary cache directory, so the compile-and-cache path itself is exercised on every run.
"""
import copy
import dataclasses
import math
import shutil

import numpy as np
import pytest
import yaml

from robust_control_ros.barrier import driver as drv
from robust_control_ros.barrier import mechanism as mech
from robust_control_ros.barrier import ocp
from robust_control_ros.barrier.params import default_barrier_params
from robust_control_ros.barrier.reference import BarrierReference
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

T99_TOL = 0.03          # s, the package's t99 tolerance
PEAK_REL = 0.01         # peak values ± 1 %


@pytest.fixture(scope='module')
def p():
    return default_barrier_params()


@pytest.fixture(scope='module')
def ocp_section():
    return yaml.safe_load(config_path('barrier', 'design.yaml').read_text())['ocp']


@pytest.fixture(scope='module')
def settings(tmp_path_factory):
    return dataclasses.replace(ocp.default_ocp_settings(),
                               codegen_cache_dir=str(tmp_path_factory.mktemp('ocp_library_cache')))


@pytest.fixture(scope='module')
def solver(settings):
    return ocp.ReferenceOcp(settings)


@pytest.fixture(scope='module')
def default_sol(solver, p):
    return solver.solve(p)


@pytest.fixture(scope='module')
def paper_sol(solver, p, settings):
    return solver.solve(p, settings=dataclasses.replace(settings, theta_ub=False))


def _node(result, t):
    return int(round(t / result.settings.Ts))


def _active_window(result, mask):
    """(first, last) time of the longest run of True in mask, ignoring node 0."""
    best, start = (0, None, None), None
    for k in range(1, mask.size + 1):
        on = k < mask.size and mask[k]
        if on and start is None:
            start = k
        if not on and start is not None:
            if k - start > best[0]:
                best = (k - start, result.t[start], result.t[k - 1])
            start = None
    return best[1], best[2]


def _crossing(result, level):
    """Time and speed (linear interpolation between nodes) where θ* first reaches ``level``."""
    th = result.theta_bar
    k = int(np.flatnonzero(th >= level)[0])
    a = (level - th[k - 1]) / (th[k] - th[k - 1])
    return (result.t[k - 1] + a * (result.t[k] - result.t[k - 1]),
            result.omega_m[k - 1] + a * (result.omega_m[k] - result.omega_m[k - 1]))


# ------------------------------------------------------------------------------------------ settings

def test_settings_are_those_of_the_ocp_eqs_27_to_30(ocp_section):
    s = ocp.OcpSettings.from_mapping(ocp_section)
    assert (s.N, s.Ts, s.M) == (500, 0.01, 10)
    assert s.W == (0.1, 100.0, 1e-3, 1e7) and s.Wf == (0.1, 100.0)
    assert s.voltage_margin == 0.05 and s.current_max_fraction == 0.5
    assert s.current_floor_fraction == 0.05 and s.slack_max_fraction == 0.05
    assert s.speed_max_fraction == 0.95 and s.theta_ub is True and s.stage_cost_times_Ts is False
    assert (s.ipopt_tol, s.ipopt_mu_strategy, s.ipopt_max_iter) == (1e-8, 'adaptive', 3000)
    assert (s.guess_ramp_time, s.guess_current, s.guess_voltage_offset) == (2.5, 2.0, 1.5)


def test_settings_loader_ignores_other_sections_of_the_design_file(tmp_path, ocp_section):
    path = tmp_path / 'design.yaml'
    path.write_text(yaml.safe_dump({'lmi': {'anything': 1}, 'ocp': ocp_section}))
    assert ocp.load_ocp_settings(path).N == 500
    path.write_text(yaml.safe_dump({'lmi': {'anything': 1}}))
    with pytest.raises(ConfigError, match='no "ocp:" section'):
        ocp.load_ocp_settings(path)


@pytest.mark.parametrize('path, value, field', [
    (('N',), 0, 'ocp.N'),
    (('N',), 12.5, 'ocp.N'),
    (('Ts',), -0.01, 'ocp.Ts'),
    (('M',), 'ten', 'ocp.M'),
    (('W',), [0.1, 100.0, 1e-3], 'ocp.W'),
    (('W',), [0.1, -100.0, 1e-3, 1e7], 'ocp.W[1]'),
    (('Wf',), [0.1, 'inf'], 'ocp.Wf[1]'),
    (('voltage_margin',), 0.5, 'ocp.voltage_margin'),
    (('current_floor_fraction',), 0.5, 'ocp.current_floor_fraction'),
    (('speed_max_fraction',), 1.0, 'ocp.speed_max_fraction'),
    (('theta_ub',), 'yes', 'ocp.theta_ub'),
    (('scaling', 'state'), [10.0, 0.0, 300.0, 20.0], 'ocp.scaling.state[1]'),
    (('initial_guess', 'ramp_time'), 0.0, 'ocp.initial_guess.ramp_time'),
    (('ipopt', 'tol'), 0.0, 'ocp.ipopt.tol'),
    (('ipopt', 'mu_strategy'), 'fast', 'ocp.ipopt.mu_strategy'),
    (('codegen', 'flags'), '-O1', 'ocp.codegen.flags'),
    (('codegen', 'compiler'), '', 'ocp.codegen.compiler'),
])
def test_bad_setting_is_config_error_naming_the_field(ocp_section, path, value, field):
    mapping = copy.deepcopy(ocp_section)
    node = mapping
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    with pytest.raises(ConfigError) as info:
        ocp.OcpSettings.from_mapping(mapping)
    assert info.value.field == field


@pytest.mark.parametrize('edit, field', [
    (lambda m: m.pop('M'), 'ocp.M'),
    (lambda m: m['ipopt'].pop('max_iter'), 'ocp.ipopt.max_iter'),
    (lambda m: m.update(horizon=5.0), 'ocp.horizon'),
    (lambda m: m['codegen'].update(jit=True), 'ocp.codegen.jit'),
])
def test_missing_or_unknown_setting_is_config_error(ocp_section, edit, field):
    mapping = copy.deepcopy(ocp_section)
    edit(mapping)
    with pytest.raises(ConfigError) as info:
        ocp.OcpSettings.from_mapping(mapping)
    assert info.value.field == field


def test_direct_construction_checks_ranges(settings):
    with pytest.raises(ConfigError) as info:
        dataclasses.replace(settings, M=0)
    assert info.value.field == 'OcpSettings.M'


# ------------------------------------------------------------------------------------------ model

def test_symbolic_mechanism_and_driver_equal_the_numpy_core(p):
    for theta in np.linspace(0.0, 0.5 * math.pi, 13):
        tau_r, b_tot = ocp.symbolic_load_torque_and_damping(p, float(theta))
        assert tau_r == pytest.approx(mech.load_torque(p, theta), rel=1e-12, abs=1e-10)
        assert b_tot == pytest.approx(mech.total_damping(p, theta), rel=1e-12)
    for e in np.linspace(0.0, 0.95 * p.V_hat, 11):
        u_m, u_M = ocp.symbolic_voltage_limits(float(e), p.V_hat)
        assert u_m == pytest.approx(drv.voltage_min(e, p.V_hat), rel=1e-12, abs=1e-12)
        assert u_M == pytest.approx(drv.voltage_max(e, p.V_hat), rel=1e-12)


def test_ocp_model_is_eq_9_with_smooth_coulomb(p):
    z, v = [4.0, 150.0, 120.0, 18.0], 3.0
    dz = np.array(ocp.symbolic_state_derivative(p, z, v)).ravel()
    load = mech.motor_side_load_torque(p, z[1], z[2]) + p.tau_c * math.tanh(z[2] / p.omega_eps)
    expected = [(-p.R_a * z[0] - p.k_t * z[2] + z[3]) / p.L_a, z[2], (p.k_t * z[0] - load) / p.J_tot, v]
    np.testing.assert_allclose(dz, expected, rtol=1e-12)


# ------------------------------------------------------------------------------------------ default variant

def test_default_variant_converges_with_all_constraints_satisfied(default_sol):
    assert default_sol.success and default_sol.status in ocp.SUCCESS_STATUSES
    assert default_sol.theta_ub is True
    violations = default_sol.max_violation()
    assert violations['initial_state'] == 0.0
    for name, value in violations.items():
        assert value <= 1e-6, f'{name} violated by {value:g}'
    assert np.max(default_sol.eps) < 1e-5


def test_ocp_check_values_of_the_default_variant(default_sol, p):
    r = default_sol
    assert r.cost == pytest.approx(1.737e4, rel=1e-3)
    assert r.opening_time(0.99) == pytest.approx(2.24, abs=T99_TOL)
    assert r.opening_time(0.999) == pytest.approx(3.34, abs=T99_TOL)
    assert r.theta_bar.max() <= p.theta_f + 1e-6                    # bound active: creeps in
    assert r.theta_bar[-1] == pytest.approx(p.theta_f, abs=1e-5)
    assert r.i_a.max() == pytest.approx(10.000, rel=PEAK_REL)
    assert r.omega_m.max() == pytest.approx(309.4, rel=PEAK_REL)
    assert p.N_g * r.omega_m.max() == pytest.approx(1.031, rel=PEAK_REL)
    assert p.l_a * p.N_g * r.omega_m.max() == pytest.approx(4.1, abs=0.05)
    assert r.e_a.max() == pytest.approx(21.66, rel=PEAK_REL)
    assert r.e_a.max() / p.V_hat == pytest.approx(0.638, rel=PEAK_REL)
    assert r.u.min() == pytest.approx(1.10, rel=PEAK_REL)
    assert r.u.max() == pytest.approx(23.67, rel=PEAK_REL)
    assert r.u[0] == pytest.approx(9.14, rel=PEAK_REL)              # u_0 is free
    assert r.omega_m[-1] == pytest.approx(0.29, abs=0.01)
    assert r.i_a[-1] == pytest.approx(1.349, rel=PEAK_REL)


# t [s]: θ [rad], ω_m [rad/s], i_a [A], u [V]  (sample of the default solution)
SAMPLE_TABLE = [
    (0.00, 0.0, 0.0, 0.0, 9.139), (0.05, 0.0044, 53.35, 10.00, 11.73), (0.10, 0.0177, 105.4, 10.00, 15.38),
    (0.20, 0.0696, 205.2, 9.73, 22.13), (0.30, 0.1502, 269.3, 5.23, 23.01), (0.50, 0.3462, 307.4, 2.65, 23.63),
    (1.00, 0.8503, 289.6, 3.83, 23.33), (1.50, 1.2951, 210.9, 1.01, 15.57), (1.80, 1.4555, 115.8, 1.00, 8.91),
    (2.00, 1.5168, 69.9, 1.00, 5.69), (2.20, 1.5512, 35.4, 1.16, 3.41), (2.40, 1.5663, 11.25, 1.30, 1.83),
    (2.50, 1.5684, 1.75, 1.34, 1.20), (3.00, 1.5689, 0.28, 1.35, 1.10), (5.00, 1.5708, 0.29, 1.35, 1.10),
]


@pytest.mark.parametrize('t, theta, omega, i_a, u', SAMPLE_TABLE)
def test_sample_table_of_the_default_variant(default_sol, t, theta, omega, i_a, u):
    k = _node(default_sol, t)
    # ± 1 %, and half a unit of the printed last digit where that is larger (values near zero)
    assert default_sol.theta_bar[k] == pytest.approx(theta, rel=PEAK_REL, abs=1e-4)
    assert default_sol.omega_m[k] == pytest.approx(omega, rel=PEAK_REL, abs=0.005)
    assert default_sol.i_a[k] == pytest.approx(i_a, rel=PEAK_REL, abs=0.005)
    assert default_sol.u[k] == pytest.approx(u, rel=PEAK_REL, abs=0.005)


@pytest.mark.parametrize('variant, upper_band, floor', [('default', (0.20, 1.20), (1.51, 2.05)),
                                                        ('paper', (0.20, 1.21), (1.52, 2.06))])
def test_structure_of_the_optimum(default_sol, paper_sol, p, variant, upper_band, floor):
    """Current-limited start, voltage-limited cruise, coasting on the current floor (active windows)."""
    r = default_sol if variant == 'default' else paper_sol
    u_m, u_M = drv.voltage_min(r.e_a, p.V_hat), drv.voltage_max(r.e_a, p.V_hat)
    band_top = u_M - r.settings.voltage_margin * (u_M - u_m)
    windows = {
        'current max': (_active_window(r, r.i_a > 0.5 * p.i_aM - 1e-3), (0.01, 0.19)),
        'upper band': (_active_window(r, r.u > band_top - 1e-3), upper_band),
        'current floor': (_active_window(r, r.i_a < 0.05 * p.i_aM + 1e-3), floor),
    }
    for name, (got, expected) in windows.items():
        assert got == pytest.approx(expected, abs=0.015), name


# ------------------------------------------------------------------------------------------ paper variant

def test_ocp_check_values_of_the_paper_variant(paper_sol, p):
    r = paper_sol
    assert r.success and r.theta_ub is False
    for name, value in r.max_violation().items():
        assert value <= 1e-6, f'{name} violated by {value:g}'
    assert np.max(r.eps) < 1e-5
    assert r.cost == pytest.approx(1.737e4, rel=1e-3)
    assert r.opening_time(0.99) == pytest.approx(2.18, abs=T99_TOL)
    assert r.opening_time(0.999) == pytest.approx(2.30, abs=T99_TOL)
    assert r.theta_bar.max() - p.theta_f == pytest.approx(10.8e-3, rel=PEAK_REL)   # 0.62° past the stop
    t_cross, omega_cross = _crossing(r, p.theta_f)
    assert t_cross == pytest.approx(2.32, abs=T99_TOL)
    assert omega_cross == pytest.approx(22.5, rel=PEAK_REL)
    assert r.i_a.max() == pytest.approx(10.000, rel=PEAK_REL)
    assert r.omega_m.max() == pytest.approx(309.4, rel=PEAK_REL)
    assert r.e_a.max() == pytest.approx(21.66, rel=PEAK_REL)
    assert r.omega_m[-1] == pytest.approx(0.33, abs=0.01)
    assert r.i_a[-1] == pytest.approx(1.349, rel=PEAK_REL)


def test_integral_stage_cost_option_moves_t99_by_at_most_one_period(solver, p, settings, default_sol):
    r = solver.solve(p, settings=dataclasses.replace(settings, stage_cost_times_Ts=True))
    assert r.success
    assert abs(r.opening_time(0.99) - default_sol.opening_time(0.99)) <= settings.Ts + 1e-9
    assert r.cost < default_sol.cost                                 # the stage sum is weighted by Ts


# ------------------------------------------------------------------------------------------ outputs

def test_from_ocp_gives_reference_speed_angle_and_feedforward(default_sol):
    ref = BarrierReference.from_ocp(default_sol)
    assert len(ref) == default_sol.settings.N + 1 and ref.dt == pytest.approx(default_sol.settings.Ts)
    np.testing.assert_array_equal(ref.omega_m, default_sol.omega_m)
    np.testing.assert_array_equal(ref.theta_m, default_sol.theta_m)
    np.testing.assert_array_equal(ref.u_ff, default_sol.u)
    sample = ref.sample(1.0)
    k = _node(default_sol, 1.0)
    assert (sample.omega_m, sample.theta_m, sample.u_ff) == (default_sol.omega_m[k], default_sol.theta_m[k],
                                                             default_sol.u[k])


def test_result_reports_solver_statistics(default_sol, paper_sol, solver):
    assert default_sol.iterations > 0 and default_sol.solve_time_s > 0.0
    # the build is charged to the first solve of the solver only
    assert sorted([default_sol.build_time_s, paper_sol.build_time_s]) == [0.0, pytest.approx(solver.build_time_s)]
    assert not default_sol.warm_started and default_sol.backend == solver.backend
    assert default_sol.v.shape == (default_sol.settings.N,) and default_sol.eps.shape == default_sol.t.shape


# ------------------------------------------------------------------------------------------ warm start, backends

def _same_solution(a, b):
    for name, tol in (('i_a', 1e-5), ('theta_m', 1e-4), ('omega_m', 1e-4), ('u', 1e-5), ('v', 1e-3)):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=tol, err_msg=name)
    assert a.cost == pytest.approx(b.cost, rel=1e-8)


def test_warm_start_from_the_solution_gives_the_same_solution(solver, p, default_sol):
    warm = solver.solve(p, warm_start=default_sol)
    assert warm.warm_started and warm.build_time_s == 0.0
    _same_solution(warm, default_sol)
    assert warm.iterations <= default_sol.iterations


def test_warm_start_across_variants_gives_the_cold_solution_in_fewer_iterations(solver, p, settings, default_sol,
                                                                                paper_sol):
    warm = solver.solve(p, settings=dataclasses.replace(settings, theta_ub=False), warm_start=default_sol)
    _same_solution(warm, paper_sol)
    assert warm.iterations <= paper_sol.iterations


def test_compiled_library_is_cached_on_disk(solver, settings):
    if shutil.which(settings.codegen_compiler) is None:
        pytest.skip(f'no {settings.codegen_compiler} on this machine')
    assert solver.backend == 'compiled' and solver.library.is_file()
    again = ocp.ReferenceOcp(settings)
    assert again.library_from_cache and again.library == solver.library


def test_without_a_compiler_the_virtual_machine_gives_the_same_solution(settings, p, default_sol):
    no_compiler = dataclasses.replace(settings, codegen_compiler='no-such-c-compiler-on-path')
    with pytest.warns(RuntimeWarning, match='code generation failed'):
        vm = ocp.ReferenceOcp(no_compiler)
    assert vm.backend == 'casadi-vm' and vm.library is None
    result = vm.solve(p, warm_start=default_sol)
    assert result.backend == 'casadi-vm'
    _same_solution(result, default_sol)


def test_failed_solve_raises_ocp_error_with_the_status(settings, p):
    capped = ocp.ReferenceOcp(dataclasses.replace(settings, ipopt_max_iter=3))
    with pytest.raises(ocp.OcpError) as info:
        capped.solve(p)
    assert info.value.status == 'Maximum_Iterations_Exceeded'
    assert info.value.iterations == 3 and info.value.result.success is False
    assert 'Maximum_Iterations_Exceeded' in str(info.value)


def test_solve_refuses_settings_or_warm_start_of_another_structure(solver, p, settings, default_sol):
    with pytest.raises(ConfigError) as info:
        solver.solve(p, settings=dataclasses.replace(settings, N=400))
    assert info.value.field == 'settings'
    short = dataclasses.replace(default_sol, w=default_sol.w[:-1])
    with pytest.raises(ConfigError) as info:
        solver.solve(p, warm_start=short)
    assert info.value.field == 'warm_start'


def test_solve_reference_ocp_reuses_the_built_solver(settings, p, default_sol):
    first = ocp.solve_reference_ocp(p, settings, warm_start=default_sol)
    second = ocp.solve_reference_ocp(p, settings, warm_start=default_sol)
    assert first.build_time_s > 0.0 and second.build_time_s == 0.0
    assert ocp.reference_ocp(settings) is ocp.reference_ocp(dataclasses.replace(settings, theta_ub=False))
