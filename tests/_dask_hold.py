"""Dask worker preload of the worker-death test: this worker holds every sweep chunk it starts.

With ``MODESHIFT_TEST_HOLD_DIR`` set, each chunk this worker starts writes ``started-<chunk start row>`` into
that folder and then waits (for at most :data:`HOLD_MAX_S`) until a file ``release`` appears there before it
computes.  The test can then kill the worker while it certainly has a chunk in flight, whatever the machine's load.
Without the variable the preload changes nothing.
"""

from __future__ import annotations

import importlib
import os
import time
from pathlib import Path

from modeshift.sweep import runner

HOLD_MAX_S = 900.0
"""Longest hold of one chunk, s (a bound, so that a worker left behind cannot hang for ever)."""

_HOLD_DIR = os.environ.get("MODESHIFT_TEST_HOLD_DIR")
_compute_chunk = runner.compute_chunk
_HOME = importlib.import_module(_compute_chunk.__module__)
"""The module that defines ``compute_chunk``: the name the client pickles it by."""


def _held_compute_chunk(*args, **kwargs):
    hold = Path(_HOLD_DIR)
    (hold / f"started-{args[2]}").touch()  # args: base, controller, start row, ...
    deadline = time.monotonic() + HOLD_MAX_S
    while not (hold / "release").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return _compute_chunk(*args, **kwargs)


if _HOLD_DIR:
    # the client pickles compute_chunk by reference (its defining module and name), so this worker runs the
    # held one when that module's name is rebound
    _HOME.compute_chunk = _held_compute_chunk
    runner.compute_chunk = _held_compute_chunk
