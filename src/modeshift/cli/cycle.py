"""``modeshift cycle``: a whole drive cycle, every transition the energy manager orders (registered in :mod:`.app`).

Only typer is imported at module level; the simulation is imported when the command runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from .common import (
    STRATEGIES_PLACEHOLDER,
    check_controller,
    check_format,
    console,
    dump_json,
    err_console,
    scenario_from_options,
)

__all__ = ["cycle_command"]

"""What each cycle result is, for the table."""


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if v != v:
            return "-"
        return f"{v:.4g}" if abs(v) < 1e5 else f"{v:.4e}"
    return str(v)


def cycle_command(
    cycle: Annotated[str, typer.Option("--cycle", help="udds, hwfet, wltc, synthetic, or a CSV file with the columns "
                                       "t_s and one of v_m_s, v_kmh, v_mph (a template: modeshift/cycles/"
                                       "template.csv).")] = "synthetic",
    controller: Annotated[str, typer.Option("--controller", "-c", help="Strategy of the electric -> hybrid "
                                            "transitions: one of " + STRATEGIES_PLACEHOLDER + ".")] = "paper-mpc",
    scenario: Annotated[str, typer.Option("--scenario", "-s", help="Shipped scenario name or TOML file "
                                          "(default cycle-car).")] = "cycle-car",
    set_: Annotated[list[str] | None, typer.Option("--set", help="Override a value: section.key=value "
                                                   "(repeatable; modeshift params --section cycle).")] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Write results.json, transitions.csv, "
                                             "trajectory.parquet and the HTML report (index.html) here.")] = None,
    fmt: Annotated[str, typer.Option("--format", "-f", help="table or json.")] = "table",
    allow_incomplete: Annotated[bool, typer.Option("--allow-incomplete", help="Exit 0 even when the run did not do "
                                                   "its job (trace_not_followed, battery_depleted, ...).")] = False,
) -> None:
    """Drive a whole cycle: driver, energy manager, every transition it orders, clutch heat and wear.

    Exit code: 0 the cycle ran (status ok); 3 it ran to its end but did not do its job (trace_not_followed,
    battery_depleted, battery_overcharged, clutch_overheated; 0 with --allow-incomplete); 1 it failed
    numerically or an engine stalled; 2 bad input (scenario, --set, cycle file: one line naming what and where).

    Parameters
    ----------
    cycle : str
        Built-in cycle name or CSV file.
    controller : str
        Strategy name.
    scenario : str
        Scenario name or file.
    set_ : list of str, optional
        ``--set`` overrides.
    out : Path, optional
        Output folder.
    fmt : str
        ``table`` or ``json``.
    allow_incomplete : bool
        Exit 0 on an incomplete status.
    """
    from rich.table import Table
    from rich.text import Text

    from ..cycle import FUEL_CORRECTION_METHOD, INCOMPLETE_STATUSES, load_trace, run_cycle
    from ..cycle.labels import CYCLE_LABELS
    from ..fileio import check_output_dir, check_output_entries, make_dir, write_bytes, write_text

    check_format(fmt)
    check_controller(controller)
    if out is not None:
        from ..report.cycle import CYCLE_REPORT_FILES

        check_output_dir(out, "--out")
        check_output_entries(out, "--out", files=("results.json", "transitions.csv", "trajectory.parquet",
                                                  *CYCLE_REPORT_FILES))
    sc = scenario_from_options(scenario, set_)
    trace = load_trace(cycle)
    if trace.ignored_columns:
        err_console.print(f"note: {cycle}: uses the columns t_s and the speed; not used: "
                          f"{', '.join(trace.ignored_columns)}", markup=False, highlight=False)
    res = run_cycle(sc, trace, controller, record=out is not None)
    doc = {"cycle": trace.name, "source": trace.source, "controller": controller, "scenario": sc.name,
           **res.summary, "fuel_soc_correction": FUEL_CORRECTION_METHOD}
    if out is not None:
        make_dir(out, named_by_user=True)
        write_text(out / "results.json", dump_json(doc) + "\n")
        write_text(out / "transitions.csv", res.transitions.to_csv(index=False, float_format="%.10g"))
        write_bytes(out / "trajectory.parquet", res.trajectory.to_parquet(index=False))
        from ..report.cycle import write_cycle_report

        write_cycle_report(res, sc, out)
    if fmt == "json":
        typer.echo(dump_json(doc))
    else:
        t = Table(title=Text(f"{trace.name} ({trace.duration_s:g} s, {trace.distance_m / 1000:.2f} km): {controller} "
                             f"on {sc.name}: {res.status}"))
        t.add_column("result")
        t.add_column("value", justify="right")
        for k, label in CYCLE_LABELS.items():
            t.add_row(label, _fmt(res.summary[k]))
        console.print(t)
        if out is not None:
            console.print(f"wrote {out / 'results.json'}, transitions.csv, trajectory.parquet and index.html")
    if res.status == "ok":
        return
    if res.status.split(":")[0] in INCOMPLETE_STATUSES:
        if allow_incomplete:
            return
        err_console.print(f"cycle run incomplete ({res.status}); exit code 3 (--allow-incomplete to exit 0)",
                          markup=False, highlight=False)
        raise typer.Exit(3)
    err_console.print(f"cycle run {res.status}; exit code 1", markup=False, highlight=False)
    raise typer.Exit(1)
