"""CLI wrappers of ``modeshift reproduce`` and ``modeshift calibrate``.

Registered in :mod:`modeshift.cli`; the work is done by
:func:`modeshift.report.reproduce.reproduce`, :func:`modeshift.calibrate.calibrate` (a fit to
targets) and :func:`modeshift.calibrate.tune` (``--cost``: the benchmark's fair tuning),
imported lazily so that ``modeshift --help`` stays fast.
"""

from __future__ import annotations

import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from ..metrics import METRIC_KEYS

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table

    from ..experiments import ExperimentResult

__all__: list[str] = []  # CLI entry points; their options are documented by `--help`

_OUT = typer.Option(Path("modeshift-report"), "--out", "-o", help="Output folder.")
_FMT_R = typer.Option("table", "--format", "-f", help="table or json (what is printed).")
_EXPERIMENT = typer.Option(
    None,
    "--experiment",
    "-e",
    help="Experiment name or TOML file to run instead of the paper's section 4 (repeatable).",
)
_SCENARIO_R = typer.Option(
    None, "--scenario", "-s", help="Run every experiment on this scenario instead of each file's own."
)
_SCENARIO = typer.Option("paper-2014", "--scenario", "-s", help="Shipped scenario name or TOML path.")
_TARGETS = typer.Option("table1", "--targets", "-t", help="table1 or a targets TOML file.")
_FREE = typer.Option(None, "--free", help="Value to fit, section.key=lo:hi (repeatable).")
_CONTROLLER = typer.Option(None, "--controller", "-c", help="Fit only the targets of this controller (repeatable; "
                           "{strategies}).")
_IGNORE = typer.Option(None, "--ignore", help="Leave out a target, controller.metric (repeatable).")
_STARTS = typer.Option(None, "--starts", help="Starting points: the scenario's values + Sobol points (fit: 1 in all; "
                       "--cost: 64 Sobol points besides the scenario's values).")
_COST = typer.Option(None, "--cost", help="Tune the strategy's free gains by this benchmark cost instead of fitting "
                     "targets (bench-v1: the nominal case; bench-v2: the mean over a suite's training split; "
                     "docs/benchmark.md, Fair tuning).")
_BUDGET = typer.Option(None, "--budget", help="With --cost bench-v2: cost evaluations (each: every training case "
                       "once); default 120.")
_SUITE = typer.Option(None, "--suite", help="With --cost bench-v2: the suite whose train split is the training "
                      "set (default v2).")
_DIFF_STEP = typer.Option(1e-3, "--diff-step", help="Jacobian step as a fraction of each range (0.05: see through "
                          "sample-quantised metrics).")
_SET = typer.Option(None, "--set", help="Override a value before the fit: section.key=value.")
_WRITE = typer.Option(None, "--write", "-w", help="Write the fitted scenario TOML here (with --cost: write or update "
                      "the entry of a tuned file, e.g. src/modeshift/bench/tuned-v1.toml).")
_FMT = typer.Option("table", "--format", "-f", help="table or json.")


def _cmd(parts: list[str]) -> str:
    return " ".join(shlex.quote(p) for p in parts)


def reproduce(
    out: Path = _OUT,
    fmt: str = _FMT_R,
    experiment: list[str] = _EXPERIMENT,
    scenario: str | None = _SCENARIO_R,
) -> None:
    """Reproduce the paper's section 4: results.json, CSVs, figures 3-17 and index.html."""
    from ..report.reproduce import reproduce as _reproduce
    from .common import check_format, dump_json, make_console

    check_format(fmt)
    parts = ["modeshift", "reproduce", "--out", str(out), "--format", fmt]
    for e in experiment or []:
        parts += ["--experiment", e]
    if scenario:
        parts += ["--scenario", scenario]
    res = _reproduce(out, experiment or None, scenario, command=_cmd(parts))
    if fmt == "json":
        typer.echo(dump_json({n: r.rows for n, r in res.results.items()}))
        return
    con = make_console()
    print_results(res.results, res.claims, con)
    con.print(
        f"wrote {out}/results.json, {len(res.results)} CSVs, {len(res.figures)} figures (PNG+SVG) and "
        f"{out}/index.html in {res.wall_time_s:.1f} s",
        highlight=False,
    )


def _cell(row: dict[str, Any], key: str) -> str:
    v = row.get(key)
    ours = "-" if v is None else f"{v:.3f}"
    p = row.get(f"paper_{key}")
    return ours if p is None else f"{ours} ({p:g})"


def _run_head(row: dict[str, Any], vary: list[str], multi_controller: bool) -> str:
    parts = [row["controller"]] if multi_controller or not vary else []
    if vary:
        parts.append(" / ".join(f"{row[k]:g}" for k in vary))
    return "\n".join(parts)


