"""The plant's numbers bit for bit: trajectories recorded by ``tests/golden/record_plant.py``.

Every column of ``modeshift.simulate``'s trajectory, every metric and the status of every built-in strategy
on ``paper-2014``, ``realistic`` and ``realistic-compliant`` (and variants through the plant's other
branches), an open-loop ``Plant.reset`` / ``Plant.step`` run of each scenario and a whole drive cycle must
equal the recorded ones exactly (NaN where NaN).
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

import modeshift
from modeshift.cycle import run_cycle

GOLDEN = Path(__file__).resolve().parent / "golden"
_spec = importlib.util.spec_from_file_location("record_plant", GOLDEN / "record_plant.py")
rec = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rec)
DATA = json.loads((GOLDEN / "plant_trajectories.json").read_text())


def _mismatches(new: dict[str, str], old: dict[str, str]) -> list[str]:
    out = []
    if set(new) != set(old):
        out.append(f"columns {sorted(set(new) ^ set(old))} differ")
    for c in sorted(set(new) & set(old)):
        a, b = rec.decode(new[c]), rec.decode(old[c])
        if a.shape != b.shape:
            out.append(f"{c}: {a.shape} vs {b.shape}")
        elif not np.array_equal(a, b, equal_nan=True):
            with np.errstate(invalid="ignore", divide="ignore"):
                rel = np.nanmax(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))
            out.append(f"{c}: first differs at {int(np.flatnonzero(~((a == b) | (np.isnan(a) & np.isnan(b))))[0])}, "
                       f"largest relative difference {rel:.3g}")
    return out


@pytest.mark.parametrize("key", sorted(DATA["transitions"]))
def test_transition_is_bit_identical(key):
    g = DATA["transitions"][key]
    new = rec.transition(g["scenario"], g["overrides"], g["controller"])
    assert new["status"] == g["status"]
    diffs = _mismatches(new["trajectory"], g["trajectory"]) + _mismatches(new["metrics"], g["metrics"])
    assert not diffs, "\n".join(diffs[:20])


@pytest.mark.parametrize("key", sorted(DATA["open_loop"]))
def test_open_loop_plant_is_bit_identical(key):
    g = DATA["open_loop"][key]
    diffs = _mismatches(rec.open_loop(g["scenario"], g["overrides"]), g["columns"])
    assert not diffs, "\n".join(diffs[:20])


def test_drive_cycle_is_bit_identical():
    g = DATA["cycles"]["cycle-car/synthetic/paper-mpc"]
    r = run_cycle(modeshift.load_scenario("cycle-car"), "synthetic", "paper-mpc", record=True, energies=True)
    assert r.status == g["status"]
    summary = {k: rec.encode(np.atleast_1d(float(r.summary[k]))) for k in g["summary"]}
    diffs = _mismatches(rec.frame(r.trajectory), g["trajectory"]) + _mismatches(summary, g["summary"])
    assert not diffs, "\n".join(diffs[:20])
