"""Robustness sweep over random barriers (J, friction, k_t, R_a ±20 %, constant wind ±10 N·m), small n."""
import json

import numpy as np
import pytest

from robust_control_ros.barrier.evaluation import NOMINAL_SCENARIO, load_case
from robust_control_ros.barrier.metrics import IMPACT_SPEED_LIMIT
from robust_control_ros.barrier.sweep import (PARAMETER_SPREAD, WIND_SPREAD, SweepPlant, draw_plants, run_sweep,
                                              run_sweep_command)
from robust_control_ros.errors import ConfigError

pytestmark = pytest.mark.slow


N_PLANTS = 40        # the first 40 plants of the seed-0 sweep (about 5 s); they include fast-impact cases


@pytest.fixture(scope='module')
def sweep():
    return run_sweep(n=N_PLANTS, seed=0)


def test_draws_are_uniform_in_the_stated_ranges_and_reproducible():
    plants = draw_plants(400, seed=3)
    a = np.array([[p.J_scale, p.fr_scale, p.k_t_scale, p.R_a_scale] for p in plants])
    wind = np.array([p.tau_w0 for p in plants])
    assert np.all(np.abs(a - 1.0) <= PARAMETER_SPREAD) and np.all(np.abs(wind) <= WIND_SPREAD)
    # the draws fill the ranges (a uniform sample of 400 comes within 2 % of both ends)
    assert np.all(a.min(axis=0) < 1.0 - 0.9 * PARAMETER_SPREAD) and np.all(a.max(axis=0) > 1.0 + 0.9 * PARAMETER_SPREAD)
    assert wind.min() < -0.9 * WIND_SPREAD and wind.max() > 0.9 * WIND_SPREAD
    assert draw_plants(400, seed=3) == plants and draw_plants(400, seed=4) != plants


@pytest.mark.parametrize('n', [0, -5, 2.5, True])
def test_bad_plant_count_is_refused_naming_n(n):
    with pytest.raises(ConfigError) as info:
        draw_plants(n)
    assert info.value.field == 'n'


def test_parameter_changes_reach_the_plant_only():
    nominal = load_case(NOMINAL_SCENARIO)
    case = SweepPlant(J_scale=1.1, fr_scale=0.9, k_t_scale=1.2, R_a_scale=0.8, tau_w0=-7.0).apply(nominal)
    assert case.plant_params.k_t == pytest.approx(1.2 * nominal.plant_params.k_t)
    assert case.plant_params.R_a == pytest.approx(0.8 * nominal.plant_params.R_a)
    assert case.design is nominal.design                                     # the controllers keep the nominal model
    law, _ = case.build_law(next(c for c in _controllers() if c.key == 'lmi_20_pi6'))
    assert law.params == nominal.design.params
    plant = case.build_plant()
    assert plant.params.k_t == pytest.approx(0.084) and plant.params.J_mg == pytest.approx(1.1 * 1.2e-4)
    assert plant.params.tau_c == pytest.approx(0.9 * 0.075) and plant.wind == (-7.0, 0.0, 0.5)
    assert nominal.build_plant().params == nominal.plant_params              # the nominal case is untouched


def _controllers():
    from robust_control_ros.barrier.evaluation import paper_controllers
    return paper_controllers()


def test_sweep_safety_goal_is_missed_only_where_the_driver_cannot_brake(sweep):
    """Safety goal of docs/evaluation.md on random plants: the LMI controllers reach the open stop faster than
    0.05 rad/s only on plants where, for the whole approach, they ask for less than the driver's minimum
    voltage ū_a,m (eq. 16a) and no current flows: the unidirectional driver cannot brake, the bar coasts."""
    nominal = load_case(NOMINAL_SCENARIO)
    controllers = {c.key: c for c in sweep.controllers}
    violations = sweep.impact_violations()
    assert violations, 'the seed-0 sample is expected to contain heavy-bar plants that coast into the stop'
    for index, key, speed in violations:
        assert controllers[key].proposed
        log = sweep.plants[index].apply(nominal).run(controllers[key])
        assert log.impact.omega_bar == pytest.approx(speed, rel=1e-9)          # the same run again
        approach = (log.t >= log.impact.t - 0.5) & (log.t < log.impact.t)
        assert np.all(log.u_s[approach] > log.u[approach])                   # saturated at ū_a,m: δ = δ_m
        assert np.all(log.i_mean[approach] < 0.05)                           # no current, no braking torque
        assert sweep.plants[index].J_scale > 1.1                             # a heavier bar than the model


