"""Robustness campaigns: many perturbed runs of one scenario on Dask (``robust-control sweep``, docs/campaigns.md).

Modules: :mod:`.spec` (the campaign file), :mod:`.sampling` (distributions, draws from (seed, index)),
:mod:`.systems` (one batch run of each system), :mod:`.worker` (a chunk of samples on a worker),
:mod:`.store` (Parquet part files), :mod:`.runner` (the Dask driver), :mod:`.stats` (Wilson interval, rank
correlation), :mod:`.report` (tables, worst samples, plots), :mod:`.replay` (re-run one sample), :mod:`.bench`.
"""

__all__ = []