def experiment_tables(res: ExperimentResult, width: int) -> list[Table]:
    """Tables of one experiment: a row per metric, a column per run, split to fit ``width`` columns.

    Metric keys and varied values are shown under their own names (``max_abs_jerk_m_s3``,
    ``controller.r_w2``), as ``modeshift run`` and ``modeshift compare`` show them; a
    cell holds this run's value and, in brackets, the paper's where the paper states one.

    Parameters
    ----------
    res : ExperimentResult
        The runs of one experiment.
    width : int
        Terminal width in characters; runs are split over several tables where one would not fit.

    Returns
    -------
    list of rich.table.Table
    """
    from rich.table import Table
    from rich.text import Text

    exp = res.experiment
    vary = list(exp.vary)
    multi = len(exp.controllers) > 1
    first_head = " / ".join(vary) if vary else "metric"
    names = ["status", *METRIC_KEYS]
    heads = [_run_head(r, vary, multi) for r in res.rows]
    cells = [[r["status"], *(_cell(r, k) for k in METRIC_KEYS)] for r in res.rows]
    first_w = max(len(first_head), *(len(n) for n in names))
    # box drawing: "│ " before each column, " │" after the last; 3 characters a column
    col_w = [max(max(len(x) for x in h.split("\n")), *(len(c) for c in cs)) + 3 for h, cs in zip(heads, cells,
                                                                                               strict=True)]
    groups: list[list[int]] = [[]]
    used = first_w + 4
    for j, w in enumerate(col_w):
        if groups[-1] and used + w > width:
            groups.append([])
            used = first_w + 4
        groups[-1].append(j)
        used += w
    title = f"{exp.name} (section {exp.section}): {exp.title}" if exp.section else f"{exp.name}: {exp.title}"
    if not multi and vary:
        title += f"; controller {exp.controllers[0]}"
    tables = []
    for idx in groups:
        part = f" (runs {idx[0] + 1}-{idx[-1] + 1} of {len(heads)})" if len(groups) > 1 else ""
        t = Table(title=Text(title + part), title_justify="left")
        t.add_column(Text(first_head), justify="left", no_wrap=True, min_width=first_w)
        for j in idx:
            t.add_column(Text(heads[j]), justify="right", no_wrap=True)
        for i, n in enumerate(names):
            t.add_row(Text(n), *(Text(cells[j][i]) for j in idx))
        tables.append(t)
    return tables


def print_results(
    results: Mapping[str, ExperimentResult], claims: Sequence[tuple[str, str, bool]], console: Console
) -> None:
    """Print the studies' tables and the paper's claims checked against them.

    Parameters
    ----------
    results : mapping of str to ExperimentResult
        The experiments that were run, by name.
    claims : sequence of (claim, evidence, holds)
        From :func:`modeshift.report.reproduce.check_claims`.
    console : rich.console.Console
        Where to print; its width sets how many runs share one table.
    """
    from rich.text import Text

    for r in results.values():
        for t in experiment_tables(r, console.width):
            console.print(t)
    console.print("values of this run; the paper's in brackets where the paper states them (Table 1)",
                  highlight=False)
    for claim, ev, ok in claims:
        console.print(Text.assemble(("holds" if ok else "DOES NOT HOLD", "green" if ok else "red"),
                                    f": {claim} - {ev}"), highlight=False)