def test_sweep_safety_goal_holds_for_bars_not_heavier_than_the_model(sweep):
    for c in sweep.controllers:
        if not c.proposed:
            continue
        for plant, m in zip(sweep.plants, sweep.metrics[c.key]):
            if plant.J_scale <= 1.0:
                assert m['impact_speed_bar'] is None or m['impact_speed_bar'] <= IMPACT_SPEED_LIMIT, (c.key, plant)


def test_sweep_proposed_tracks_better_than_the_baseline(sweep):
    stats = sweep.statistics()
    baseline = sweep.values('baseline', 'nrmse_window')
    for key in ('lmi_10_pi6', 'lmi_20_pi6', 'lmi_30_pi18'):
        proposed = sweep.values(key, 'nrmse_window')
        assert np.mean(proposed < baseline) >= 0.9                           # plant by plant
        assert stats[key]['nrmse_window']['p50'] < 0.5 * stats['baseline']['nrmse_window']['p50']
    for entry in stats.values():
        p = entry['nrmse_window']
        assert p['p5'] <= p['p50'] <= p['p95'] <= p['worst']


def test_sweep_command_writes_results(tmp_path, capsys):
    status = run_sweep_command(4, tmp_path, seed=1)
    document = json.loads((tmp_path / 'sweep.json').read_text())
    assert document['n'] == 4
    assert status == (0 if not document['impact_violations'] else 1)
    assert set(document['statistics']) == {'lmi_10_pi6', 'lmi_20_pi6', 'lmi_30_pi18', 'baseline'}
    rows = (tmp_path / 'sweep.csv').read_text().splitlines()
    assert len(rows) == 1 + 4 * 4
    assert (tmp_path / 'sweep.png').stat().st_size > 0 and (tmp_path / 'sweep.md').stat().st_size > 0
    assert 'safety:' in capsys.readouterr().out


@pytest.mark.slow
def test_braking_margin_design_meets_the_impact_target_on_the_full_sweep():
    """With the plan's current floor at 0.075 i_aM (config/barrier/designs/braking_margin) the controller keeps
    1.5 A of braking authority in the coasting phase: no LMI design reaches the stop faster than 0.05 rad/s on
    any of the 200 plants of `robust-control sweep barrier --n 200` (the paper's 0.05 i_aM misses on 6)."""
    from robust_control_ros.resources import config_path
    proposed = [c for c in _controllers() if c.proposed]
    result = run_sweep(n=200, seed=0, controllers=proposed, design_dir=config_path('barrier', 'designs',
                                                                                   'braking_margin'))
    assert result.impact_violations() == []
    stats = result.statistics()
    for controller in proposed:
        assert stats[controller.key]['impact_speed_bar']['worst'] < 0.01
        assert stats[controller.key]['nrmse_window']['p50'] < 0.013


def test_braking_margin_design_meets_the_impact_target_in_s0_to_s10():
    from robust_control_ros.barrier.evaluation import evaluate_scenarios, impact_safety
    from robust_control_ros.resources import config_path
    table = evaluate_scenarios(controllers=[c for c in _controllers() if c.proposed], keep_logs=False,
                               design_dir=config_path('barrier', 'designs', 'braking_margin'))
    assert impact_safety(table) == []
    for scenario in table.scenarios:
        for key in ('lmi_10_pi6', 'lmi_20_pi6', 'lmi_30_pi18'):
            assert table.metrics[(scenario, key)]['t99'] == pytest.approx(2.42, abs=0.03)   # the price: +0.18 s


def test_a_missing_design_directory_is_named_with_the_command_that_makes_it(tmp_path):
    missing = tmp_path / 'designs' / 'mine'
    with pytest.raises(ConfigError) as info:
        run_sweep(n=1, design_dir=missing)
    assert f'no design directory {missing} ' in str(info.value)
    assert f'`robust-control design barrier --out {missing}`' in str(info.value)
