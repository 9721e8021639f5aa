"""The benchmark's outputs: leaderboard.json and .csv, cases.csv, and the self-contained leaderboard.html.

Output folder layout (``modeshift bench --out DIR``)::

    DIR/leaderboard.json    suite version, tuned file, families, one row per entry (runner.LEADERBOARD_KEYS)
    DIR/leaderboard.csv     the same rows, one line per entry
    DIR/cases.csv           one line per entry and case: status and every metric
    DIR/figures/bench_*.png and .svg
    DIR/leaderboard.html    the table, the worst cases with their command lines, the figures (embedded)

The figures: a Pareto plot of the clutch friction work W_sl against the largest |jerk|, one point per
entry at the medians over the suite's ``ok`` cases with whiskers from the 5th to the 95th percentile
(and thin ones over the whole range);
and the time traces of every entry on the nominal case and on the worst case (largest |jerk|) of the
paper's MPC.
"""

from __future__ import annotations

import base64
import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..bench.runner import CASE_KEYS, LEADERBOARD_KEYS, BenchResult, EntryRun, case_scenario  # noqa: E402
from ..bench.suite import Case  # noqa: E402
from ..fileio import make_dir, write_text  # noqa: E402
from ..jsonio import dump_json  # noqa: E402
from ..metrics import JERK_LIMITS_M_S3  # noqa: E402
from .bench_intervals import (  # noqa: E402
    family_intervals_figure,
    intervals_html,
    pairs_html,
    ranking_html,
    step_cost_html,
)
from .figfiles import save_png_svg  # noqa: E402
from .html import _CSS, _e, _num, _table, cmd_html  # noqa: E402

__all__ = ["write_bench_outputs", "leaderboard_csv_rows", "Trace", "trace_runs", "PAPER_ENTRY", "WHISKERS"]

PAPER_ENTRY = "paper-mpc"
"""The entry whose worst case the second trace figure shows (the paper's MPC with the paper's weights)."""

W_SL_LINEAR_J = 1e-3
"""The Pareto figure's friction-work axis is logarithmic above this and linear below (J)."""

WHISKERS = (5.0, 95.0)
"""Percentiles of the Pareto figure's whiskers, over the suite's ``ok`` cases."""

_RC = {
    "figure.dpi": 100, "savefig.dpi": 130, "font.size": 9.5, "axes.titlesize": 10.5, "legend.fontsize": 8,
    "axes.grid": True, "grid.alpha": 0.35, "lines.linewidth": 1.3, "svg.hashsalt": "modeshift",
    "svg.fonttype": "none",
}


@dataclass
class Trace:
    """One entry's run on one case with its trajectory (for the trace figures)."""

    entry: str
    case: Case
    result: Any
    """:class:`modeshift.simulate.Result`."""


def trace_runs(result: BenchResult, case: Case) -> list[Trace]:
    """Every entry of ``result`` on ``case``, with trajectories.

    Parameters
    ----------
    result : BenchResult
        The runs (their entries).
    case : Case
        The case to run.
    """
    from ..simulate import simulate

    return [Trace(r.entry.name, case, simulate(case_scenario(r.entry, case), r.entry.strategy,
                                               raise_on_failure=False)) for r in result.runs]


def _ok_values(run: EntryRun, key: str) -> np.ndarray:
    v = np.where(run.ok, run.values[key], np.nan)
    return v[np.isfinite(v)]


def _colors(n: int) -> list[Any]:
    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(n)]


def _save(fig: Any, outdir: Path, stem: str) -> tuple[Path, Path]:
    out = save_png_svg(fig, outdir, stem)
    plt.close(fig)
    return out


