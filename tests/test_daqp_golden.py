"""With ``controller.qp_solver = "daqp"`` the constrained MPCs give, bit for bit, every metric recorded from the
earlier engine, whose compiled loop called DAQP's C through DAQP's workspace
(``tests/golden/constrained_daqp_runs.json``, recorded by ``tests/golden/record_daqp_runs.py``).  The default
solver, OSQP (the shipped controller's), moves these metrics by up to 2.4e-7 relative (its tolerance is 1e-7):
``tests/test_golden.py`` holds its numbers."""

import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from modeshift.cli import app

GOLDEN = json.loads((Path(__file__).resolve().parent / "golden" / "constrained_daqp_runs.json").read_text())


def _same(new, old) -> bool:
    if isinstance(old, float):
        return isinstance(new, float) and (new == old or (math.isnan(new) and math.isnan(old)))
    return new == old


@pytest.mark.parametrize("case", sorted(GOLDEN))
def test_daqp_gives_the_recorded_metrics_bit_for_bit(case):
    scenario, controller = case.split("/")
    res = CliRunner().invoke(app, ["run", "--scenario", scenario, "--controller", controller, "--format", "json",
                                   "--set", "controller.qp_solver=daqp"])
    assert res.exit_code == 0, res.output
    new, old = json.loads(res.stdout), GOLDEN[case]
    assert set(old) <= set(new)
    assert old["status"] == "ok"
    differ = {k: (new[k], v) for k, v in old.items() if not _same(new[k], v)}
    assert not differ, differ


def test_the_default_solver_is_within_its_tolerance_of_the_recorded_metrics():
    """OSQP's solutions agree with DAQP's to its tolerance, not bit for bit: the metrics move, but little."""
    res = CliRunner().invoke(app, ["run", "--scenario", "realistic", "--controller", "constrained-mpc",
                                   "--format", "json"])
    assert res.exit_code == 0, res.output
    new, old = json.loads(res.stdout), GOLDEN["realistic/constrained-mpc"]
    floats = [k for k, v in old.items() if isinstance(v, float) and math.isfinite(v) and v != 0.0]
    rel = max(abs(new[k] - old[k]) / abs(old[k]) for k in floats)
    assert rel < 1e-6, rel
