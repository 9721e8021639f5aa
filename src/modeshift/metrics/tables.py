"""The checks of a table a user writes by metric key (calibration targets, an experiment's values of the paper).

Each refusal is one line naming where the table stands and what is allowed.
"""

from __future__ import annotations

from typing import Any

from ..errors import ScenarioError
from .transition import METRIC_KEYS

__all__ = ["check_metric_key", "check_metric_table"]


def check_metric_table(table: Any, where: str) -> None:
    """Refuse anything but a table (a TOML table of metric = value).

    Parameters
    ----------
    table : object
        What the file holds there.
    where : str
        Where it stands, for the message (``--targets FILE: paper-mpc``).

    Examples
    --------
    >>> check_metric_table({"lock_time_s": 0.9}, "here")
    >>> check_metric_table(3, "here")
    Traceback (most recent call last):
    ...
    modeshift.errors.ScenarioError: here: must be a table of metric = value
    """
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: must be a table of metric = value")


def check_metric_key(key: str, where: str) -> None:
    """Refuse a key that is not one of :data:`~modeshift.metrics.METRIC_KEYS`.

    Parameters
    ----------
    key : str
        The key of the table.
    where : str
        Where the table stands, for the message (``--targets FILE: paper-mpc``).
    """
    if key not in METRIC_KEYS:
        raise ScenarioError(f"{where}.{key}: unknown metric; allowed: {', '.join(METRIC_KEYS)}")
