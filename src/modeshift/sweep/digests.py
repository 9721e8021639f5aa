"""Content digests of the files a sweep names, so that its spec hash changes when one of them does.

Every file of a scenario's ``extends`` chain and a cycle's CSV file are hashed by content (SHA-256 of
their bytes, read as regular files of bounded size); a drive cycle's trace by its samples.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["file_digest", "trace_digest", "scenario_files"]


def file_digest(path: str | Path, what: str) -> str:
    """SHA-256 of a file's content (a regular file of at most 64 MiB).

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        The field that names it, for messages (``scenario``, ``cycle``).
    """
    from ..fileio import read_input_bytes

    return hashlib.sha256(read_input_bytes(path, what, max_bytes=64 << 20)).hexdigest()


def trace_digest(trace: Any) -> str:
    """SHA-256 of a drive cycle's samples (time and speed, float64).

    Parameters
    ----------
    trace : modeshift.cycle.Trace
        The trace.
    """
    h = hashlib.sha256()
    for a in (trace.t_s, trace.v_m_s):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


def scenario_files(scenario: str) -> dict[str, str]:
    """SHA-256 of every file of a scenario's ``extends`` chain that sets a value, by path ({} for a shipped one).

    Parameters
    ----------
    scenario : str
        Shipped name or TOML path.
    """
    from ..scenario.io import list_scenarios, load_scenario_sources

    shipped = set(list_scenarios())
    _, _, _, origin = load_scenario_sources(scenario)
    paths = {lbl for lbl in origin.values() if lbl not in shipped}
    if scenario not in shipped and Path(scenario).is_file():
        paths.add(scenario)
    return {str(Path(p).resolve()): file_digest(p, "scenario") for p in sorted(paths)}
