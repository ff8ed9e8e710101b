"""Identify -> design -> run from bags recorded over ROS 2.

A barrier whose gear-motor is off the nominal set by up to 20 % (``machine.scale`` of the identification
scenarios) runs its two [BB] §IV-B experiments over DDS (rig plant, excitation source, online estimator)
into bags; ``robust-control identify`` reads the bags and writes a parameter file; the design command designs
from it; S0 runs (batch, as test/estimation/test_end_to_end.py) on the true plant with the identified design
and with the nominal design.
"""
import pytest

from robust_control_ros.barrier.design import load_design
from robust_control_ros.barrier.design_command import run_design_command
from robust_control_ros.barrier.evaluation import EvaluationCase, load_case, paper_controllers
from robust_control_ros.barrier.metrics import IMPACT_SPEED_LIMIT
from robust_control_ros.barrier.params import BarrierParams, default_barrier_params
from robust_control_ros.cli import main as cli_main
from robust_control_ros.ros.bringup import run_cases
from robust_control_ros.scenario import load_scenario


@pytest.fixture(scope='module')
def end_to_end(tmp_path_factory):
    import os
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID='54', PYTHONUNBUFFERED='1')
    out = tmp_path_factory.mktemp('identify_ros')
    runs = {}
    for name in ('identification_locked', 'identification_staircase'):
        scenario = load_scenario(name)
        runs[name] = run_cases(scenario, out / name, progress=False, env=env)
    true = BarrierParams.from_mapping(load_scenario('identification_locked').detail.machine['params'])
    status = cli_main(['identify', str(out / 'identification_locked' / 'bag'),
                       str(out / 'identification_staircase' / 'bag'), '--plant', 'barrier', '--namespace', '/identification',
                       '--out', str(out / 'identified')])
    assert status == 0
    assert run_design_command(out / 'identified' / 'params.yaml', out / 'design', tradeoff=False) == 0
    design = load_design(out / 'design')
    s0 = load_case('S0')
    controller = next(c for c in paper_controllers() if c.key == 'lmi_20_pi6')
    metrics = {label: EvaluationCase('S0', s0.scenario, true, d).run(controller).metrics()
               for label, d in (('nominal', s0.design), ('identified', design))}
    return true, runs, design, metrics, out


@pytest.mark.slow
def test_the_machine_is_off_nominal_by_up_to_20_percent(end_to_end):
    true = end_to_end[0]
    nominal = default_barrier_params()
    offsets = {k: getattr(true, k) / getattr(nominal, k) - 1 for k in ('R_a', 'L_a', 'k_t', 'J_mg', 'b_mg', 'tau_c')}
    assert max(abs(v) for v in offsets.values()) == pytest.approx(0.2)
    assert min(abs(v) for v in offsets.values()) >= 0.15


@pytest.mark.slow
def test_both_runs_over_ros_pass_their_criteria_online_and_offline(end_to_end):
    _, runs, _, _, _ = end_to_end
    for name, summary in runs.items():
        assert 'error' not in summary, summary.get('error')
        assert summary['criteria'] and summary['passed'], (name, summary['criteria'])
    locked = runs['identification_locked']
    # the run ends with 0.25 s at rest: no transitions in the last PE window, so the estimate is held and
    # flagged POOR_EXCITATION, not lost
    assert locked['online']['status_code'] in (2.0, 3.0)               # CONVERGED or POOR_EXCITATION
    assert abs(locked['online']['values']['delay'] - 1.5e-4) < 3e-5    # the delay Δ of [BB] eq. (10)


@pytest.mark.slow
def test_identify_writes_params_the_design_accepts_close_to_the_truth(end_to_end):
    true, _, design, _, out = end_to_end
    assert (out / 'identified' / 'report.yaml').is_file()
    assert list((out / 'identified').glob('fit_*.png'))
    for name in ('R_a', 'L_a', 'k_t', 'J_mg', 'tau_c'):
        assert abs(getattr(design.params, name) / getattr(true, name) - 1) < 0.03, name
    assert design.ocp['status'] == 'Solve_Succeeded'


@pytest.mark.slow
def test_identified_design_beats_the_nominal_design_on_the_true_plant(end_to_end):
    metrics = end_to_end[3]
    nominal, identified = metrics['nominal'], metrics['identified']
    assert identified['nrmse_window'] < 0.5 * nominal['nrmse_window']
    assert identified['nrmse_literal'] < nominal['nrmse_literal']
    for m in (nominal, identified):
        assert m['impact_speed_bar'] is None or m['impact_speed_bar'] <= IMPACT_SPEED_LIMIT
    assert identified['final_angle_deg'] == pytest.approx(90.0, abs=0.5)
