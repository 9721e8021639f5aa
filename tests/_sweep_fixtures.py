"""What the sweep-integrity modules share (``tests/test_sweep_integrity*.py``): the sweep file of 20 rows in chunks
of 4, its uninterrupted reference runs (a module fixture), the one-line check and the report's quiet console.

Loaded by each of those modules from its file (``importlib``), as ``tests/test_plant_golden.py`` loads its recorder.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from modeshift.sweep import parse_spec, read_rows, run_sweep

SPEC = """
[grid]
"controller.r_w2" = [1, 10]
[monte_carlo]
n = 10
seed = {seed}
"vehicle.mass_kg" = {{ normal = [2300, 150] }}
"road.grade_deg" = {{ uniform = [-3, 3] }}
"""
CHUNK = 4
TOTAL = 20
N_CHUNKS = 5


def spec_of(seed: int = 7):
    text = SPEC.format(seed=seed)
    return parse_spec(tomllib.loads(text), text=text)


def one_line(msg: str) -> bool:
    return "\n" not in str(msg).strip()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Uninterrupted runs of seed 7 (the folder and its rows) and seed 8 (the folder)."""
    base = tmp_path_factory.mktemp("reference")
    run_sweep(spec_of(7), base / "s7", chunk=CHUNK)
    run_sweep(spec_of(8), base / "s8", chunk=CHUNK)
    rows7 = read_rows(base / "s7")
    assert len(rows7) == TOTAL and (rows7["row"].to_numpy() == np.arange(TOTAL)).all()
    return {"s7": base / "s7", "s8": base / "s8", "rows7": rows7, "rows8": read_rows(base / "s8")}


def quiet_console(tmp_path):
    """A wide console writing to ``report.txt`` in ``tmp_path``, for ``sweep_report``."""
    from rich.console import Console

    return Console(file=open(tmp_path / "report.txt", "w"), width=250)  # noqa: SIM115
