"""Record ``modeshift run --format json`` of the constrained MPCs on the scenarios with active bounds.

Usage::

    PYTHONPATH=SRC python tests/golden/record_daqp_runs.py OUT.json [--set controller.qp_solver=daqp]

SRC is the checkout to record from; the options after OUT are passed to every run (a checkout whose only solver
is DAQP needs none).  ``tests/test_daqp_golden.py`` reads the file.
"""

import json
import sys

from typer.testing import CliRunner

from modeshift.cli import app

CASES = [(s, c) for s in ("realistic", "realistic-compliant") for c in ("constrained-mpc", "offset-free-mpc")]


def main() -> None:
    out, extra = sys.argv[1], sys.argv[2:]
    runner, rows = CliRunner(), {}
    for scenario, controller in CASES:
        res = runner.invoke(app, ["run", "--scenario", scenario, "--controller", controller, "--format", "json",
                                  *extra])
        if res.exit_code != 0:
            sys.exit(f"{scenario}/{controller}: {res.output.strip()}")
        rows[f"{scenario}/{controller}"] = json.loads(res.stdout)
    with open(out, "w", encoding="utf-8") as fh:
        json.dump(rows, fh, indent=1)
        fh.write("\n")


if __name__ == "__main__":
    main()