def pareto_figure(result: BenchResult, outdir: Path) -> tuple[Path, Path] | None:
    """W_sl against the largest jerk: medians with their bootstrap intervals and percentile whiskers, per entry.

    The jerk is the largest |jerk| of the transition (``max_abs_jerk_m_s3``), on a suite with splits the cabin
    jerk (``cabin_jerk_max_m_s3``).  Per entry: the medians over the ok cases, their 95 % bootstrap intervals
    (black whiskers), the 5-95 % band (thick) and the range (thin) of the cases.
    """
    runs = [r for r in result.runs if r.ok.any()]
    if not runs:
        return None
    lo, hi = WHISKERS
    cabin = result.suite.has_splits
    key, prefix = ("cabin_jerk_max_m_s3", "cabin_jerk") if cabin else ("max_abs_jerk_m_s3", "jerk")
    st = result.statistics()["entries"]
    with plt.rc_context(_RC):
        fig, ax = plt.subplots(figsize=(10.0, 5.6), layout="constrained")
        for run, col in zip(runs, _colors(len(result.runs)), strict=False):
            j, w = _ok_values(run, key), _ok_values(run, "clutch_friction_work_J")
            if not (j.size and w.size):
                continue
            jm, wm = float(np.median(j)), float(np.median(w))
            jl, jh = np.percentile(j, [lo, hi])
            wl, wh = np.percentile(w, [lo, hi])
            # thin: the whole range over the suite; thick: the percentile band
            ax.errorbar([jm], [wm], xerr=[[jm - j.min()], [j.max() - jm]], yerr=[[wm - w.min()], [w.max() - wm]],
                        fmt="none", ecolor=col, lw=0.6, alpha=0.6, capsize=2)
            ax.errorbar([jm], [wm], xerr=[[jm - jl], [jh - jm]], yerr=[[wm - wl], [wh - wm]], fmt="o", color=col,
                        ms=6, capsize=3, lw=1.6, alpha=0.8,
                        label=f"{run.entry.name} ({run.ok.sum()}/{len(run.cases)} ok)")
            ji, wi = st[run.entry.name][prefix]["median"], st[run.entry.name]["wsl"]["median"]
            if ji["low"] is not None and wi["low"] is not None:  # the bootstrap interval of the two medians
                ax.errorbar([ji["estimate"]], [wi["estimate"]],
                            xerr=[[ji["estimate"] - ji["low"]], [ji["high"] - ji["estimate"]]],
                            yerr=[[wi["estimate"] - wi["low"]], [wi["high"] - wi["estimate"]]], fmt="none",
                            ecolor="black", lw=1.2, capsize=4, zorder=5)
        if not cabin:
            for where, lim in JERK_LIMITS_M_S3.items():
                ax.axvline(lim, color="0.3", lw=0.8, ls="--")
                ax.text(lim, 1.0, f" {lim:g} m/s³ ({where})", transform=ax.get_xaxis_transform(), rotation=90,
                        va="top", ha="right", fontsize=7.5, color="0.3")
        ax.set_xscale("log")
        # linear below 1 mJ: a friction work of practically zero (and exactly zero) stays on the plot
        ax.set_yscale("symlog", linthresh=W_SL_LINEAR_J)
        ax.set_ylim(bottom=-0.3 * W_SL_LINEAR_J)  # the points at zero above the frame
        ax.set_xlabel("Largest cabin jerk (W_d-weighted, m/s³)" if cabin else "Largest |jerk| of the transition (m/s³)")
        ax.set_ylabel(f"Clutch friction work W_sl (J; linear below {W_SL_LINEAR_J:g} J)")
        ax.set_title(f"{result.suite.version}: medians over the ok cases with their 95 % bootstrap intervals (black)\n"
                     f"{lo:g}–{hi:g} % of the cases (thick), min–max (thin)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.9)
        return _save(fig, outdir, "bench_pareto")


def traces_figure(traces: Sequence[Trace], title: str, outdir: Path, stem: str) -> tuple[Path, Path] | None:
    """Slip, acceleration, jerk and clutch torque of every entry on one case."""
    if not traces:
        return None
    with plt.rc_context(_RC):
        fig, axs = plt.subplots(2, 2, figsize=(10.5, 7.0), sharex=True, layout="constrained")
        jerk_lim = 0.0
        for tr, col in zip(traces, _colors(len(traces)), strict=False):
            br = tr.result.batch
            t = br.t_s
            n = t.size
            label = f"{tr.entry} ({tr.result.status})"
            axs[0, 0].plot(t, br.omega_m_rad_s[:n, 0] - br.omega_e_rad_s[:n, 0], color=col, label=label)
            axs[0, 1].plot(t, br.a_m_s2[:, 0], color=col, label=label)
            jerk = br.jerk_m_s3[:, 0]
            axs[1, 0].plot(t, jerk, color=col, label=label)
            axs[1, 1].plot(t, br.T_c_Nm[:, 0], color=col, label=label)
            if tr.entry != "baseline":
                jerk_lim = max(jerk_lim, float(np.nanmax(np.abs(jerk))) if np.isfinite(jerk).any() else 0.0)
        axs[0, 0].set_ylabel("Slip ω_m − ω_e (rad/s)")
        axs[0, 1].set_ylabel("Vehicle acceleration (m/s²)")
        axs[1, 0].set_ylabel("Vehicle jerk (m/s³)")
        axs[1, 1].set_ylabel("Clutch torque T_c (N·m)")
        if jerk_lim > 0:
            axs[1, 0].set_ylim(-1.2 * jerk_lim, 1.2 * jerk_lim)
            axs[1, 0].set_title("baseline clipped where it leaves the scale", fontsize=8.5)
        for lim in JERK_LIMITS_M_S3.values():
            if lim < 1.2 * jerk_lim:
                axs[1, 0].axhline(lim, color="0.3", lw=0.7, ls="--")
                axs[1, 0].axhline(-lim, color="0.3", lw=0.7, ls="--")
        for ax in axs[1]:
            ax.set_xlabel("Time (s)")
        handles, labels = axs[0, 1].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside right upper")  # beside the axes: no trace hidden under it
        fig.suptitle(title)
        return _save(fig, outdir, stem)


def _not_ok(row: dict[str, Any]) -> str:
    return "; ".join(f"{k} {v}" for k, v in row["not_ok"].items()) or "none"


def leaderboard_csv_rows(result: BenchResult) -> list[dict[str, Any]]:
    """The leaderboard as flat rows (``not_ok`` as ``kind count; ...``).

    Parameters
    ----------
    result : BenchResult
        The benchmark's runs.
    """
    rows = []
    for row in result.leaderboard():
        flat = dict(row)
        flat["not_ok"] = _not_ok(row)
        rows.append(flat)
    return rows


def _write_csv(path: Path, rows: Sequence[dict[str, Any]], fields: Sequence[str]) -> None:
    fh = io.StringIO(newline="")
    w = csv.DictWriter(fh, fieldnames=list(fields))
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in fields})
    write_text(path, fh.getvalue())


