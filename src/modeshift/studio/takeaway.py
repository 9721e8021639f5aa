"""What the studio hands out: a scenario file, a sweep file, the controller as C or as an FMU.

Every file is made in memory or in a fresh temporary folder and handed to the
page as bytes: nothing is written where the page could name, and nothing the
page sends is used as a path.

The Monte Carlo spreads (:data:`MC_SPREADS`) are stated here once: the studio's
robustness button draws them, and the sweep file it hands out draws the same
values (the same distributions, seed and order), so ``modeshift sweep`` on it
sees the studio's draws at its centre point.
"""

from __future__ import annotations

import io
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["MC_SPREADS", "mc_draws", "spread_text", "scenario_toml", "sweep_document", "sweep_toml",
           "controller_c_zip", "controller_fmu", "extends_target", "grid_keys"]

MC_SPREADS: tuple[tuple[str, str, float], ...] = (
    ("vehicle.mass_kg", "normal_rel", 0.05),
    ("road.grade_deg", "uniform_abs", 1.0),
    ("road.f_r", "uniform_rel", 0.25),
    ("driver.demand_rate_Nm_s", "normal_rel", 0.10),
)
"""Monte Carlo spreads about the current values: name, kind, size.

``normal_rel``: normal, standard deviation ``size`` times the value (mass 5 %, pedal
rate 10 %); ``uniform_abs``: uniform within +-``size`` of the value (grade +-1 deg);
``uniform_rel``: uniform within +-``size`` times the value (f_r +-25 %).  A uniform
window is clipped to the field's allowed range; a normal draw outside it is an
invalid row, counted apart.
"""


def spread_text() -> str:
    """The spreads in words, for the page and the documentation.

    Examples
    --------
    >>> spread_text().split("; ")[0]
    'vehicle.mass_kg: normal, sd 5 % of the value'
    """
    words = {"normal_rel": "normal, sd {p:g} % of the value", "uniform_abs": "uniform, +-{a:g} about the value",
             "uniform_rel": "uniform, +-{p:g} % of the value"}
    return "; ".join(f"{k}: " + words[kind].format(p=100 * s, a=s) for k, kind, s in MC_SPREADS)


def mc_draws(scenario: Any) -> dict[str, dict[str, list[float]]]:
    """The Monte Carlo distributions about the scenario's values, as a sweep file writes them.

    Parameters
    ----------
    scenario : Scenario
        The current scenario.

    Returns
    -------
    dict
        ``{name: {"normal": [mean, sd]}}`` or ``{name: {"uniform": [low, high]}}``, in
        :data:`MC_SPREADS` order.
    """
    from ..scenario.fields import SPECS

    out: dict[str, dict[str, list[float]]] = {}
    for key, kind, size in MC_SPREADS:
        v = float(scenario.get(key))
        spec = SPECS[key]
        if kind == "normal_rel":
            out[key] = {"normal": [v, max(abs(v) * size, 1e-12)]}
            continue
        half = size if kind == "uniform_abs" else abs(v) * size
        lo, hi = v - half, v + half
        if spec.lo is not None:
            lo = max(lo, spec.lo)
        if spec.hi is not None:
            hi = min(hi, spec.hi)
        if hi <= lo:  # a zero value of a relative spread: no spread
            continue
        out[key] = {"uniform": [lo, hi]}
    return out


def extends_target(setup_scenario: str) -> str:
    """What a handed-out file names as its base: the shipped name, or the base file's absolute path.

    Parameters
    ----------
    setup_scenario : str
        The ``--scenario`` the studio was started with.
    """
    from ..scenario import list_scenarios

    if setup_scenario in list_scenarios():
        return setup_scenario
    return str(Path(setup_scenario).resolve())


def _toml_key(k: str) -> str:
    return '"' + k + '"'


def scenario_toml(setup_scenario: str, scenario: Any, overrides: Mapping[str, Any]) -> str:
    """A scenario file that ``extends`` the base and sets the page's values.

    Parameters
    ----------
    setup_scenario : str
        The ``--scenario`` the studio was started with.
    scenario : Scenario
        The validated current scenario.
    overrides : mapping
        The names set on the page.

    Returns
    -------
    str
        TOML; ``modeshift run --scenario FILE`` gives the view's runs.
    """
    from ..scenario.model import toml_value

    lines = ["# made by modeshift studio: the base scenario with the values set on the page",
             f"extends = {toml_value(extends_target(setup_scenario))}", ""]
    by_section: dict[str, list[str]] = {}
    for k in overrides:
        sec, name = k.split(".", 1)
        by_section.setdefault(sec, []).append(f"{name} = {toml_value(scenario.get(k))}")
    for sec, rows in by_section.items():
        lines += [f"[{sec}]", *rows, ""]
    if overrides:
        lines.append("[provenance]")
        lines += [f"{_toml_key(k)} = \"set in modeshift studio\"" for k in overrides]
    return "\n".join(lines).rstrip("\n") + "\n"


def grid_keys(controller: str) -> list[str]:
    """The gains a sweep file's grid varies for a strategy: its first two tunable gains.

    Parameters
    ----------
    controller : str
        Strategy name.
    """
    from ..control.registry import STRATEGY_SPECS

    return list(STRATEGY_SPECS[controller].tunable[:2])


