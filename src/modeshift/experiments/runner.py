"""Run experiments: every variant of a study as ONE batch per controller.

The runner stacks an experiment's variants with
:meth:`~modeshift.scenario.ScenarioBatch.from_scenarios` and steps them together
through :func:`modeshift.simulate_batch` (the package's single engine), then
flattens the metrics into rows: one per (controller, variant), holding the
controller, the varied values under their ``--set`` names, the run status, every
key of :data:`~modeshift.metrics.METRIC_KEYS` and, where the experiment gives a
reference number, ``paper_<metric>`` beside ours.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..fileio import write_text
from ..metrics import METRIC_KEYS
from ..scenario import ScenarioBatch, ScenarioError
from ..simulate import BatchResult, simulate_batch
from .spec import Experiment

__all__ = ["ExperimentResult", "run_experiment", "run_experiments", "write_csv", "row_columns"]


@dataclass
class ExperimentResult:
    """Results of one experiment.

    Attributes
    ----------
    experiment : Experiment
    runs : dict of str to BatchResult
        Controller name -> the batch of all variants (column ``j`` is variant ``j``).
    rows : list of dict
        One row per (controller, variant), see the module docstring.
    """

    experiment: Experiment
    runs: dict[str, BatchResult]
    rows: list[dict[str, Any]]


def _clean(x: float) -> float | None:
    x = float(x)
    return None if math.isnan(x) else x


def run_experiment(exp: Experiment) -> ExperimentResult:
    """Run all variants of ``exp`` for each of its controllers.

    Parameters
    ----------
    exp : Experiment

    Returns
    -------
    ExperimentResult
        A run that fails numerically or never locks keeps its row, with
        ``status`` saying so and undefined metrics as ``None``.

    Raises
    ------
    ScenarioError
        If the variants cannot share one batch.
    """
    try:
        batch = ScenarioBatch.from_scenarios(exp.variants)
    except ValueError as exc:
        raise ScenarioError(f"experiment {exp.source}: {exc}") from None
    runs: dict[str, BatchResult] = {}
    rows: list[dict[str, Any]] = []
    for c in exp.controllers:
        br = simulate_batch(batch, c)
        runs[c] = br
        ref = exp.paper.get(c, {})
        for j in range(exp.n_variants):
            row: dict[str, Any] = {"controller": c}
            for k, vals in exp.vary.items():
                row[k] = vals[j]
            row["label"] = exp.labels[j]
            row["status"] = br.status[j]
            for k in METRIC_KEYS:
                row[k] = _clean(br.metrics[k][j])
            for k, vals in ref.items():
                row[f"paper_{k}"] = vals[j]
            rows.append(row)
    return ExperimentResult(exp, runs, rows)


def run_experiments(exps: Iterable[Experiment]) -> dict[str, ExperimentResult]:
    """Run several experiments.

    Parameters
    ----------
    exps : iterable of Experiment

    Returns
    -------
    dict of str to ExperimentResult
        Keyed by experiment name, in the given order (names must be unique).
    """
    out: dict[str, ExperimentResult] = {}
    for e in exps:
        if e.name in out:
            raise ScenarioError(f"experiment {e.source}: name {e.name!r} is used twice")
        out[e.name] = run_experiment(e)
    return out


def row_columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Column order of a set of rows (first appearance order).

    Parameters
    ----------
    rows : sequence of dict

    Returns
    -------
    list of str
    """
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    return cols


def write_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Write rows as CSV (``None`` as an empty cell).

    Parameters
    ----------
    rows : sequence of dict
    path : Path
        The CSV file to write.
    """
    cols = row_columns(rows)
    fh = io.StringIO(newline="")
    w = csv.DictWriter(fh, fieldnames=cols)
    w.writeheader()
    for r in rows:
        w.writerow(
            {k: ("" if r.get(k) is None else (f"{r[k]:.10g}" if isinstance(r[k], float) else r[k])) for k in cols}
        )
    write_text(path, fh.getvalue())
