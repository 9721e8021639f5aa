"""Targets of a fit: Table 1 of the paper or a TOML file of a user's own measured transition.

The residual of target ``i`` is normalised by ``scale_i`` (defaults to ``|target_i|``; for a zero target, one
sample time (0.01 s) for a time and 1 otherwise).  A targets file::

    # metric key = value, per controller (see modeshift.metrics.METRIC_KEYS)
    [paper-mpc]
    lock_time_s = 0.91
    clutch_friction_work_J = 7.47

    [scale]            # optional: normalisation per metric key
    lock_time_s = 0.05
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..metrics import METRIC_KEYS
from ..metrics.tables import check_metric_key, check_metric_table
from ..paper import TABLE1
from ..scenario import ScenarioError

__all__ = ["TABLE1_TARGET_KEYS", "Target", "load_targets"]

TABLE1_TARGET_KEYS = (
    "transition_duration_s",
    "slip_start_s",
    "slip_duration_s",
    "max_abs_jerk_m_s3",
    "accel_min_m_s2",
    "accel_max_m_s2",
    "clutch_friction_work_J",
)
"""Table 1's entries used as targets: its five rows (the acceleration range as
min and max, the slipping interval as start and duration).  ``lock_time_s`` is
left out: the transition starts at t = 0, so it equals the transition duration
and would count twice."""


@dataclass(frozen=True)
class Target:
    """One target: a metric of one controller, its value and its normalisation."""

    controller: str
    metric: str
    value: float
    scale: float



def _default_scale(metric: str, value: float) -> float:
    if value != 0:
        return abs(value)
    return 0.01 if metric.endswith("_s") else 1.0


def load_targets(
    source: str | Path, controllers: Sequence[str] | None = None, ignore: Iterable[str] = ()
) -> list[Target]:
    """Targets from ``"table1"`` or a TOML file (see the module docstring).

    Parameters
    ----------
    source : str or Path
        ``"table1"`` or the path of a targets file.
    controllers : sequence of str, optional
        Keep only the targets of these controllers.
    ignore : iterable of str
        Targets to leave out, as ``controller.metric`` (e.g. ``baseline.accel_max_m_s2``).

    Raises
    ------
    ScenarioError
        Bad file, unknown controller or metric, non-numeric value (one line).
    """
    from ..control import STRATEGIES

    if str(source) == "table1":
        data: dict[str, Any] = {c: {k: v for k, v in m.items() if k in TABLE1_TARGET_KEYS} for c, m in TABLE1.items()}
        scales: dict[str, Any] = {}
        origin = "table1"
    else:
        p = Path(source)
        if not p.exists():
            raise ScenarioError(f"--targets: got {str(source)!r}; allowed: table1 or an existing TOML file")
        from ..fileio import MAX_TEXT_INPUT_BYTES, read_input_bytes

        blob = read_input_bytes(p, "--targets", max_bytes=MAX_TEXT_INPUT_BYTES, what="table1 or a TOML file")
        try:
            data = tomllib.loads(blob.decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise ScenarioError(f"--targets {p}: not UTF-8 text (byte {blob[exc.start]:#04x} at offset {exc.start})"
                                ) from None
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"--targets {p}: not valid TOML: {str(exc).splitlines()[0]}") from None
        scales = data.pop("scale", {})
        origin = str(p)
        if not isinstance(scales, dict):
            raise ScenarioError(f"--targets {origin}: scale: must be a table of metric = positive number")
    for k, v in scales.items():
        check_metric_key(k, f"--targets {origin}: scale")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 or not math.isfinite(v):
            raise ScenarioError(f"--targets {origin}: scale.{k}: got {v!r}; allowed: a positive number")
    ign = set(ignore)
    for s in ign:
        c, _, m = s.partition(".")
        if c not in data or m not in METRIC_KEYS:
            raise ScenarioError(
                f"--ignore {s!r}: allowed: controller.metric with a controller of the targets "
                f"({', '.join(data)}) and a metric key"
            )
    if controllers:
        for c in controllers:
            if c not in data:
                raise ScenarioError(f"--controller {c!r}: the targets have none for it; allowed: {', '.join(data)}")
    out: list[Target] = []
    for c, metrics in data.items():
        if c not in STRATEGIES:
            raise ScenarioError(
                f"--targets {origin}: {c!r}: unknown controller; allowed: {', '.join(STRATEGIES)}, scale"
            )
        check_metric_table(metrics, f"--targets {origin}: {c}")
        if controllers and c not in controllers:
            continue
        for k, v in metrics.items():
            check_metric_key(k, f"--targets {origin}: {c}")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"--targets {origin}: {c}.{k}: got {v!r}; allowed: a finite number")
            if f"{c}.{k}" in ign:
                continue
            out.append(Target(c, k, float(v), float(scales.get(k, _default_scale(k, float(v))))))
    if not out:
        raise ScenarioError(f"--targets {origin}: no targets left")
    return out
