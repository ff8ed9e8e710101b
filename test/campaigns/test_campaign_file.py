"""Campaign files: strict checks naming the field, deterministic draws, the Wilson interval."""
import math

import numpy as np
import pytest

from robust_control_ros.campaigns.sampling import distribution_from_mapping, draw_sample, grid_point
from robust_control_ros.campaigns.spec import campaign_from_mapping, load_campaign, SYSTEMS
from robust_control_ros.campaigns.stats import margin, spearman, wilson_interval
from robust_control_ros.criteria import Criterion
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path


def _pmsm(**changes):
    raw = {'system': 'pmsm', 'scenario': 'pmsm_s4', 'case': '++++', 'n': 4,
           'parameters': {'case.delta.R': {'dist': 'uniform', 'low': -0.5, 'high': 0.5}}}
    raw.update(changes)
    return raw


@pytest.mark.parametrize('raw, field', [
    (_pmsm(sede=3), 'sede'),
    (_pmsm(parameters={'case.delta.R': {'dist': 'triangular', 'low': 0, 'high': 1}}), 'parameters.case.delta.R.dist'),
    (_pmsm(parameters={'case.delta.R': {'dist': 'uniform', 'low': 0.5, 'high': -0.5}}),
     'parameters.case.delta.R.high'),
    (_pmsm(parameters={'case.delta.R': {'dist': 'uniform', 'low': 0, 'high': 1, 'mu': 2}}),
     'parameters.case.delta.R.mu'),
    (_pmsm(parameters={'case.delta.R': {'dist': 'loguniform', 'low': 0, 'high': 1}}), 'parameters.case.delta.R.low'),
    (_pmsm(parameters={'case.delta.X': {'dist': 'uniform', 'low': 0, 'high': 1}}), 'parameters.case.delta.X'),
    (_pmsm(parameters={'plant.nothing': {'dist': 'uniform', 'low': 0, 'high': 1}}), 'parameters.plant.nothing'),
    (_pmsm(parameters={'case.delta': {'dist': 'uniform', 'low': 0, 'high': 1}}), 'parameters.case.delta'),
    (_pmsm(parameters={'case.delta.R': {'dist': 'uniform', 'low': -5.0, 'high': 0.5}}),
     'parameters.case.delta.R'),                                             # the PMSM schema refuses R -500 %
    (_pmsm(case='nope'), 'case'),
    (_pmsm(n=0), 'n'),
    (_pmsm(system='boat'), 'system'),
    (_pmsm(grid={'case.delta.R': [0.1]}), 'parameters.case.delta.R'),        # perturbed twice
    (_pmsm(grid={'case.delta.Ld': []}), 'grid.case.delta.Ld'),
    (_pmsm(controllers=['baseline']), 'controllers'),
    ({'system': 'barrier', 'scenario': 'barrier_S0', 'n': 2,
      'parameters': {'params.k_t': {'dist': 'uniform', 'low': 0.06, 'high': 0.08}}}, 'parameters.params.k_t'),
    ({'system': 'barrier', 'scenario': 'barrier_S0', 'n': 2, 'controllers': ['lmi_99'],
      'parameters': {'plant.mismatch.J_scale': {'dist': 'uniform', 'low': 0.8, 'high': 1.2}}}, 'controllers[0]'),
])
def test_a_bad_campaign_is_refused_naming_the_field(raw, field):
    with pytest.raises(ConfigError) as info:
        campaign_from_mapping(raw)
    assert info.value.field == field


def test_an_unknown_key_in_a_file_is_one_line_naming_it(tmp_path):
    path = tmp_path / 'c.yaml'
    path.write_text('system: pmsm\nscenario: pmsm_s4\nn: 3\nparameter: {}\n')
    with pytest.raises(ConfigError) as info:
        load_campaign(path)
    assert info.value.field == 'parameter' and '\n' not in str(info.value)