def _img(png: Path, svg: Path, root: Path, number: int, caption: str) -> str:
    data = base64.b64encode(png.read_bytes()).decode("ascii")
    rel = svg.relative_to(root).as_posix() if svg.is_relative_to(root) else svg.as_posix()
    return (f'<figure id="bench-fig{number}"><img alt="Figure {number}: {_e(caption)}" '
            f'src="data:image/png;base64,{data}"><figcaption>Figure {number}: {_e(caption)} '
            f'(<a href="{_e(rel)}">SVG</a>)</figcaption></figure>')


def _pct(v: Any) -> str:
    return "–" if v is None else f"{100 * v:.1f} %"


def _leaderboard_html(rows: Sequence[dict[str, Any]]) -> str:
    """Two tables of one row per entry, each narrow enough for the page: outcome and comfort, then friction,
    torque hole, vibration dose, lock-up time and the command checks."""
    head1 = ["entry", "strategy", "lock-up", "not ok", "jerk median (m/s³)", "jerk worst (m/s³)",
             "< 10 m/s³ (Germany)", "< 17.64 m/s³ (China)"]
    head2 = ["entry", "W_sl median (J)", "W_sl worst (J)", "torque hole median (N·m·s)",
             "torque hole worst (N·m·s)", "VDV W_d median (m/s^1.75)", "VDV W_d worst (m/s^1.75)",
             "lock-up median (s)", "lock-up worst (s)", "bound / rate / against slip / rated envelope",
             "stalls", "QP fallbacks"]
    body1, body2, classes = [], [], []
    for r in rows:
        name = f'<td class="l name"><b>{_e(r["name"])}</b></td>'
        body1.append([
            name, _e(r["strategy"]),
            f"{r['ok']}/{r['cases']} ({_pct(r['lockup_rate'])})", _e(_not_ok(r)),
            _num(r["jerk_median_m_s3"], 2), _num(r["jerk_worst_m_s3"], 2),
            _pct(r["share_jerk_under_10"]), _pct(r["share_jerk_under_17_64"]),
        ])
        body2.append([
            name, _num(r["wsl_median_J"], 2), _num(r["wsl_worst_J"], 2),
            _num(r["torque_hole_median_Nms"], 2), _num(r["torque_hole_worst_Nms"], 2),
            _num(r["vdv_median_m_s175"], 3), _num(r["vdv_worst_m_s175"], 3),
            _num(r["lock_time_median_s"], 3), _num(r["lock_time_worst_s"], 3),
            f"{r['bound_violations']} / {r['rate_violations']} / {r['clutch_against_slip']} / "
            f"{r['envelope_violations']}",
            str(r["stalls"]), "–" if r["qp_fallbacks"] is None else str(r["qp_fallbacks"]),
        ])
        classes.append("fail" if r["ok"] < r["cases"] else "")
    return (_table(head1, body1, attrs=' id="leaderboard"', left=2, row_classes=classes)
            + _table(head2, body2, attrs=' id="leaderboard-more"', left=1, row_classes=classes))


