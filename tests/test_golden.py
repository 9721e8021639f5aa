"""The same numbers as before the compiled closed loop: golden outputs recorded from the earlier engine.

``tests/golden/record_cli.sh`` recorded, with the engine that stepped the strategies in Python,
``modeshift compare --format json`` on ``paper-2014`` and on ``realistic`` (strategies side by side and
the adaptiveness sweeps), and ``modeshift reproduce``'s ``results.json``.  Every number must agree to 1e-12
relative (1e-12 absolute for values that are zero); strings and statuses exactly.  (Measured: the largest
departure is 6e-14 relative, a cabin VDV on ``realistic``; most numbers are bit for bit.)  (The sweep rows are
checked in ``test_sweep_golden.py``.)
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from modeshift.cli import app

GOLDEN = Path(__file__).resolve().parent / "golden"
RTOL, ATOL = 1e-12, 1e-12
ADDED_KEYS = {"cabin_jerk_max_m_s3"}
"""Metrics added after the recording: present in the new output only (every recorded key must still agree)."""


def _differences(new, old, path="", out=None):
    out = [] if out is None else out
    if isinstance(old, dict):
        if not isinstance(new, dict) or set(new) - (ADDED_KEYS - set(old)) != set(old):
            out.append(f"{path}: keys {sorted(new) if isinstance(new, dict) else new!r} vs {sorted(old)}")
        else:
            for k in old:
                _differences(new[k], old[k], f"{path}/{k}", out)
    elif isinstance(old, list):
        if not isinstance(new, list) or len(new) != len(old):
            out.append(f"{path}: {len(new) if isinstance(new, list) else new!r} items vs {len(old)}")
        else:
            for i, (a, b) in enumerate(zip(new, old, strict=True)):
                _differences(a, b, f"{path}[{i}]", out)
    elif isinstance(old, float) and isinstance(new, (int, float)) and not isinstance(new, bool):
        if not (math.isclose(new, old, rel_tol=RTOL, abs_tol=ATOL) or (math.isnan(new) and math.isnan(old))):
            out.append(f"{path}: {new!r} vs {old!r}")
    elif new != old:
        out.append(f"{path}: {new!r} vs {old!r}")
    return out


def _json_of(*args: str):
    r = CliRunner().invoke(app, list(args))
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


@pytest.mark.parametrize("args, golden", [
    (("compare", "--format", "json"), "compare_paper.json"),
    (("compare", "--scenario", "realistic", "--format", "json"), "compare_realistic.json"),
])
def test_compare_agrees_with_the_recorded_outputs(args, golden):
    diffs = _differences(_json_of(*args), json.loads((GOLDEN / golden).read_text()))
    assert not diffs, "\n".join(diffs[:20])


def test_reproduce_results_agree_with_the_recorded_outputs(reproduced):
    new = json.loads((reproduced[0] / "results.json").read_text())
    diffs = _differences(new, json.loads((GOLDEN / "reproduce_results.json").read_text()))
    assert not diffs, "\n".join(diffs[:20])


def test_the_comparison_would_see_a_changed_number():
    """The check is not vacuous: one metric moved by 2e-12 relative is reported."""
    old = json.loads((GOLDEN / "compare_paper.json").read_text())
    new = json.loads(json.dumps(old))
    new[0]["ours"] *= 1 + 2e-12
    assert len(_differences(new, old)) == 1