@pytest.mark.parametrize('system', SYSTEMS)
def test_every_shipped_campaign_reads_without_running(system):
    from robust_control_ros.campaigns.spec import campaign_from_mapping
    from robust_control_ros import config_values as cv
    raw = cv.read_yaml_mapping(config_path('campaigns', f'{system}.yaml'), 'campaign')
    campaign = campaign_from_mapping(raw, check=False)
    assert campaign.system == system and campaign.n >= 1 and campaign.paths
    values = campaign.values(3)
    raw = campaign.mapping(values)                 # every path lands in the scenario mapping
    assert set(values) == set(campaign.paths) and raw is not campaign.base


def test_draws_depend_on_seed_and_index_only():
    params = {'a': distribution_from_mapping({'dist': 'uniform', 'low': 1.0, 'high': 2.0}, 'a'),
              'b': distribution_from_mapping({'dist': 'normal', 'mean': 0.0, 'std': 1.0, 'low': -1.0, 'high': 1.0}, 'b'),
              'c': distribution_from_mapping({'dist': 'loguniform', 'low': 1e-3, 'high': 1e-1}, 'c'),
              'd': distribution_from_mapping({'dist': 'integer', 'low': 0, 'high': 9}, 'd')}
    draws = [draw_sample(params, 7, i) for i in range(2000)]
    assert draws[123] == draw_sample(params, 7, 123)                          # any order, any process
    assert draws[123] != draw_sample(params, 8, 123)
    assert draw_sample({'a': params['a']}, 7, 5)['a'] == draws[5]['a']          # other parameters do not shift it
    a, b, c, d = (np.array([s[k] for s in draws]) for k in 'abcd')
    assert 1.0 <= a.min() and a.max() <= 2.0 and abs(a.mean() - 1.5) < 0.03
    assert -1.0 <= b.min() and b.max() <= 1.0 and abs(b.mean()) < 0.05
    assert 1e-3 <= c.min() and c.max() <= 1e-1 and abs(np.log10(c).mean() + 2.0) < 0.05   # uniform in log
    assert set(d.tolist()) == set(range(10))


def test_grid_points_enumerate_the_product_last_path_fastest():
    grid = {'x': (1, 2), 'y': ('a', 'b', 'c')}
    points = [grid_point(grid, i) for i in range(6)]
    assert points[0] == {'x': 1, 'y': 'a'} and points[1] == {'x': 1, 'y': 'b'} and points[3] == {'x': 2, 'y': 'a'}
    assert len({tuple(p.values()) for p in points}) == 6


def test_a_grid_sets_n_to_its_size():
    campaign = campaign_from_mapping(_pmsm(parameters=None, n=6, grid={'case.delta.R': [-0.5, 0.0, 0.5],
                                                                       'case.delta.B': [-0.2, 0.2]}), check=False)
    assert campaign.n == 6 and campaign.values(5) == {'case.delta.R': 0.5, 'case.delta.B': 0.2}
    with pytest.raises(ConfigError) as info:
        campaign_from_mapping(_pmsm(parameters=None, n=5, grid={'case.delta.R': [-0.5, 0.5]}), check=False)
    assert info.value.field == 'n'


def test_scale_multiplies_the_nominal_value():
    raw = {'system': 'barrier', 'scenario': 'barrier_S0', 'n': 3,
           'overrides': {'plant': {'params_override': {'k_t': 0.07}}},
           'parameters': {'plant.params_override.k_t': {'dist': 'uniform', 'low': 0.8, 'high': 1.2, 'scale': True}}}
    campaign = campaign_from_mapping(raw, check=False)
    draw = campaign.values(1)['plant.params_override.k_t']
    assert campaign.mapping(campaign.values(1))['plant']['params_override']['k_t'] == pytest.approx(0.07 * draw)
    assert campaign.base['plant']['params_override']['k_t'] == 0.07          # the base is untouched


