"""A chunk of campaign samples on one Dask worker process.

The campaign document is parsed once per worker process (:data:`_CAMPAIGNS`, keyed by its digest); the systems
keep their own warm state in the same process (numba kernels compiled or loaded once, the barrier's frozen
design in :data:`robust_control_ros.campaigns.systems._DESIGNS`), so only the first chunk on a worker pays for it.
"""
import os
import time
import traceback

from robust_control_ros.campaigns import systems
from robust_control_ros.campaigns.spec import campaign_from_mapping

__all__ = ['run_chunk', 'sample_row', 'campaign_of']

#: Per worker process: digest of a campaign document -> Campaign.
_CAMPAIGNS = {}


def campaign_of(document):
    """The Campaign of ``document``, parsed once per process."""
    import hashlib
    import json
    key = hashlib.sha256(json.dumps(document, sort_keys=True, default=str).encode()).hexdigest()
    if key not in _CAMPAIGNS:
        _CAMPAIGNS[key] = campaign_from_mapping(document, check=False)
    return _CAMPAIGNS[key]


def sample_row(campaign, index):
    """One Parquet row of sample ``index`` and the criteria it was judged by (``{label: (text, controller)}``).

    A sample that raises is kept as a failed row with the error's last line in ``error``.
    """
    values = campaign.values(index)
    row = {'sample': int(index)}
    row.update({f'p:{path}': float(v) for path, v in values.items()})
    start = time.perf_counter()
    criteria = {}
    try:
        result = systems.run_sample(campaign, values)
    except Exception as exc:        # a sample that breaks the simulation is a finding, not a crash of the campaign
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        row.update(passed=False, error=last[:500], worst_margin=float('nan'))
    else:
        judged = [o for o in result['outcomes']
                  if campaign.system != 'barrier' or o['controller'] == campaign.controllers[0]]
        row.update(passed=all(o['passed'] for o in judged), error='',
                   worst_margin=min((o['margin'] for o in judged), default=float('nan')))
        for o in result['outcomes']:
            row[f'c:{o["label"]}:passed'] = o['passed']
            row[f'c:{o["label"]}:value'] = o['value']
            row[f'c:{o["label"]}:margin'] = o['margin']
            criteria[o['label']] = (o['text'], o['controller'])
        row.update({f'm:{k}': v for k, v in result['metrics'].items()})
    row['wall_s'] = time.perf_counter() - start
    return row, criteria


def run_chunk(document, chunk_id, indices, token=''):
    """Run samples ``indices`` of the campaign ``document``.

    Returns
    -------
    dict
        ``chunk``, ``rows`` (one dict per sample, see :func:`sample_row`, with ``worker`` (pid) and ``token``),
        ``criteria`` (``{label: (text, controller)}``).
    """
    campaign = campaign_of(document)
    rows, criteria = [], {}
    for index in indices:
        row, seen = sample_row(campaign, index)
        row.update(chunk=int(chunk_id), worker=os.getpid(), token=str(token))
        rows.append(row)
        criteria.update(seen)
    return {'chunk': int(chunk_id), 'rows': rows, 'criteria': criteria}
