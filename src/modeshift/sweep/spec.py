"""Sweep files: a base scenario, a controller and the values that vary.

A sweep file is TOML::

    scenario = "paper-2014"          # shipped name or TOML path (relative to this file)
    controller = "paper-mpc"
    [set]                            # optional fixed overrides, any --set name
    "sim.duration_s" = 1.5
    [grid]                           # full factorial: lists or linspace
    "controller.r_w2" = [1, 4, 10]
    "supervisor.epsilon_rad_s" = { linspace = [5, 25, 5] }   # start, stop, count
    [monte_carlo]
    n = 1000
    seed = 7
    "vehicle.mass_kg" = { normal = [2300, 100] }            # mean, standard deviation
    "road.grade_deg" = { uniform = [-3, 3] }                # low, high
    "road.f_r" = { truncnormal = [0.02, 0.005, 0.01, 0.03] } # mean, sd, low, high

With ``cycle = "udds"`` (a built-in cycle or a CSV file, relative to the sweep file) each row is a whole drive
cycle (:mod:`modeshift.cycle`) instead of one transition, and its columns are the cycle's results
(:data:`~modeshift.cycle.CYCLE_METRIC_KEYS`).

The spec hash covers the content of every file the sweep names, not only its path: each scenario file of
the ``extends`` chain and the cycle's CSV file (their SHA-256 in ``files``), and the drive cycle's trace
itself (``cycle_trace_sha256``, of its time and speed samples, built-in cycles too).  A resumed sweep whose
files changed is refused with one line naming the file, and a run uses the trace read when it started.

Rows: every grid point crossed with every draw (:mod:`.plan`, which holds the parsed :class:`SweepSpec`);
the draws and their distributions: :mod:`.draws` (both re-exported here).

Every varied name is a ``--set`` name.  Structural values (horizons, sample
time, duration, choices, switches) cannot vary inside one batched run: the sweep
rejects them as varied values; put them in ``[set]`` and run one sweep per
value.  A grid value outside a field's range is an error of the file; a *drawn*
value outside it is a row recorded as ``invalid: ...``.

Limits, checked before anything is allocated (one line naming the field, exit
code 2 on the command line):

* at most :data:`DEFAULT_MAX_ROWS` (5,000,000) transitions unless ``max_rows``
  (``--max-rows N``) allows more, up to :data:`HARD_MAX_ROWS`; the Monte Carlo
  draws are held in memory up front (8 bytes per draw and name) and are refused
  if they would take more than half of this machine's memory;
* a sweep file of at most :data:`MAX_SPEC_BYTES` (1 MiB), UTF-8 TOML;
* ``seed`` an integer ``0 <= seed <= 2**63 - 1`` (it is stored in every row as
  a 64-bit integer); ``n`` an integer ``>= 1``; numbers finite (an integer too
  large for a float is refused, not rounded).

``truncnormal`` draws are exact in the far tail too (:func:`truncnormal_from_uniform`).
"""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ..scenario import ScenarioError, field_specs
from .digests import file_digest, scenario_files
from .draws import DISTRIBUTIONS, Draw, truncnormal_from_uniform
from .plan import GridAxis, SweepSpec

__all__ = ["GridAxis", "Draw", "SweepSpec", "load_spec", "parse_spec", "DISTRIBUTIONS", "DEFAULT_MAX_ROWS",
           "HARD_MAX_ROWS", "MAX_SEED", "MAX_SPEC_BYTES", "check_max_rows", "truncnormal_from_uniform"]

_TOP_KEYS = ("scenario", "controller", "description", "set", "grid", "monte_carlo", "cycle")

DEFAULT_MAX_ROWS = 5_000_000
"""Transitions a sweep may have unless ``max_rows`` (``--max-rows``) says otherwise.

Why 5 million: ``sweep-report`` holds every row in memory (measured: 330 MB at
its peak for 200,000 rows, about 0.75 kB a row, so about 4 GB at 5 million),
the draws are made up front, and 5 million transitions of ``paper-mpc`` take
about 3 minutes in one process (30,000 a second measured; the constrained MPCs
are two orders of magnitude slower): a larger sweep is a deliberate choice, so
it is asked for.
"""

HARD_MAX_ROWS = 1_000_000_000
"""Largest ``max_rows`` accepted: the most rows that chunks of at most
:data:`~modeshift.sweep.runner.MAX_CHUNK` rows in at most
:data:`~modeshift.sweep.runner.MAX_CHUNKS` chunks hold."""