def _worst_html(rows: Sequence[dict[str, Any]]) -> str:
    head = ["entry", "worst of", "value", "case", "reproduce with"]
    body = []
    for r in rows:
        for prefix, label, unit, key in (("jerk", "largest |jerk|", "m/s³", "jerk_worst_m_s3"),
                                         ("wsl", "W_sl", "J", "wsl_worst_J")):
            cmd = r[f"{prefix}_worst_command"]
            body.append([_e(r["name"]), _e(label), f"{_num(r[key], 3)} {unit}", _e(r[f"{prefix}_worst_case"] or "–"),
                         f'<td class="l">{cmd_html(cmd)}</td>' if cmd else "–"])
    return _table(head, body, attrs=' id="worst-cases"', left=2)


def _suite_html(result: BenchResult) -> str:
    run_names = {f.name for f in result.families}
    body = []
    for f in result.suite.families:
        fixed = ", ".join(f"{k} = {v}" for k, v in f.fixed.items()) or "–"
        body.append([_e(f.name), _e(f.scenario), str(len(f.cases)), "yes" if f.name in run_names else "no",
                     f'<td class="l">{_e(f.description)}</td>', f'<td class="l"><code>{_e(fixed)}</code></td>'])
    return _table(["family", "scenario", "cases", "run", "what it tests", "fixed values"], body,
                  attrs=' id="suite-families"', left=2)


def _entries_html(result: BenchResult) -> str:
    body = []
    for r in result.runs:
        e = r.entry
        vals = ", ".join(f"{k} = {v:g}" for k, v in e.values.items()) or "the scenario's own values"
        body.append([_e(e.name), _e(e.strategy), f'<td class="l"><code>{_e(vals)}</code></td>',
                     _num(e.cost, 4), f'<td class="l">{_e(e.note)}</td>', f"{r.wall_time_s:.2f}"])
    return _table(["entry", "strategy", "values", "tuning cost", "provenance", "run time (s)"], body,
                  attrs=' id="entries"', left=2)


def write_html(path: Path, result: BenchResult, figures: Sequence[tuple[Path, Path, str]], command: str,
               versions: dict[str, str]) -> None:
    """Write leaderboard.html (self-contained: styles inline, figures embedded, no script)."""
    rows = result.leaderboard()
    n_cases = len(result.suite.cases(result.families))
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>modeshift benchmark: {_e(result.suite.version)}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>Mode-transition benchmark, suite <code>{_e(result.suite.version)}</code></h1>",
        f"<p>{len(result.runs)} entries, each on {n_cases} cases of suite <code>{_e(result.suite.version)}</code> "
        f"({_e(result.suite.source)}) with the gains of <code>{_e(result.tuned_source)}</code>. "
        f"Made by {cmd_html(command)} in {result.wall_time_s:.1f} s of runs "
        f"({result.warm_up_s:.1f} s of them warming up, every strategy run once before any entry was "
        "timed).</p>",
        f"<p class='note'>{_e(result.suite.description)}.</p>",
        "<h2 id='leaderboard-section'>Leaderboard</h2>",
        _leaderboard_html(rows),
        "<p class='note'>Lock-up: cases with status ok (the clutch locked up and stayed locked). Every other "
        "status is counted under 'not ok' and is not turned into a number: the medians and worst cases are over "
        "the ok cases, the shares under the comfort limits over all cases (a case not ok is not under a limit). "
        "Jerk: the largest |jerk| of the transition window; W_sl: the clutch friction work of eq. (31); VDV: "
        "ISO 2631-1 W_d weighted. Bound / rate / against slip / rated envelope: samples whose command left the "
        "actuator bounds, changed faster than the rate bounds, pointed the clutch against the measured slip, or "
        "left the vehicle's rated envelope (whether the case enforces the limits or not), summed over every case "
        "that ran to its end. Red rows have cases that are not ok.</p>",
        "<h2 id='uncertainty'>How sure the ranking is</h2>",
        intervals_html(result),
        f"<p class='note'>Each value with its {100 * result.statistics()['level']:g} % percentile-bootstrap interval "
        f"({result.statistics()['resamples']} resamples of the cases); medians over the ok cases, shares over all "
        "cases; p95, CVaR95 (the mean of the worst 5 %) and worst of |jerk| over the ok cases.</p>",
        pairs_html(result),
        "<p class='note'>Every pair of entries on the cases both finished ok: the median of the case-by-case "
        "difference with its paired-bootstrap interval, and the two-sided Wilcoxon signed-rank p-value. An entry "
        "is named lower only where the interval excludes zero.</p>",
        *(["<h2 id='ranking-section'>Ranking by the bench-v2 cost</h2>", ranking_html(result),
           "<p class='note'>The cost of each case (friction work, cabin jerk, torque hole and lock-up time over "
           "their references, penalties for a case not ok or outside the bounds), its mean over the cases with "
           "the bootstrap interval of the mean, and every pair compared case by case.</p>"]
          if result.suite.has_splits else []),
        *(["<h2 id='step-cost-section'>Compute cost per controller step</h2>", step_cost_html(result)]
          if result.step_cost else []),
        "<h2 id='worst'>Worst cases and how to reproduce them</h2>",
        _worst_html(rows),
        "<h2 id='figures'>Figures</h2>",
    ]
    root = path.parent
    parts += [_img(png, svg, root, i + 1, cap) for i, (png, svg, cap) in enumerate(figures)]
    parts += ["<h2 id='suite'>The suite</h2>", _suite_html(result), "<h2 id='entries-section'>The entries</h2>",
              _entries_html(result), "<h2 id='versions'>Versions</h2>",
              _table(["package", "version"], [[_e(k), _e(v)] for k, v in versions.items()],
                     attrs=' id="versions-table"'),
              "</body></html>"]
    write_text(path, "\n".join(parts) + "\n")


