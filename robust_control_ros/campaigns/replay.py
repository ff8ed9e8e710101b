"""Run one sample of a campaign again, in this process, and print its criteria.

``python -m robust_control_ros.campaigns.replay OUT/campaign.yaml INDEX`` (the command the report prints for
each worst sample); exit 0 if the sample passes, 1 if it fails, 2 for a bad campaign file or index.
"""
import sys

from robust_control_ros.campaigns.spec import load_campaign
from robust_control_ros.campaigns.worker import sample_row
from robust_control_ros.errors import ConfigError

__all__ = ['replay', 'main']


def replay(campaign_file, index):
    """``(row, criteria)`` of sample ``index`` (see :func:`robust_control_ros.campaigns.worker.sample_row`)."""
    campaign = load_campaign(campaign_file)
    if not 0 <= index < campaign.n:
        raise ConfigError('index', f'must be in [0, {campaign.n - 1}], got {index}')
    return sample_row(campaign, index)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    try:
        if len(argv) != 2 or not argv[1].isdigit():
            raise ConfigError('arguments', 'usage: python -m robust_control_ros.campaigns.replay CAMPAIGN INDEX')
        row, criteria = replay(argv[0], int(argv[1]))
    except ConfigError as exc:
        print(f'replay: configuration error: {exc}', file=sys.stderr)
        return 2
    for path in (k for k in row if k.startswith('p:')):
        print(f'{path[2:]} = {row[path]:.6g}')
    for label, (text, controller) in criteria.items():
        verdict = 'PASS' if row[f'c:{label}:passed'] else 'FAIL'
        print(f'{verdict} {controller + ": " if controller else ""}{text}: {row[f"c:{label}:value"]:.6g}')
    if row['error']:
        print(f'ERROR {row["error"]}')
    print(f'sample {row["sample"]}: {"PASS" if row["passed"] else "FAIL"}')
    return 0 if row['passed'] else 1


if __name__ == '__main__':
    sys.exit(main())
