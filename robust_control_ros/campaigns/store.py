"""Campaign results on disk: one Parquet part file per chunk, written atomically, and the tool's manifest.

``<out>/results/part-<chunk>.parquet`` appears whole or not at all (written to a temporary name, then
``os.replace``): after the loss of a worker or of the driver, every part present is a finished chunk, and
``--resume`` runs only the chunks that have none.  ``<out>/manifest.json`` lists every file the tool wrote;
nothing else in ``--out`` is ever replaced or deleted.
"""
import json
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from robust_control_ros.errors import ConfigError

__all__ = ['RESULTS_DIR', 'MANIFEST', 'part_path', 'write_part', 'finished_chunks', 'read_results', 'Manifest']

RESULTS_DIR = 'results'
MANIFEST = 'manifest.json'
_TOOL = 'robust-control sweep'


def part_path(out_dir, chunk_id):
    """``<out>/results/part-<chunk, 6 digits>.parquet``."""
    return Path(out_dir) / RESULTS_DIR / f'part-{int(chunk_id):06d}.parquet'


def write_part(out_dir, chunk_id, rows):
    """Write one chunk's rows as one Parquet file (one row group), atomically; returns its path."""
    path = part_path(out_dir, chunk_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    pq.write_table(pa.Table.from_pylist(rows), tmp, row_group_size=max(1, len(rows)))
    os.replace(tmp, path)
    return path


def finished_chunks(out_dir):
    """Chunk ids that have a part file."""
    folder = Path(out_dir) / RESULTS_DIR
    if not folder.is_dir():
        return set()
    return {int(p.stem.split('-')[1]) for p in folder.glob('part-*.parquet') if p.stem.split('-')[1].isdigit()}


def read_results(out_dir):
    """All part files as one ``{column: list}`` (columns missing from a part are None), sorted by sample."""
    folder = Path(out_dir) / RESULTS_DIR
    tables = [pq.read_table(p) for p in sorted(folder.glob('part-*.parquet'))] if folder.is_dir() else []
    if not tables:
        return {}
    table = pa.concat_tables(tables, promote_options='default')
    table = table.sort_by('sample')
    return table.to_pydict()


class Manifest:
    """``<out>/manifest.json``: the campaign digest and every file the tool wrote there (relative paths)."""

    def __init__(self, out_dir):
        self.out_dir = Path(out_dir)
        self.path = self.out_dir / MANIFEST
        self.data = {'tool': _TOOL, 'campaign': None, 'files': []}
        if self.path.exists():
            try:
                data = json.loads(self.path.read_text())
            except (OSError, ValueError):
                raise ConfigError('--out', f'{self.path} is not a manifest this tool wrote') from None
            if not isinstance(data, dict) or data.get('tool') != _TOOL:
                raise ConfigError('--out', f'{self.path} is not a manifest this tool wrote')
            self.data = data

    @property
    def files(self):
        return set(self.data.get('files', []))

    def check_free(self, names):
        """Refuse ``--out`` if it holds one of ``names`` (relative) that this tool did not write."""
        for name in names:
            if (self.out_dir / name).exists() and name not in self.files:
                raise ConfigError('--out', f'{self.out_dir / name} exists and was not written by {_TOOL} '
                                           '(choose another --out)')

    def add(self, *paths):
        files = self.files
        for p in paths:
            files.add(str(Path(p).resolve().relative_to(self.out_dir.resolve())))
        self.data['files'] = sorted(files)

    def remove_results(self):
        """Delete the part files this tool wrote (a fresh run of a campaign in the same --out)."""
        kept = []
        for name in self.data.get('files', []):
            if name.startswith(f'{RESULTS_DIR}/part-'):
                (self.out_dir / name).unlink(missing_ok=True)
            else:
                kept.append(name)
        self.data['files'] = kept

    def save(self, digest=None):
        if digest is not None:
            self.data['campaign'] = digest
        self.out_dir.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f'.{MANIFEST}.tmp')
        tmp.write_text(json.dumps(self.data, indent=1) + '\n')
        os.replace(tmp, self.path)