MAX_SEED = 2**63 - 1
"""Largest Monte Carlo seed (stored in every row as a 64-bit integer)."""

MAX_SPEC_BYTES = 1 << 20
"""Largest sweep file read (1 MiB)."""


def _err(where: str, msg: str) -> ScenarioError:
    return ScenarioError(f"{where}: {msg}")


def _num(v: Any) -> bool:
    """A finite number (an integer too large for a float is not)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _short(v: Any, limit: int = 60) -> str:
    r = repr(v)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def _check_name(name: str, section: str) -> None:
    specs = field_specs()
    if name not in specs:
        sec = name.split(".", 1)[0]
        near = [k for k in specs if k.startswith(sec + ".")]
        hint = ", ".join(near) if near else "a --set name section.key"
        raise _err(f"{section}.{name}", f"unknown value; allowed: {hint}")
    fs = specs[name]
    if fs.structural or fs.choices is not None or fs.boolean:
        raise _err(f"{section}.{name}", "structural value, cannot vary inside a batched sweep; "
                   "allowed: numeric values (give it in [set] and run one sweep per value)")


def _parse_grid(name: str, raw: Any, max_rows: int) -> GridAxis:
    where = f"grid.{name}"
    _check_name(name, "grid")
    fs = field_specs()[name]
    if isinstance(raw, list):
        if not raw or not all(_num(v) for v in raw):
            raise _err(where, f"got {_short(raw)}; allowed: a non-empty list of finite numbers "
                       "or {linspace = [start, stop, count]}")
        values = [float(v) for v in raw]
    elif isinstance(raw, dict) and list(raw) == ["linspace"]:
        ls = raw["linspace"]
        if not (isinstance(ls, list) and len(ls) == 3 and _num(ls[0]) and _num(ls[1]) and _int(ls[2])
                and ls[2] >= 1):
            raise _err(where, f"linspace: got {_short(ls)}; allowed: [start, stop, count] with start and stop "
                       "finite numbers and count an integer >= 1")
        if ls[2] > max_rows:  # before numpy allocates the values
            raise _err(where, f"linspace: got count {ls[2]}; allowed: at most {max_rows} (the sweep's limit of "
                       "transitions; --max-rows N allows more)")
        values = np.linspace(float(ls[0]), float(ls[1]), ls[2]).tolist()
    else:
        raise _err(where, f"got {_short(raw)}; allowed: a list of numbers or {{linspace = [start, stop, count]}}")
    if len(set(values)) != len(values):
        raise _err(where, f"got {_short(values)}; allowed: distinct values")
    for v in values:
        try:
            fs.check(v)
        except ScenarioError as exc:
            raise _err("grid", str(exc)) from None
    return GridAxis(name, tuple(values))


def _parse_draw(name: str, raw: Any) -> Draw:
    where = f"monte_carlo.{name}"
    _check_name(name, "monte_carlo")
    forms = "; ".join(f"{{{k} = [{', '.join(v)}]}}" for k, v in DISTRIBUTIONS.items())
    if not (isinstance(raw, dict) and len(raw) == 1 and next(iter(raw)) in DISTRIBUTIONS):
        raise _err(where, f"got {_short(raw)}; allowed: {forms}")
    dist, params = next(iter(raw.items()))
    names = DISTRIBUTIONS[dist]
    if not (isinstance(params, list) and len(params) == len(names) and all(_num(p) for p in params)):
        raise _err(where, f"{dist}: got {_short(params)}; allowed: [{', '.join(names)}] (finite numbers)")
    p = tuple(float(x) for x in params)
    if dist == "uniform" and not p[0] < p[1]:
        raise _err(where, f"uniform: got low {p[0]:g}, high {p[1]:g}; allowed: low < high")
    if dist == "uniform" and not math.isfinite(p[1] - p[0]):
        raise _err(where, f"uniform: got low {p[0]:g}, high {p[1]:g}; allowed: high - low a finite number")
    if dist == "normal" and not p[1] >= 0:
        raise _err(where, f"normal: got sd {p[1]:g}; allowed: sd >= 0")
    if dist == "truncnormal":
        mean, sd, lo, hi = p
        if not (sd > 0 and lo < hi):
            raise _err(where, f"truncnormal: got sd {sd:g}, low {lo:g}, high {hi:g}; allowed: sd > 0 and low < high")
        with np.errstate(over="ignore"):
            a, b = (lo - mean) / sd, (hi - mean) / sd
        if a == math.inf or b == -math.inf or not math.isfinite(hi - lo):
            raise _err(where, f"truncnormal: got mean {mean:g}, sd {sd:g}, low {lo:g}, high {hi:g}: the window is "
                       "beyond the range of floating point numbers in standard deviations; allowed: "
                       "(low - mean) / sd and (high - mean) / sd finite")
    return Draw(name, dist, p)


def _physical_memory_bytes() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def check_max_rows(max_rows: Any, option: str = "--max-rows") -> int:
    """Validate a limit on the number of transitions; return it.

    Parameters
    ----------
    max_rows : int
        The limit: an integer from 1 to :data:`HARD_MAX_ROWS`.
    option : str
        Name of the option in the error message.
    """
    if not (_int(max_rows) and 1 <= max_rows <= HARD_MAX_ROWS):
        raise ScenarioError(f"{option}: got {_short(max_rows)}; allowed: an integer from 1 to {HARD_MAX_ROWS}")
    return max_rows


def parse_spec(data: dict[str, Any], *, base_dir: Path | None = None, text: str = "",
               max_rows: int = DEFAULT_MAX_ROWS) -> SweepSpec:
    """Validate a sweep read from TOML; raise :class:`ScenarioError` (one line) if invalid.

    Parameters
    ----------
    data : dict
        The TOML content.
    base_dir : Path, optional
        Directory that a relative scenario path is read from.
    text : str
        The file's text, kept for the manifest.
    max_rows : int
        Most transitions the sweep may have (default :data:`DEFAULT_MAX_ROWS`); checked
        before any value is allocated.

    Returns
    -------
    SweepSpec
    """
    from ..control import STRATEGIES

    max_rows = check_max_rows(max_rows, "max_rows")
    if not isinstance(data, dict):
        raise _err("sweep", f"got {type(data).__name__}; allowed: a table (the content of a TOML file)")
    for k in data:
        if k not in _TOP_KEYS:
            raise _err(k, f"unknown key of a sweep file; allowed: {', '.join(_TOP_KEYS)}")
    scenario = data.get("scenario", "paper-2014")
    if not isinstance(scenario, str) or not scenario.strip():
        raise _err("scenario", f"got {_short(scenario)}; allowed: a shipped scenario name or a TOML path")
    if base_dir is not None and (scenario.endswith(".toml") or "/" in scenario):
        p = Path(scenario)
        if not p.is_absolute():
            scenario = str((base_dir / p).resolve())
    controller = data.get("controller", "paper-mpc")
    if not isinstance(controller, str) or controller not in STRATEGIES:
        raise _err("controller", f"got {_short(controller)}; allowed: one of {', '.join(STRATEGIES)}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _err("description", f"got {_short(description)}; allowed: a string")
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        raise _err("set", f"got {_short(fixed)}; allowed: a table of --set names to values")
    for k, v in fixed.items():
        if k not in field_specs():
            raise _err(f"set.{k}", "unknown value; allowed: a --set name section.key")
        if isinstance(v, (int, float)) and not isinstance(v, bool) and not _num(v):
            fs = field_specs()[k]
            raise _err(f"set.{k}", f"got {_short(v)}; allowed: {fs.allowed()} [{fs.unit}]")
    grid_raw = data.get("grid", {})
    if not isinstance(grid_raw, dict):
        raise _err("grid", f"got {_short(grid_raw)}; allowed: a table of --set names to lists or "
                   "{linspace = [start, stop, count]}")
    grid = tuple(_parse_grid(k, v, max_rows) for k, v in grid_raw.items())
    n_grid = math.prod(len(a.values) for a in grid)
    if n_grid > max_rows:
        raise _err("grid", f"got {' x '.join(str(len(a.values)) for a in grid)} = {n_grid} points; allowed: at most "
                   f"{max_rows} transitions in all (--max-rows N allows more)")
    mc_raw = data.get("monte_carlo")
    draws: tuple[Draw, ...] = ()
    n, seed = 1, None
    if mc_raw is not None:
        if not isinstance(mc_raw, dict):
            raise _err("monte_carlo", f"got {_short(mc_raw)}; allowed: a table with n, seed and distributions")
        n = mc_raw.get("n")
        if not (_int(n) and n >= 1):
            raise _err("monte_carlo.n", f"got {_short(n)}; allowed: an integer >= 1")
        if n * n_grid > max_rows:
            rows = f", {n * n_grid} transitions with the {n_grid} grid points" if grid else ""
            raise _err("monte_carlo.n", f"got {n}{rows}; allowed: at most {max_rows} transitions in all "
                       "(--max-rows N allows more)")
        seed = mc_raw.get("seed")
        if not (_int(seed) and 0 <= seed <= MAX_SEED):
            raise _err("monte_carlo.seed", f"got {_short(seed)}; allowed: an integer from 0 to {MAX_SEED} (2**63 - 1)")
        draws = tuple(_parse_draw(k, v) for k, v in mc_raw.items() if k not in ("n", "seed"))
        if not draws:
            raise _err("monte_carlo", "no distributions; allowed: \"section.key\" = {normal = [mean, sd]} etc.")
        need, have = 8 * n * len(draws), _physical_memory_bytes()
        if have is not None and need > have // 2:
            raise _err("monte_carlo.n", f"got {n}: {len(draws)} x {n} draws need {need / 2**30:.1f} GiB in memory, "
                       f"this machine has {have / 2**30:.1f} GiB; allowed: draws in at most half of the memory")
    names = [a.name for a in grid] + [d.name for d in draws]
    dup = {x for x in names if names.count(x) > 1}
    if dup:
        raise _err(sorted(dup)[0], "varied twice (grid and monte_carlo); allowed: one of them")
    both = sorted(set(names) & set(fixed))
    if both:
        raise _err(f"set.{both[0]}", "also varied; allowed: either fixed in [set] or varied")
    if not names:
        raise _err("sweep", "nothing varies; allowed: a [grid] or a [monte_carlo] table with --set names")
    files = scenario_files(scenario)
    trace = None
    cycle = data.get("cycle")
    if cycle is not None:
        from ..cycle import BUILTIN_CYCLES, load_trace

        if not isinstance(cycle, str) or not cycle.strip():
            raise _err("cycle", f"got {_short(cycle)}; allowed: one of {', '.join(BUILTIN_CYCLES)} or a CSV file")
        if base_dir is not None and cycle.lower().endswith(".csv") and not Path(cycle).is_absolute():
            cycle = str((base_dir / cycle).resolve())
        trace = load_trace(cycle)  # a bad cycle fails here, one line
        if cycle.lower().endswith(".csv"):
            files[cycle] = file_digest(cycle, "cycle")
    spec = SweepSpec(scenario, controller, dict(fixed), grid, draws, n, seed, description, text, cycle, files, trace)
    try:
        spec.base  # noqa: B018 - load the base scenario now: a bad scenario or [set] value fails here
    except OverflowError:  # an integer in the scenario file too large for a float
        raise _err("scenario", f"{scenario}: holds an integer too large for a float; allowed: finite numbers "
                   "(at most about 1.8e308)") from None
    return spec


def load_spec(path: str | Path, *, max_rows: int = DEFAULT_MAX_ROWS) -> SweepSpec:
    """Read and validate a sweep file; raise :class:`ScenarioError` (one line) if invalid.

    Parameters
    ----------
    path : str or Path
        The sweep file (UTF-8 TOML, at most :data:`MAX_SPEC_BYTES`).
    max_rows : int
        Most transitions the sweep may have (default :data:`DEFAULT_MAX_ROWS`).

    Returns
    -------
    SweepSpec
    """
    p = Path(path)
    if not p.is_file():
        what = "is not a file" if p.exists() else "not found"
        raise ScenarioError(f"sweep spec: file {str(path)!r} {what}; allowed: a sweep file (TOML)")
    size = p.stat().st_size
    if size > MAX_SPEC_BYTES:
        raise ScenarioError(f"sweep spec: {p} has {size} bytes; allowed: at most {MAX_SPEC_BYTES} (1 MiB)")
    with open(p, "rb") as f:
        blob = f.read(MAX_SPEC_BYTES + 1)
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"sweep spec: {p} is not UTF-8 text (byte {blob[exc.start]:#04x} at offset "
                            f"{exc.start}); allowed: a UTF-8 TOML file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"sweep spec: {p} is not valid TOML: {exc}") from None
    return parse_spec(data, base_dir=p.parent, text=text, max_rows=max_rows)
