"""Identify -> design -> run: a barrier 20 % off nominal, identified from its two [BB] §IV-B
experiments, designed for with the package's design command, and run in S0 against the nominal design.

The identified parameter file goes through the same path as ``robust-control design barrier --params FILE``
(``run_design_command``); the opening runs on the true plant with the scenario S0 controller (LMI (20, π/6))
through :class:`robust_control_ros.barrier.evaluation.EvaluationCase`.
"""
import pytest

from robust_control_ros.barrier.design import load_design
from robust_control_ros.barrier.design_command import run_design_command
from robust_control_ros.barrier.evaluation import EvaluationCase, load_case, paper_controllers
from robust_control_ros.barrier.metrics import IMPACT_SPEED_LIMIT
from robust_control_ros.estimation.barrier_experiments import gearmotor_staircase, locked_rotor_steps
from robust_control_ros.estimation.barrier_identification import identify_barrier, write_identification
from robust_control_ros.resources import config_path

from .test_offline import true_barrier


@pytest.fixture(scope='module')
def end_to_end(tmp_path_factory):
    out = tmp_path_factory.mktemp('identify')
    true = true_barrier()
    ident = identify_barrier(locked_rotor_steps(true, seed=5), gearmotor_staircase(true, seed=5),
                             config_path('barrier', 'params.yaml'))
    write_identification(ident, out / 'identified')
    assert run_design_command(out / 'identified' / 'params.yaml', out / 'design', tradeoff=False) == 0
    identified_design = load_design(out / 'design')
    s0 = load_case('S0')                                 # the nominal design artifact and the S0 plant section
    controller = next(c for c in paper_controllers() if c.key == 'lmi_20_pi6')
    runs = {}
    for name, design in (('nominal', s0.design), ('identified', identified_design)):
        case = EvaluationCase('S0', s0.scenario, true, design)
        runs[name] = case.run(controller).metrics()
    return true, ident, identified_design, runs


@pytest.mark.slow
def test_the_design_is_made_for_the_identified_parameters(end_to_end):
    true, ident, design, _ = end_to_end
    assert design.params == ident.params
    for name in ('R_a', 'L_a', 'k_t', 'J_mg', 'tau_c'):
        assert abs(getattr(design.params, name) / getattr(true, name) - 1) < 0.03, name
    assert design.ocp['status'] == 'Solve_Succeeded'


@pytest.mark.slow
def test_identified_design_beats_the_nominal_design_on_the_true_plant(end_to_end):
    _, _, _, runs = end_to_end
    nominal, identified = runs['nominal'], runs['identified']
    assert identified['nrmse_window'] < 0.5 * nominal['nrmse_window']
    assert identified['nrmse_window'] < 0.02                          # nominal plant, nominal design: 0.0092
    assert identified['nrmse_literal'] < nominal['nrmse_literal']
    for m in (nominal, identified):
        assert m['impact_speed_bar'] is None or m['impact_speed_bar'] <= IMPACT_SPEED_LIMIT
    assert identified['final_angle_deg'] == pytest.approx(90.0, abs=0.5)
