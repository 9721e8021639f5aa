"""``modeshift calibrate --cost bench-v2``: the robust tuning on a suite's training split (registered through
:func:`modeshift.cli.report.calibrate`)."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Any

import typer

__all__ = ["robust_tune_command", "print_robust"]


def robust_tune_command(scenario: str, targets: str, free: list[str] | None, controller: list[str] | None,
                        ignore: list[str] | None, starts: int | None, diff_step: float, set_: list[str] | None,
                        write: Path | None, fmt: str, budget: int | None, suite: str | None) -> None:
    """Tune one strategy (or ``all``) by ``bench-v2`` and print, or write, the tuned entries.

    Parameters
    ----------
    scenario, targets, free, controller, ignore, starts, diff_step, set_, write, fmt
        ``modeshift calibrate``'s options (``--scenario``, ``--targets``, ``--ignore``, ``--diff-step`` and
        ``--set`` are refused: the training split is the case).
    budget : int, optional
        Cost evaluations (default :data:`~modeshift.calibrate.robust.ROBUST_TUNING`'s).
    suite : str, optional
        Suite version or file (default ``v2``).
    """
    from dataclasses import replace

    from ..bench.cost_v2 import COST_V2, TRAIN_SUITE
    from ..bench.suite import load_suite
    from ..bench.tuned import TunedEntry, entry_name, write_tuned
    from ..calibrate import check_tunable, parse_free, tunable_free
    from ..calibrate.robust import ROBUST_TUNING, TrainingSet, robust_tune
    from ..control.registry import STRATEGY_SPECS
    from ..fileio import MAX_TUNED_BYTES, check_output_file
    from .common import UsageError, check_controller, check_format, dump_json

    check_format(fmt)
    for opt, given in (("--targets", targets != "table1"), ("--ignore", bool(ignore)),
                       ("--diff-step", diff_step != 1e-3), ("--set", bool(set_)),
                       ("--scenario", scenario != "paper-2014")):
        if given:
            raise UsageError(f"{opt}: not used with --cost {COST_V2} (the training split is the case); allowed: "
                             "leave it out")
    names = list(controller or [])
    tunable = [n for n, s in STRATEGY_SPECS.items() if s.tunable]
    if len(names) != 1:
        raise UsageError(f"--controller: got {len(names)} with --cost; allowed: exactly one of "
                         f"{', '.join(tunable)} or all")
    if budget is not None and budget < 1:
        raise UsageError(f"--budget: got {budget}; allowed: an integer >= 1")
    if starts is not None and starts < 1:
        raise UsageError(f"--starts: got {starts}; allowed: an integer >= 1")
    if names[0] != "all":
        check_controller(names[0])
    which = tunable if names[0] == "all" else names
    if names[0] == "all" and free:
        raise UsageError("--free: not with --controller all (each strategy has its own gains); allowed: one "
                         "--controller NAME")
    if write is not None:
        check_output_file(write, "--write", max_bytes=MAX_TUNED_BYTES)
    frees = {n: (parse_free(free) if free else tunable_free(n)) for n in which}
    for n, fs in frees.items():
        check_tunable(n, fs)
    suite_name = TRAIN_SUITE if suite is None else suite
    s = load_suite(suite_name)
    if not s.has_splits:
        raise UsageError(f"--suite: {s.version} has no train split; allowed: a suite whose families are marked "
                         "split = \"train\" or \"test\" (e.g. v2)", field="--suite")
    fams = s.select(split="train")
    training = TrainingSet(s.cases(fams))
    settings = ROBUST_TUNING
    if budget is not None:
        settings = replace(settings, budget=budget)
    if starts is not None:
        settings = replace(settings, starts=starts)
    from ..calibrate import CalibrationError

    results, entries, failures = [], [], []
    for n in which:
        parts = ["modeshift", "calibrate", "--cost", COST_V2, "--controller", n]
        for f in free or []:
            parts += ["--free", f]
        if suite is not None:
            parts += ["--suite", suite]
        if budget is not None:
            parts += ["--budget", str(budget)]
        if starts is not None:
            parts += ["--starts", str(starts)]
        command = " ".join(shlex.quote(p) for p in parts)
        try:
            res = robust_tune(training, n, frees[n], settings)
        except CalibrationError as exc:
            if len(which) == 1:
                raise
            failures.append(str(exc))  # the others are still tuned and written; the command fails at the end
            continue
        results.append((res, command))
        flagged = {f.key: b for f, b in zip(res.free, res.at_bound, strict=True) if b is not None}
        note = (f"tuned by {COST_V2} on the train split of {s.version} ({res.n_cases} cases, each with its own noise "
                f"seed): the scenario's values and {settings.starts} Sobol points (seed {settings.seed}), "
                f"Nelder-Mead from the best {settings.refine}, {res.evaluations} of {settings.budget} evaluations; "
                f"mean cost {res.cost_start.value:.4g} at the scenario's values -> {res.cost.value:.4g}")
        entries.append(TunedEntry(name=entry_name(n), strategy=n, values=res.values, command=command,
                                  cost=res.cost.value, note=note, evaluations=res.evaluations, at_bound=flagged))
    written = None
    if write is not None:
        header = (f"The benchmark's robust-tuned gains ({COST_V2}); regenerate the whole file with\n  modeshift "
                  f"calibrate --cost {COST_V2} --controller all --write {write}\nThe cost, the procedure, the "
                  "training split and a table of the values: docs/benchmark.md, \"Robust tuning\".")
        meta = {"suite": s.version, "split": "train", "training_cases": len(training.cases),
                "budget": settings.budget}
        written = write_tuned(write, entries, COST_V2, training.cases[0].scenario, header, meta)
    if fmt == "json":
        out: dict[str, Any] = {"cost_version": COST_V2, "suite": s.version, "split": "train",
                               "training_cases": [c.name for c in training.cases],
                               "results": [{"command": c, **r.to_dict()} for r, c in results]}
        if written is not None:
            out["written"] = str(write)
        out["failed"] = failures
        typer.echo(dump_json(out))
    else:
        print_robust(results, s.version)
        if written is not None:
            from .common import make_console

            make_console().print(f"wrote {write} ({len(written)} entries)", highlight=False)
    if failures:
        raise CalibrationError(f"{len(failures)} of {len(which)} strategies not tuned: {' | '.join(failures)}")


def print_robust(results: list[tuple[Any, str]], suite: str) -> None:
    """Print each robust tuning: the gains (with their bound flags) and the cost's decomposition.

    Parameters
    ----------
    results : list of (RobustResult, command)
    suite : str
        The suite's version.
    """
    from rich.table import Table
    from rich.text import Text

    from ..scenario import field_specs
    from .common import make_console
    from .tables import _gains_table

    con = make_console()
    specs = field_specs()
    for res, command in results:
        con.print(_gains_table(f"{res.controller}: tuned by bench-v2 on the train split of {suite} ({res.n_cases} "
                               f"cases; {res.evaluations} of {res.settings.budget} evaluations)", res, specs))
        d = Table(title=Text(f"{res.controller}: decomposition of the mean cost J (mean weighted term, share of J)"),
                  title_justify="left")
        for c in ("part", "scenario's values", "share", "tuned", "share "):
            d.add_column(c, justify="left" if c == "part" else "right")
        s0, s1 = res.cost_start.shares(), res.cost.shares()
        for k in res.cost.parts:
            d.add_row(k, f"{res.cost_start.parts[k]:.4g}", f"{100 * s0[k]:.1f}%", f"{res.cost.parts[k]:.4g}",
                      f"{100 * s1[k]:.1f}%")
        d.add_row("J", f"{res.cost_start.value:.6g}", "100%", f"{res.cost.value:.6g}", "100%")
        con.print(d)
        for f, b in zip(res.free, res.at_bound, strict=True):
            if b is not None:
                con.print(f"{f.key} stopped at the {b} bound of its range ({f.lo if b == 'lower' else f.hi:g} "
                          f"{specs[f.key].unit}): the optimum may lie outside it", highlight=False, markup=False)
        con.print(f"command: {command}", highlight=False, markup=False)


def side_by_side_doc(runs: Any) -> dict[str, Any]:
    """The gains of every entry (default, bench-v1, bench-v2) and the re-ranking (:mod:`modeshift.bench.sidebyside`).

    Parameters
    ----------
    runs : sequence of EntryRun
        The runs of :func:`~modeshift.bench.sidebyside.variant_entries`.
    """
    from ..bench.sidebyside import gain_rows, rerank
    from ..bench.tuned import TUNED_VERSION, load_tuned
    from ..scenario import load_scenario

    v1, v2 = load_tuned(TUNED_VERSION), load_tuned("bench-v2")
    base = load_scenario(runs[0].cases[0].scenario) if runs else None
    keys = {k for e in (*v1, *v2) for k in e.values}
    defaults = {k: float(base.get(k)) for k in keys} if base is not None else {}
    return {"gains": gain_rows(v1, v2, defaults), **rerank(runs)}


def render_side_by_side(doc: dict[str, Any], console: Any) -> None:
    """Print the gains side by side and the re-ranking tables.

    Parameters
    ----------
    doc : dict
        :func:`side_by_side_doc`.
    console : rich.console.Console
    """
    from .tables import Col, print_fitted

    def g(v: Any) -> str:
        return "-" if v is None else f"{v:.6g}"

    cols = [Col("entry", numeric=False), Col("gain", numeric=False), Col("default"), Col("bench-v1"),
            Col("bench-v2"), Col("bench-v2 at bound", numeric=False)]
    cells = [[r["entry"], r["field"], g(r["default"]), g(r["bench-v1"]), g(r["bench-v2"]), r["at_bound"] or "-"]
             for r in doc["gains"]]
    print_fitted(console, "Gains: the scenario's own, tuned on the nominal case (bench-v1), tuned on the training "
                 "split (bench-v2)", cols, cells)
    costs = doc["base"]["costs"]
    cols = [Col("rank"), Col("entry", numeric=False), Col("mean J"), Col("friction"), Col("jerk"), Col("hole"),
            Col("lock"), Col("penalty"), Col("infeasible")]
    cells = []
    for i, n in enumerate(doc["base"]["ranking"]):
        c = costs[n]
        cells.append([str(i + 1), n, f"{c['value']:.4g}", *(f"{100 * c['shares'][k]:.0f}%" for k in
                      ("friction", "jerk", "hole", "lock", "penalty")), f"{c['infeasible_cases']}/{c['cases']}"])
    print_fitted(console, "Ranking by the mean bench-v2 cost over these cases (each part's share of J)", cols, cells)
    cols = [Col("weight", numeric=False), Col("largest move"), Col("first three", numeric=False)]
    cells = [[f"{v['term']} x{v['factor']:g}", str(v["max_move"]), ", ".join(v["ranking"][:3])]
             for v in doc["variants"]]
    print_fitted(console, "The ranking with one weight halved or doubled (from the same per-case metrics, no new "
                 "runs)", cols, cells)

