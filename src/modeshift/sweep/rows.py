"""The rows of a sweep: one chunk of transitions as one batched simulation, returned as an Arrow table.

Each chunk is one batched closed-loop run (:func:`ScenarioBatch.broadcast` then
:func:`modeshift.simulate.simulate_metrics`, the metrics-only path of
:func:`~modeshift.simulate.simulate_batch`, bit-identical metrics), or, for a cycle sweep, one whole drive
cycle per row (:func:`modeshift.cycle.run_cycle_batch`).  An exception is confined to the rows that raise it
(the chunk is halved until the failing rows stand alone).

Rows of the output (one per transition): ``row``, the varied values (columns
named by their ``--set`` names), ``seed`` and ``draw`` (Monte Carlo seed and
draw index; null without Monte Carlo), every metric of
:data:`~modeshift.metrics.METRIC_KEYS` (NaN where undefined), and ``status``:
``ok``, ``no_lockup``, ``failed: <reason>`` (numerical failure) or
``invalid: <field>: got ...; allowed: ...`` (a drawn value outside the field's
range; the row is kept, its metrics are NaN).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..errors import InputError
from ..metrics import METRIC_KEYS
from ..scenario import Scenario

__all__ = ["compute_chunk", "cycle_metric_keys", "row_columns"]

Metrics = tuple[dict[str, np.ndarray], list[str]]


def _confined(run: Callable[[dict[str, np.ndarray]], Metrics], columns: dict[str, np.ndarray],
              keys: Sequence[str]) -> Metrics:
    """``run(columns)``, an exception confined to the rows that raise it (halving the rows until they stand
    alone; a lone row's exception becomes its status)."""
    n = len(next(iter(columns.values())))
    try:
        return run(columns)
    except Exception as exc:  # noqa: BLE001 - recorded per row, the sweep goes on
        if n == 1:
            if isinstance(exc, InputError):  # values a controller cannot be designed for: an invalid row
                reason = f"invalid: {exc}"
            else:
                reason = f"failed: {type(exc).__name__}: {exc}".replace("\n", " ")
            return {k: np.full(1, np.nan) for k in keys}, [reason]
        h = n // 2
        m1, s1 = _confined(run, {k: v[:h] for k, v in columns.items()}, keys)
        m2, s2 = _confined(run, {k: v[h:] for k, v in columns.items()}, keys)
        return {k: np.concatenate([m1[k], m2[k]]) for k in keys}, s1 + s2


def _mark_invalid(metrics: dict[str, np.ndarray], status: list[str], errors: Sequence[str | None]) -> Metrics:
    """Rows whose drawn values were refused: status ``invalid: ...`` and NaN metrics."""
    status = [f"invalid: {e}" if e is not None else s for e, s in zip(errors, status, strict=True)]
    bad = np.array([e is not None for e in errors])
    if bad.any():
        for m in metrics.values():
            m[bad] = np.nan
    return metrics, status


def _simulate_rows(base: Scenario, controller: str, columns: dict[str, np.ndarray]) -> Metrics:
    """Metrics and statuses of the rows; an exception is confined to the rows that raise it."""
    from ..scenario import ScenarioBatch
    from ..simulate import simulate_metrics

    def run(cols: dict[str, np.ndarray]) -> Metrics:
        batch, errors = ScenarioBatch.broadcast(base, cols)
        res = simulate_metrics(batch, controller)
        metrics = {k: np.asarray(res.metrics[k], dtype=float).copy() for k in METRIC_KEYS}
        return _mark_invalid(metrics, list(res.status), errors)

    return _confined(run, columns, METRIC_KEYS)


def cycle_metric_keys() -> tuple[str, ...]:
    """The metric columns of a cycle sweep's rows (:data:`~modeshift.cycle.CYCLE_METRIC_KEYS` but ``status``)."""
    from ..cycle import CYCLE_METRIC_KEYS

    return tuple(k for k in CYCLE_METRIC_KEYS if k != "status")


def _simulate_cycle_rows(base: Scenario, controller: str, columns: dict[str, np.ndarray], cycle: Any) -> Metrics:
    """A cycle sweep's rows: one whole drive cycle per row; an exception is confined to the rows that raise it."""
    from ..cycle import load_trace, run_cycle_batch
    from ..scenario import ScenarioBatch

    keys = cycle_metric_keys()

    def run(cols: dict[str, np.ndarray]) -> Metrics:
        n = len(next(iter(cols.values())))
        batch, errors = ScenarioBatch.broadcast(base, cols)
        trace = load_trace(cycle) if isinstance(cycle, str) else cycle
        res = run_cycle_batch(batch, trace, controller, parallel=False)
        sums = [res.summary(j) for j in range(n)]
        metrics = {k: np.array([float(s[k]) for s in sums]) for k in keys}
        return _mark_invalid(metrics, [s["status"] for s in sums], errors)

    return _confined(run, columns, keys)


def row_columns(varied: Sequence[str], cycle: bool) -> list[str]:
    """The columns of a sweep's rows, in order.

    Parameters
    ----------
    varied : sequence of str
        The varied values' ``--set`` names.
    cycle : bool
        A cycle sweep (cycle metrics instead of :data:`~modeshift.metrics.METRIC_KEYS`).
    """
    keys = cycle_metric_keys() if cycle else METRIC_KEYS
    return ["row", *varied, "seed", "draw", *keys, "status"]


def compute_chunk(base: Scenario, controller: str, start: int, columns: dict[str, np.ndarray],
                  seed: int | None, draw: np.ndarray | None, cycle: Any = None) -> Any:
    """Simulate one chunk and return its rows as a :class:`pyarrow.Table`.

    Parameters
    ----------
    base : Scenario
        Base scenario (with the sweep's ``[set]`` values).
    controller : str
    start : int
        Index of the chunk's first row.
    columns : dict of str to ndarray
        Varied values of the chunk's rows, by ``--set`` name.
    seed : int or None
        Monte Carlo seed (recorded in every row).
    draw : ndarray or None
        Monte Carlo draw index per row.
    cycle : str or modeshift.cycle.Trace, optional
        A drive cycle (a name, a CSV path, or a trace already read): each row is a whole cycle run (columns
        :data:`~modeshift.cycle.CYCLE_METRIC_KEYS`).

    Returns
    -------
    pyarrow.Table
        The columns of :func:`row_columns`, as listed in the module docstring.
    """
    import pyarrow as pa

    n = len(next(iter(columns.values())))
    if cycle is not None:
        metrics, status = _simulate_cycle_rows(base, controller, columns, cycle)
        keys: tuple[str, ...] = cycle_metric_keys()
    else:
        metrics, status = _simulate_rows(base, controller, columns)
        keys = METRIC_KEYS
    data: dict[str, Any] = {"row": pa.array(np.arange(start, start + n, dtype=np.int64))}
    for k, v in columns.items():
        data[k] = pa.array(np.asarray(v, dtype=float))
    data["seed"] = pa.array([seed] * n if seed is not None else [None] * n, type=pa.int64())
    data["draw"] = pa.array(draw if draw is not None else [None] * n, type=pa.int64())
    for k in keys:
        data[k] = pa.array(metrics[k], type=pa.float64())
    data["status"] = pa.array(status, type=pa.string())
    return pa.table(data)