def write_bench_outputs(result: BenchResult, out: Path, *, command: str = "modeshift bench",
                        figures: bool = True) -> list[Path]:
    """Write leaderboard.json, leaderboard.csv, cases.csv and (with ``figures``) the figures and leaderboard.html.

    Parameters
    ----------
    result : BenchResult
        The benchmark's runs.
    out : Path
        Output folder (created).
    command : str
        The command line recorded in the outputs.
    figures : bool
        Also draw the figures and write the page.

    Returns
    -------
    list of Path
        The files written.
    """
    from .reproduce import versions as _versions

    make_dir(out, named_by_user=True)
    vers = _versions()
    from ..bench.ranking import with_ranking

    doc = {**with_ranking(result.to_dict(), result), "command": command, "versions": vers,
           "entries": [{"name": r.entry.name, "strategy": r.entry.strategy, "values": dict(r.entry.values),
                        "command": r.entry.command, "cost": r.entry.cost, "note": r.entry.note}
                       for r in result.runs]}
    written = [out / "leaderboard.json", out / "leaderboard.csv", out / "cases.csv"]
    write_text(written[0], dump_json(doc, ensure_ascii=False) + "\n")
    _write_csv(written[1], leaderboard_csv_rows(result), LEADERBOARD_KEYS)
    _write_csv(written[2], [row for r in result.runs for row in r.case_rows()],
               ("entry", "strategy", "case", "family", "status", *CASE_KEYS))
    if not figures:
        return written
    figdir = out / "figures"
    figs: list[tuple[Path, Path, str]] = []
    p = pareto_figure(result, figdir)
    if p is not None:
        lo, hi = WHISKERS
        figs.append((*p, f"Clutch friction work W_sl against the largest |jerk| over {result.suite.version}: "
                         f"medians over the ok cases, thick whiskers from the {lo:g}th to the {hi:g}th percentile, "
                         "thin whiskers from the smallest to the largest value"))
    fi = family_intervals_figure(result, figdir, _RC)
    if fi is not None:
        figs.append((*fi, f"Median |jerk| of every entry over each family of {result.suite.version} with two or more "
                          "cases (its ok cases), with the 95 % bootstrap interval of the median"))
    cases = result.suite.cases(result.families)
    nominal = next((c for c in cases if c.family == "nominal"), cases[0] if cases else None)
    if nominal is not None:
        t = traces_figure(trace_runs(result, nominal), f"Every entry on the case '{nominal.name}'", figdir,
                          "bench_traces_nominal")
        if t is not None:
            figs.append((*t, f"Time traces of every entry on the case '{nominal.name}' ({nominal.scenario})"))
    paper = result.run_of(PAPER_ENTRY)
    if paper is not None:
        row = next(r for r in result.leaderboard() if r["name"] == PAPER_ENTRY)
        worst_name = row["jerk_worst_case"]
        worst = next((c for c in paper.cases if c.name == worst_name), None)
        if worst is not None:
            t = traces_figure(trace_runs(result, worst), f"Every entry on the worst case of {PAPER_ENTRY}: "
                              f"'{worst.name}' ({row['jerk_worst_m_s3']:.2f} m/s³)", figdir,
                              "bench_traces_paper_worst")
            if t is not None:
                figs.append((*t, f"Time traces of every entry on {PAPER_ENTRY}'s worst case (largest |jerk|), "
                                 f"'{worst.name}': {row['jerk_worst_command']}"))
    page = out / "leaderboard.html"
    write_html(page, result, figs, command, vers)
    written += [pp for f in figs for pp in f[:2]] + [page]
    return written