@pytest.mark.parametrize('k, n, lo, hi', [(0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (5, 10, 0.2366, 0.7634),
                                          (81, 263, 0.2553, 0.3662)])
def test_wilson_interval_matches_the_closed_form(k, n, lo, hi):
    # reference bounds from the score interval formula evaluated independently (z = 1.95996)
    z, p = 1.959963984540054, k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    got = wilson_interval(k, n)
    assert got == pytest.approx((max(0, centre - half), min(1, centre + half)))
    assert got == pytest.approx((lo, hi), abs=1e-4)
    assert got[0] <= p <= got[1]


def test_wilson_interval_refuses_impossible_counts():
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_margin_sign_follows_the_criterion():
    le = Criterion('emax', 'le', 0.01)
    assert margin(le, 0.005) == pytest.approx(0.5) and margin(le, 0.02) == pytest.approx(-1.0)
    assert le.check(0.005) and not le.check(0.02)
    near = Criterion('tau', 'near', [1.0, 2.0], tol=0.1)
    assert margin(near, [1.05, 2.2]) == pytest.approx(-1.0)                   # the worst element decides
    assert math.isnan(margin(le, float('nan')))


def test_rank_correlation_of_monotone_and_reversed_samples():
    x = np.arange(20.0)
    assert spearman(x, x ** 3) == pytest.approx(1.0)
    assert spearman(x, -np.exp(x)) == pytest.approx(-1.0)
    assert math.isnan(spearman(x, np.ones(20)))


def _sweep_args(*argv):
    import argparse
    from robust_control_ros.campaign_command import add_sweep_parser
    parser = argparse.ArgumentParser()
    add_sweep_parser(parser.add_subparsers(dest='command'))
    return parser.parse_args(['sweep', *map(str, argv)])


def test_the_former_sweep_command_line_still_parses(tmp_path):
    args = _sweep_args('barrier', '--n', 200, '--out', tmp_path)
    assert (args.system, args.n, args.seed, args.out, args.campaign) == ('barrier', 200, None, tmp_path, None)
    assert args.workers is None and args.scheduler is None and not args.resume and args.fail_under is None


@pytest.mark.parametrize('argv, field', [
    (('pmsm', '--fail-under', 1.5), '--fail-under'),
    (('pmsm', '--n', 0), '--n'),
    (('pmsm', '--workers', 0), '--workers'),
    (('pmsm', '--design', 'x'), '--design'),
    (('pmsm', '--campaign', 'missing.yaml'), '--campaign'),
])
def test_bad_command_line_values_exit_2_naming_the_option(tmp_path, capsys, argv, field):
    from robust_control_ros.campaign_command import main
    assert main(_sweep_args(*argv, '--out', tmp_path / 'out')) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and f'configuration error: {field}' in err[0]
    assert not (tmp_path / 'out').exists()


def test_a_campaign_file_of_another_system_is_refused(tmp_path, capsys):
    from robust_control_ros.campaign_command import main
    assert main(_sweep_args('ra_pkm', '--campaign', config_path('campaigns', 'pmsm.yaml'), '--out', tmp_path)) == 2
    assert 'configuration error: system' in capsys.readouterr().err


def test_a_mechanism_path_changes_the_ra_pkm_plant_only():
    from robust_control_ros import config_values as cv
    from robust_control_ros.campaigns import systems
    raw = cv.read_yaml_mapping(config_path('campaigns', 'ra_pkm.yaml'), 'campaign')
    campaign = campaign_from_mapping(raw, check=False)
    assert campaign.base['mechanism']['m_E'] == 0.0                          # from config/ra_pkm/params.yaml
    values = dict(campaign.values(0), **{'plant.offset.0': 0.0, 'plant.offset.1': 0.0, 'plant.offset.2': 0.0})
    light = systems.run_sample(campaign, dict(values, **{'mechanism.m_E': 0.0}))
    heavy = systems.run_sample(campaign, dict(values, **{'mechanism.m_E': 0.2}))
    ee = [r['metrics']['max_ee_error'] for r in (light, heavy)]
    assert ee[1] > 1.1 * ee[0]                           # an unmodelled payload: the PD tracks worse
    assert [o['label'] for o in light['outcomes']] == ['k0_max_ee_error', 'k1_max_torque']