def _grid_values(key: str, v: float) -> list[float]:
    from ..scenario.fields import SPECS

    spec = SPECS[key]
    vals = [v / 2, v, v * 2] if v > 0 else [v - 1, v, v + 1]
    out = []
    for x in vals:
        if spec.lo is not None:
            x = max(x, spec.lo)
        if spec.hi is not None:
            x = min(x, spec.hi)
        if spec.integer:
            x = float(round(x))
        if x not in out:
            out.append(float(f"{x:.6g}"))
    return out


def sweep_document(setup_scenario: str, scenario: Any, overrides: Mapping[str, Any], controller: str,
                   n: int = 200, seed: int = 1, grid: bool = True) -> dict[str, Any]:
    """A sweep about the current point: the page's values fixed, a grid over two gains, the Monte Carlo spreads.

    Parameters
    ----------
    setup_scenario : str
        The ``--scenario`` the studio was started with.
    scenario : Scenario
        The validated current scenario.
    overrides : mapping
        The names set on the page (fixed in ``[set]`` unless varied).
    controller : str
        The strategy swept.
    n, seed : int
        Monte Carlo draws per grid point and their seed.
    grid : bool
        Add ``[grid]``: the strategy's first two tunable gains at half, once and twice their value.

    Returns
    -------
    dict
        The sweep file's content (:func:`modeshift.sweep.spec.parse_spec` reads it).
    """
    draws = mc_draws(scenario)
    gk = [k for k in (grid_keys(controller) if grid else []) if k not in draws]
    varied = set(draws) | set(gk)
    doc: dict[str, Any] = {"scenario": extends_target(setup_scenario), "controller": controller,
                           "description": "made by modeshift studio about the point on the page"}
    fixed = {k: scenario.get(k) for k in overrides if k not in varied}
    if fixed:
        doc["set"] = fixed
    if gk:
        doc["grid"] = {k: _grid_values(k, float(scenario.get(k))) for k in gk}
    doc["monte_carlo"] = {"n": int(n), "seed": int(seed), **draws}
    return doc


def sweep_toml(doc: Mapping[str, Any]) -> str:
    """A sweep document as TOML text.

    Parameters
    ----------
    doc : mapping
        From :func:`sweep_document`.
    """
    from ..scenario.model import toml_value

    lines = [f"{k} = {toml_value(doc[k])}" for k in ("scenario", "controller", "description") if k in doc]
    for table in ("set", "grid", "monte_carlo"):
        if table not in doc:
            continue
        lines += ["", f"[{table}]"]
        for k, v in doc[table].items():
            if isinstance(v, dict):
                (dist, params), = v.items()
                lines.append(f"{_toml_key(k)} = {{ {dist} = [{', '.join(toml_value(float(p)) for p in params)}] }}")
            elif isinstance(v, list):
                lines.append(f"{_toml_key(k)} = [{', '.join(toml_value(x) for x in v)}]")
            else:
                lines.append(f"{k if table == 'monte_carlo' else _toml_key(k)} = {toml_value(v)}")
    return "\n".join(lines) + "\n"


def controller_c_zip(scenario: Any, controller: str) -> tuple[str, bytes]:
    """The controller as C99 (``modeshift codegen`` with the current values), zipped.

    Parameters
    ----------
    scenario : Scenario
        The validated current scenario.
    controller : str
        A strategy with a C generator.

    Returns
    -------
    tuple of (str, bytes)
        The archive's file name and its bytes.

    Raises
    ------
    InputError
        The strategy has no C generator.
    """
    from ..export.codegen import generate_controller

    _check_generated(controller)
    code = generate_controller(scenario, controller, "double", False)
    with tempfile.TemporaryDirectory(prefix="modeshift-studio-") as tmp:
        root = Path(tmp) / "c"
        code.write(root)
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    zf.write(path, f"{controller}-c/{path.relative_to(root).as_posix()}")
    return f"{controller}-c.zip", buf.getvalue()


def controller_fmu(scenario: Any, controller: str) -> tuple[str, bytes]:
    """The controller as an FMI 2.0 co-simulation FMU (``modeshift fmu`` with the current values).

    Parameters
    ----------
    scenario : Scenario
        The validated current scenario.
    controller : str
        A strategy with a C generator.

    Returns
    -------
    tuple of (str, bytes)
        The FMU's file name and its bytes.

    Raises
    ------
    InputError
        No generator for the strategy, or no C compiler.
    """
    from ..errors import InputError
    from ..export.cbuild import find_compiler
    from ..export.fmu import build_fmu

    _check_generated(controller)
    if find_compiler() is None:
        raise InputError("fmu: no C compiler found (set CC, or install cc/gcc); the FMU's binary is built here",
                         field="fmu")
    with tempfile.TemporaryDirectory(prefix="modeshift-studio-") as tmp:
        b = build_fmu(scenario, controller, Path(tmp), "double", False)
        return b.path.name, b.path.read_bytes()


def _check_generated(controller: str) -> None:
    from ..errors import InputError
    from ..export.emitters import generated_strategies

    if controller not in generated_strategies():
        raise InputError(f"--controller: {controller!r} has no C generator; allowed: "
                         f"{', '.join(generated_strategies())}", field="--controller")
