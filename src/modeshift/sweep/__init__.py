"""Sweeps at scale: grids and Monte Carlo draws of scenarios, run in batched chunks.

* :mod:`.spec`: the sweep file (TOML), its validation and expansion into rows,
  the limit on the number of rows (:data:`DEFAULT_MAX_ROWS`, ``--max-rows``);
* :mod:`.runner`: chunks as batched simulations, in-process or on a Dask
  cluster; :mod:`.rows` one chunk's rows, :mod:`.checks` the checks of the
  arguments, :mod:`.scheduler` the checked connection (connect and answer timeouts);
* :mod:`.store`: the output directory's lock (one writer), Parquet chunks
  carrying their own metadata and the manifest, written atomically and
  verified on ``--resume`` and on reading;
* :mod:`modeshift.report.sweep`: quantiles, worst cases with their ``modeshift run``
  line, comfort verdicts, PNGs.
"""

from __future__ import annotations

from .runner import (
    DEFAULT_ANSWER_TIMEOUT_S,
    DEFAULT_CHUNK,
    DEFAULT_CONNECT_TIMEOUT_S,
    SweepSummary,
    SweepWarning,
    compute_chunk,
    connect_scheduler,
    read_rows,
    run_sweep,
)
from .spec import DEFAULT_MAX_ROWS, Draw, GridAxis, SweepSpec, load_spec, parse_spec
from .store import MAX_CHUNK, MAX_CHUNKS, OutputLock

__all__ = [
    "DEFAULT_CHUNK", "DEFAULT_CONNECT_TIMEOUT_S", "DEFAULT_ANSWER_TIMEOUT_S", "SweepSummary", "SweepWarning",
    "compute_chunk", "connect_scheduler", "read_rows", "run_sweep",
    "DEFAULT_MAX_ROWS", "Draw", "GridAxis", "SweepSpec", "load_spec", "parse_spec",
    "MAX_CHUNK", "MAX_CHUNKS", "OutputLock",
]
