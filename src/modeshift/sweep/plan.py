"""The rows of a sweep: its parsed spec, the grid crossed with the Monte Carlo draws, and its hash.

Rows: every grid point crossed with every draw, row ``r = g n + d`` for grid
point ``g`` (the first grid name varies slowest) and draw ``d``; every grid
point sees the same ``n`` draws (common random numbers).  The draws are made up
front from ``numpy.random.default_rng(seed)``, name after name in file order, so
a row does not depend on the chunk size or on which worker runs it.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from ..scenario import Scenario, load_scenario
from .digests import trace_digest
from .draws import Draw

__all__ = ["GridAxis", "SweepSpec"]


@dataclass(frozen=True)
class GridAxis:
    """One grid dimension: a ``--set`` name and its values."""

    name: str
    values: tuple[float, ...]


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep file (see :mod:`modeshift.sweep.spec`).

    Use :func:`~modeshift.sweep.spec.load_spec` or :func:`~modeshift.sweep.spec.parse_spec`.
    """

    scenario: str
    """Base scenario: shipped name or resolved path."""
    controller: str
    fixed: dict[str, Any]
    """``[set]``: fixed overrides of the base scenario."""
    grid: tuple[GridAxis, ...]
    draws: tuple[Draw, ...]
    n_draws: int
    """Monte Carlo draws per grid point (1 without ``[monte_carlo]``)."""
    seed: int | None
    description: str = ""
    text: str = field(default="", compare=False)
    """The file's text (kept in the manifest)."""
    cycle: str | None = None
    """A drive cycle (built-in name or resolved CSV path): each row is a whole cycle run, not one transition."""
    files: dict[str, str] = field(default_factory=dict)
    """SHA-256 of the content of every file the sweep names (scenario chain, cycle CSV), by path."""
    trace: Any = field(default=None, compare=False, repr=False)
    """The drive cycle's trace as read when the spec was loaded (a cycle sweep runs this one)."""

    @property
    def varied(self) -> list[str]:
        """Varied names: grid names, then Monte Carlo names."""
        return [a.name for a in self.grid] + [d.name for d in self.draws]

    @property
    def grid_shape(self) -> tuple[int, ...]:
        """Number of values of each grid name."""
        return tuple(len(a.values) for a in self.grid)

    @property
    def size(self) -> int:
        """Number of transitions (rows)."""
        return math.prod(self.grid_shape) * self.n_draws

    @cached_property
    def base(self) -> Scenario:
        """The base scenario with the ``[set]`` overrides."""
        return load_scenario(self.scenario, self.fixed)

    @cached_property
    def _mc(self) -> dict[str, np.ndarray]:
        rng = np.random.default_rng(self.seed)
        return {d.name: d.sample(rng, self.n_draws) for d in self.draws}

    def to_dict(self) -> dict[str, Any]:
        """Normalised content (JSON-able): what the spec hash covers (``cycle`` only in a cycle sweep)."""
        out = {
            "scenario": self.scenario,
            "controller": self.controller,
            "set": dict(self.fixed),
            "grid": {a.name: list(a.values) for a in self.grid},
            "monte_carlo": None if not self.draws else {
                "n": self.n_draws, "seed": self.seed, **{d.name: {d.dist: list(d.params)} for d in self.draws}
            },
        }
        if self.cycle is not None:
            out["cycle"] = self.cycle
            if self.trace is not None:
                out["cycle_trace_sha256"] = trace_digest(self.trace)
        if self.files:
            out["files"] = dict(sorted(self.files.items()))
        return out

    def spec_hash(self) -> str:
        """SHA-256 of the normalised spec (with the content digests of its files) and of every value of the base."""
        payload = {"spec": self.to_dict(), "base": self.base.to_flat()}
        blob = json.dumps(payload, sort_keys=True, default=repr).encode()
        return hashlib.sha256(blob).hexdigest()

    def columns(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """Varied values of rows ``start..stop-1``: name -> array of shape ``(stop - start,)``.

        Parameters
        ----------
        start, stop : int
            Row range (``stop`` excluded).
        """
        if not (0 <= start <= stop <= self.size):
            raise ValueError(f"rows {start}..{stop} outside 0..{self.size}")
        rows = np.arange(start, stop, dtype=np.int64)
        g, d = np.divmod(rows, self.n_draws)
        out: dict[str, np.ndarray] = {}
        if self.grid:
            idx = np.unravel_index(g, self.grid_shape)
            for axis, ix in zip(self.grid, idx, strict=True):
                out[axis.name] = np.asarray(axis.values, dtype=float)[ix]
        for name, values in self._mc.items():
            out[name] = values[d]
        return out

    def draw_index(self, start: int, stop: int) -> np.ndarray:
        """Monte Carlo draw index of rows ``start..stop-1``.

        Parameters
        ----------
        start, stop : int
            Row range (``stop`` excluded).
        """
        return np.arange(start, stop, dtype=np.int64) % self.n_draws

