"""The shipped visual-servo campaign perturbs the true arm's link lengths: a small run carries them as columns,
every draw inside the file's ±5 %, and each sample's verdict is the one its own draw gives in batch."""
import argparse

import numpy as np
import pytest

from robust_control_ros.campaign_command import add_sweep_parser, run_sweep_campaign
from robust_control_ros.campaigns import store
from robust_control_ros.campaigns.spec import load_campaign
from robust_control_ros.resources import config_path

pytestmark = pytest.mark.slow

N = 4
LINK_KEYS = ('plant.link_scale_l2', 'plant.link_scale_l3')


def _args(*argv):
    parser = argparse.ArgumentParser()
    add_sweep_parser(parser.add_subparsers(dest='command'))
    return parser.parse_args(['sweep', *map(str, argv)])


def test_the_shipped_campaign_draws_both_link_lengths():
    campaign = load_campaign(config_path('campaigns', 'visual_servo.yaml'))
    for key in LINK_KEYS:
        assert key in campaign.values(0)
        draws = [campaign.values(i)[key] for i in range(50)]
        assert all(0.95 <= v <= 1.05 for v in draws) and np.std(draws) > 0.01


def test_a_small_visual_servo_campaign_carries_the_link_lengths(tmp_path):
    out = tmp_path / 'vs'
    status, summary = run_sweep_campaign(_args('visual_servo', '--n', N, '--workers', 1, '--out', out))
    assert status == 0 and summary['overall']['n'] == N
    campaign = load_campaign(out / 'campaign.yaml', check=False)
    results = store.read_results(out)
    assert results['sample'] == list(range(N))
    assert all(e == '' for e in results['error'])
    for key in LINK_KEYS:
        column = results[f'p:{key}']
        for i, value in enumerate(column):
            assert value == pytest.approx(campaign.values(i)[key], rel=1e-12)
        assert len(set(column)) == N                                  # every sample its own length
    # a sample replayed in batch with its own draw gives the verdict the campaign recorded
    from robust_control_ros.campaigns import systems
    for i in range(N):
        row = systems.run_sample(campaign, campaign.values(i))
        assert all(o['passed'] for o in row['outcomes']) == results['passed'][i]


def test_the_drawn_link_lengths_reach_the_plant():
    """The sample (of the first 20) with the largest drawn link error, its other parameters put back to nominal,
    ends farther from φ_d than the same sample with nominal links: the columns are not just recorded."""
    from robust_control_ros.campaigns import systems
    campaign = load_campaign(config_path('campaigns', 'visual_servo.yaml'))
    draws = [campaign.values(i) for i in range(20)]
    values = max(draws, key=lambda v: max(abs(v[key] - 1.0) for key in LINK_KEYS))
    assert max(abs(values[key] - 1.0) for key in LINK_KEYS) > 0.03
    values = dict(values, **{'plant.camera_roll_deg': 0.0, 'plant.gravity_scale': 1.0, 'plant.payload': 0.0})
    errors = []
    for v in (dict(values, **{key: 1.0 for key in LINK_KEYS}), values):
        row = systems.run_sample(campaign, v)
        ends = [o['value'] for o in row['outcomes'] if 'abs_err_end' in o['label']]
        assert len(ends) == 2
        errors.append(max(float(np.max(e)) for e in ends))
    assert errors[0] < 0.05 < errors[1]                                     # deg