def calibrate(
    scenario: str = _SCENARIO,
    targets: str = _TARGETS,
    free: list[str] = _FREE,
    controller: list[str] = _CONTROLLER,
    ignore: list[str] = _IGNORE,
    starts: int = _STARTS,
    diff_step: float = _DIFF_STEP,
    set_: list[str] = _SET,
    write: Path | None = _WRITE,
    fmt: str = _FMT,
    cost: str | None = _COST,
    budget: int | None = _BUDGET,
    suite: str | None = _SUITE,
) -> None:
    """Fit scenario values to Table 1 (or to your own measured transition) by bounded least squares.

    With --cost bench-v1: tune a strategy's free gains by the benchmark's cost on its nominal case.
    With --cost bench-v2: tune them by the mean cost over a suite's training split, within --budget.
    """
    from .common import UsageError

    if cost == "bench-v2":
        from .robust import robust_tune_command

        robust_tune_command(scenario, targets, free, controller, ignore, starts, diff_step, set_, write, fmt,
                            budget, suite)
        return
    for opt, given in (("--budget", budget is not None), ("--suite", suite is not None)):
        if given:
            raise UsageError(f"{opt}: only with --cost bench-v2; allowed: leave it out")
    if cost is not None:
        _tune_command(cost, scenario, targets, free, controller, ignore, starts, diff_step, set_, write, fmt)
        return
    starts = 1 if starts is None else starts
    from rich.table import Table

    from ..calibrate import calibrate as _calibrate
    from ..calibrate import fitted_scenario, load_targets, parse_free, widened_range
    from ..fileio import check_output_file, make_dir, write_text
    from ..scenario import field_specs, load_scenario, parse_set
    from .common import check_controller, check_format, dump_json, make_console

    check_format(fmt)
    for c in controller or []:
        check_controller(c)
    fr = parse_free(free or [])
    tg = load_targets(targets, controller or None, ignore or [])
    if write is not None:
        check_output_file(write, "--write")
    base = load_scenario(scenario, parse_set(set_ or []))
    parts = ["modeshift", "calibrate", "--scenario", scenario, "--targets", targets]
    for s in set_ or []:
        parts += ["--set", s]
    for f in fr:
        parts += ["--free", f"{f.key}={f.lo:g}:{f.hi:g}"]
    for c in controller or []:
        parts += ["--controller", c]
    for i in ignore or []:
        parts += ["--ignore", i]
    if starts != 1:
        parts += ["--starts", str(starts)]
    if diff_step != 1e-3:
        parts += ["--diff-step", repr(diff_step)]
    command = _cmd(parts)
    res = _calibrate(base, fr, tg, starts=starts, diff_step=diff_step)
    out: dict[str, Any] = {"command": command, **res.to_dict()}
    if write is not None:
        sc = fitted_scenario(base, res, command, targets, name=write.stem)
        make_dir(write.parent, named_by_user=True)
        write_text(write, sc.to_toml())
        out["written"] = str(write)
    if fmt == "json":
        typer.echo(dump_json(out))
        return
    con = make_console()
    specs = field_specs()
    t = Table(title=f"fitted values ({'converged' if res.success else 'stopped'}: {res.message})")
    for c in ("value", "range", "start", "fitted", "unit", "at bound"):
        t.add_column(c, justify="left" if c in ("value", "unit", "at bound") else "right")
    for f, x0, x, b in zip(res.free, res.x_start, res.x_fit, res.at_bound, strict=True):
        t.add_row(f.key, f"{f.lo:g}:{f.hi:g}", f"{x0:.6g}", f"{x:.6g}", specs[f.key].unit, b or "-")
    con.print(t)
    for f, b in zip(res.free, res.at_bound, strict=True):
        if b is None:
            continue
        edge = f.lo if b == "lower" else f.hi
        wider = widened_range(f, b)
        hint = (
            f"widen the range (e.g. --free {f.key}={wider[0]:g}:{wider[1]:g}) and fit again; the best value may "
            "lie outside it"
            if wider is not None
            else f"{edge:g} is the {'smallest' if b == 'lower' else 'largest'} value {f.key} allows"
        )
        con.print(f"{f.key} stopped on the {b} bound of its range ({edge:g} {specs[f.key].unit}): {hint}",
                  highlight=False, markup=False)
    t = Table(title="targets: normalised residual (model - target) / scale")
    for c in ("controller", "metric", "target", "scale", "model start", "model fitted", "resid. start",
              "resid. fitted"):
        t.add_column(c, justify="left" if c in ("controller", "metric") else "right")
    for row in out["targets"]:

        def g(v: Any, nd: int = 4) -> str:
            return "-" if v is None else f"{v:.{nd}g}"

        t.add_row(
            row["controller"],
            row["metric"],
            g(row["target"]),
            g(row["scale"]),
            g(row["ours_start"]),
            g(row["ours_fit"]),
            g(row["residual_start"], 3),
            g(row["residual_fit"], 3),
        )
    con.print(t)
    con.print(
        f"sum of squared normalised residuals: {res.cost_start:.4g} at the start -> {res.cost_fit:.4g} fitted "
        f"({res.n_evaluations} runs per controller)",
        highlight=False,
    )
    con.print(f"command: {command}", highlight=False, markup=False)
    if write is not None:
        con.print(f"wrote {write}", highlight=False)


