"""The PMSM d-axis injection run over real DDS (plant_simulator pmsm model, excitation_source current loops,
parameter_estimator Mode B) into a bag, then ``robust-control identify --plant pmsm`` on that bag."""
import pytest

from robust_control_ros.cli import main as cli_main
from robust_control_ros.pmsm.params import default_motor_params, load_motor_params
from robust_control_ros.identification.scenarios import schedule_length
from robust_control_ros.bags import read_bag
from robust_control_ros.ros.bringup import run_cases
from robust_control_ros.scenario import load_scenario


@pytest.fixture
def own_domain(ros_env):
    """The integration tests' DDS settings on a domain of this file's own: the runner records every topic, so
    a test of another system running at the same time must not land in this bag."""
    return dict(ros_env, ROS_DOMAIN_ID='55')


@pytest.mark.slow
def test_pmsm_injection_over_ros_identifies_the_machine(own_domain, tmp_path):
    ros_env = own_domain
    summary = run_cases(load_scenario('identification_pmsm'), tmp_path / 'run', progress=False, env=ros_env)
    assert 'error' not in summary, summary.get('error')
    assert summary['passed'], summary['criteria']
    assert cli_main(['identify', str(tmp_path / 'run' / 'bag'), '--plant', 'pmsm', '--namespace', '/identification', '--out', str(tmp_path / 'id')]) == 0
    identified, true = load_motor_params(tmp_path / 'id' / 'params.yaml'), default_motor_params()
    for name, tol in (('R', 0.02), ('Ld', 0.03), ('Lq', 0.03), ('psi_f', 0.01)):
        assert abs(getattr(identified, name) / getattr(true, name) - 1) < tol, name
    assert (identified.P, identified.J, identified.B) == (true.P, true.J, true.B)
    assert (tmp_path / 'id' / 'report.yaml').is_file()


@pytest.mark.slow
def test_a_late_start_request_still_runs_the_whole_staircase(own_domain, tmp_path, late_start_requests):
    """A run counted from the start request instead of the schedule's first sample lost its end when the request
    reached excitation_source late (CI: online R_a 20 % off): the last steps and the tail at rest, which refresh
    the poorly excited online in-service estimate (the PE window of estimator.yaml).  Every start request leaves the
    runner 1 s late here (about 0.2 s of rig time each); the run counts from excitation_state, so the bag holds
    every sample of the schedule and the whole 0.25 s tail after it.  The estimator's reset goes out 1 s before
    the schedule begins; it updates from the first excited sample only (``limits.u_start``), so the rest in
    between does not spend its warm-up (which had left R_a 1.4–2.4 % off against its 2 % criterion, L_a 54–82 %):
    every criterion, online and offline, passes."""
    late_start_requests(1.0)
    scenario = load_scenario('identification_staircase')
    summary = run_cases(scenario, tmp_path / 'run', progress=False, env=own_domain)
    assert 'error' not in summary, summary.get('error')
    assert summary['passed'], [c for c in summary['criteria'] if not c['passed']]
    detail = scenario.detail
    n = schedule_length(detail.experiment, detail.excitation, detail.sample_time)
    bag = read_bag(tmp_path / 'run' / 'bag', topics=['/identification/excitation_state', '/identification/plant_state'])
    active = [m.data for _, m in bag['/identification/excitation_state'] if m.data[1] > 0.5]
    assert [int(row[2]) for row in active] == list(range(1, n + 1))          # every sample of the schedule
    tail = round(scenario.duration / detail.sample_time) - n
    after = [m for _, m in bag['/identification/plant_state'] if m.data[0] > active[-1][0] + 1e-6]
    assert len(after) >= tail - 2, f'{len(after)} rows after the schedule, the tail has {tail}'


@pytest.mark.slow
def test_the_experiment_waits_for_the_estimator_to_hear_the_plant(own_domain, tmp_path, late_reader):
    """The runner hears the estimator (its estimates are recorded) before the estimator's plant_state reader
    has matched; started then, the locked-rotor schedule ran without the estimator (CI: online R_a 1100 %,
    L_a 116 % off, the first sample taken at the end).  Here that reader is created 8 s late, longer than the
    whole schedule; the runner waits for the estimator's first sample (its ``t``) before the start."""
    env = late_reader(own_domain, 'parameter_estimator', 'plant_state', 8.0)
    summary = run_cases(load_scenario('identification_locked'), tmp_path / 'run', progress=False, env=env)
    assert 'error' not in summary, summary.get('error')
    assert summary['passed'], [c for c in summary['criteria'] if not c['passed']]