def _tune_command(cost: str, scenario: str, targets: str, free: list[str] | None, controller: list[str] | None,
                  ignore: list[str] | None, starts: int | None, diff_step: float, set_: list[str] | None,
                  write: Path | None, fmt: str) -> None:
    """``modeshift calibrate --cost VERSION --controller NAME|all``: the benchmark's fair tuning."""
    from dataclasses import replace

    from ..bench.cost import NOMINAL_SCENARIO, TUNING, check_cost_version
    from ..bench.tuned import TunedEntry, entry_name, write_tuned
    from ..calibrate import check_tunable, parse_free, tunable_free, tune
    from ..control.registry import STRATEGY_SPECS
    from ..fileio import MAX_TUNED_BYTES, check_output_file
    from ..scenario import load_scenario
    from .common import UsageError, check_controller, check_format, dump_json, make_console

    check_format(fmt)
    check_cost_version(cost)
    for opt, given in (("--targets", targets != "table1"), ("--ignore", bool(ignore)),
                       ("--diff-step", diff_step != 1e-3)):
        if given:
            raise UsageError(f"{opt}: not used with --cost (the cost replaces the targets); allowed: leave it out")
    if scenario != NOMINAL_SCENARIO or set_:
        raise UsageError(f"--cost {cost}: tunes on its nominal case {NOMINAL_SCENARIO} as shipped; allowed: no "
                         "--scenario other than it and no --set")
    names = list(controller or [])
    if len(names) != 1:
        raise UsageError(f"--controller: got {len(names)} with --cost; allowed: exactly one of "
                         f"{', '.join(n for n, s in STRATEGY_SPECS.items() if s.tunable)} or all")
    if starts is not None and starts < 1:
        raise UsageError(f"--starts: got {starts}; allowed: an integer >= 1")
    if write is not None:
        check_output_file(write, "--write", max_bytes=MAX_TUNED_BYTES)
    if names[0] != "all":
        check_controller(names[0])
    which = [n for n, s in STRATEGY_SPECS.items() if s.tunable] if names[0] == "all" else names
    if names[0] == "all" and free:
        raise UsageError("--free: not with --controller all (each strategy has its own gains); allowed: one "
                         "--controller NAME")
    frees = {n: (parse_free(free) if free else tunable_free(n)) for n in which}
    for n, fs in frees.items():
        check_tunable(n, fs)
    settings = TUNING if starts is None else replace(TUNING, starts=starts)
    base = load_scenario(NOMINAL_SCENARIO)
    results, entries = [], []
    for n in which:
        parts = ["modeshift", "calibrate", "--cost", cost, "--controller", n]
        for f in free or []:
            parts += ["--free", f]
        if starts is not None:
            parts += ["--starts", str(starts)]
        command = _cmd(parts)
        res = tune(base, n, frees[n], settings)
        results.append((res, command))
        note = (f"tuned by {cost} on {NOMINAL_SCENARIO}: the scenario's values and {settings.starts} Sobol points "
                f"(seed {settings.seed}) as one batch, Nelder-Mead from the best {settings.refine}, "
                f"{res.n_runs} runs; cost {res.cost_start.value:.4g} at the scenario's values -> "
                f"{res.cost.value:.4g}")
        entries.append(TunedEntry(name=entry_name(n), strategy=n, values=res.values, command=command,
                                  cost=res.cost.value, note=note))
    written = None
    if write is not None:
        header = (f"The benchmark's tuned gains ({cost}); regenerate the whole file with\n  modeshift calibrate "
                  f"--cost {cost} --controller all --write {write}\nThe cost, the procedure and a table of the "
                  "values: docs/benchmark.md, \"Fair tuning\".")
        written = write_tuned(write, entries, cost, NOMINAL_SCENARIO, header)
    if fmt == "json":
        out: dict[str, Any] = {"cost_version": cost, "scenario": NOMINAL_SCENARIO,
                               "results": [{"command": c, **r.to_dict()} for r, c in results]}
        if written is not None:
            out["written"] = str(write)
        typer.echo(dump_json(out))
        return
    _print_tuning(results, cost)
    if written is not None:
        make_console().print(f"wrote {write} ({len(written)} entries)", highlight=False)


def _print_tuning(results: Sequence[tuple[Any, str]], cost: str) -> None:
    from rich.table import Table
    from rich.text import Text

    from ..metrics import EXTENDED_KEYS
    from ..scenario import field_specs
    from .common import make_console
    from .tables import _gains_table

    con = make_console()
    specs = field_specs()
    for res, command in results:
        con.print(_gains_table(f"{res.controller}: tuned by {cost} ({res.n_runs} runs)", res, specs))
        terms = ", ".join(f"{k} {v:.4g}" for k, v in res.cost.terms.items())
        con.print(f"cost {res.cost_start.value:.6g} at the scenario's values -> {res.cost.value:.6g} tuned "
                  f"({terms})", highlight=False, markup=False)
        m = Table(title=Text(f"{res.controller}: metrics at the tuned values (status {res.status})"),
                  title_justify="left")
        m.add_column("metric", justify="left")
        m.add_column("value", justify="right")
        for k in (*METRIC_KEYS, *EXTENDED_KEYS):
            v = res.metrics[k]
            m.add_row(Text(k), "-" if v != v else f"{v:.6g}")
        con.print(m)
        con.print(f"command: {command}", highlight=False, markup=False)
