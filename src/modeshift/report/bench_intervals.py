"""The leaderboard page's uncertainty: interval bars per family, and the tables of intervals and paired tests.

Drawn from :meth:`~modeshift.bench.BenchResult.statistics` (:mod:`modeshift.bench.intervals`): one panel per
family of two or more cases, one bar per entry from the low to the high end of the 95 % bootstrap interval of
its median |jerk| (on a suite with splits its median cabin jerk) over the family's ``ok`` cases, the median
as a dot (a logarithmic axis where every value
is positive); a table of every entry's intervals and
tails; a table of the paired comparisons of |jerk|.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FormatStrFormatter, LogLocator  # noqa: E402

from ..bench.runner import BenchResult  # noqa: E402
from .figfiles import save_png_svg  # noqa: E402
from .html import _e, _num, _table  # noqa: E402

__all__ = ["family_intervals_figure", "intervals_html", "pairs_html", "ranking_html", "step_cost_html"]


def family_intervals_figure(result: BenchResult, outdir: Path, rc: dict[str, Any]) -> tuple[Path, Path] | None:
    """One panel per family (two or more cases): each entry's median |jerk| and its 95 % interval.

    Parameters
    ----------
    result : BenchResult
        The benchmark's runs.
    outdir : Path
        The figures' folder (created).
    rc : dict
        matplotlib settings of the page's figures.

    Returns
    -------
    (Path, Path) or None
        The PNG and SVG, or None when no family has two cases.
    """
    st = result.statistics()
    fams = [f for f, by in st["families"].items() if next(iter(by.values()))["cases"] >= 2]
    if not fams:
        return None
    names = list(st["entries"])
    prefix, label = ("cabin_jerk", "median cabin jerk") if result.suite.has_splits else ("jerk", "median |jerk|")
    cols = min(3, len(fams))
    rows = math.ceil(len(fams) / cols)
    with plt.rc_context(rc):
        fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 0.28 * len(names) * rows + 1.2 * rows),
                                 layout="constrained", squeeze=False)
        for ax, fam in zip(axes.flat, fams, strict=False):
            by = st["families"][fam]
            for y, name in enumerate(names):
                m = by[name][prefix]["median"]
                if m["estimate"] is None:
                    ax.text(0.02, y, "no ok case", transform=ax.get_yaxis_transform(), va="center", fontsize=7)
                    continue
                if m["low"] is not None:
                    ax.plot([m["low"], m["high"]], [y, y], color="C0", lw=2.2, solid_capstyle="butt")
                ax.plot([m["estimate"]], [y], "o", color="k", ms=3.5)
            lows = [by[n][prefix]["median"]["low"] or by[n][prefix]["median"]["estimate"] for n in names]
            if all(v is not None and v > 0 for v in lows if v is not None) and any(v is not None for v in lows):
                ax.set_xscale("log")  # entries an order of magnitude apart stay readable
                ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
                ax.xaxis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0)))
                ax.xaxis.set_minor_formatter(FormatStrFormatter("%g"))  # 2, 5, 20, 50: no labels on top of each other
            ax.set_yticks(range(len(names)), names, fontsize=7)
            ax.invert_yaxis()
            ax.set_title(f"{fam} ({next(iter(by.values()))['cases']} cases)")
            ax.set_xlabel(f"{label} (m/s³)")
        for ax in list(axes.flat)[len(fams):]:
            ax.set_visible(False)
        fig.suptitle(f"{result.suite.version}: {label} over each family's ok cases, with its "
                     f"{100 * st['level']:g} % bootstrap interval")
        png, svg = save_png_svg(fig, outdir, "bench_family_intervals")
        plt.close(fig)
    return png, svg


def _iv(d: dict[str, Any], nd: int = 2, pct: bool = False) -> str:
    if d["estimate"] is None:
        return "<td>–</td>"
    f = (lambda v: f"{100 * v:.1f} %") if pct else (lambda v: f"{v:.{nd}f}" if abs(v) >= 10 ** -nd else f"{v:.1e}")
    if d["low"] is None:
        return f"<td>{f(d['estimate'])}</td>"
    return f"<td>{f(d['estimate'])} [{f(d['low'])}, {f(d['high'])}]</td>"


def _pairs_table(pairs: list[dict[str, Any]], key: str, nd: int, difference: str, lower: str, table_id: str) -> str:
    """A table of paired comparisons: entries, paired cases, median difference, Wilcoxon p, the lower entry.

    Parameters
    ----------
    pairs : list of dict
        ``{"a", "b", key: paired}`` per pair of entries (:func:`modeshift.bench.stats.paired` as a dict).
    key : str
        The compared quantity's key in each pair (``jerk``, ``cost``).
    nd : int
        Decimals of the median difference.
    difference : str
        Header of the median-difference column.
    lower : str
        Header of the column naming the lower entry.
    table_id : str
        The table's HTML id.

    Returns
    -------
    str
        The HTML table.
    """
    body = []
    for p in pairs:
        c = p[key]
        low = {"a": p["a"], "b": p["b"]}.get(c["lower"] or "", "no difference shown")
        body.append([_e(f"{p['a']} − {p['b']}"), str(c["n"]), _iv(c["median_difference"], nd),
                     "<td>–</td>" if c["wilcoxon_p"] is None else f"<td>{c['wilcoxon_p']:.2g}</td>", _e(low)])
    return _table(["entries (a − b)", "paired cases", difference, "Wilcoxon p", lower], body,
                  attrs=f' id="{table_id}"')


def intervals_html(result: BenchResult) -> str:
    """The table of every entry's intervals (estimate [low, high]) and |jerk| tails.

    Parameters
    ----------
    result : BenchResult
        The benchmark's runs.
    """
    st = result.statistics()
    body = []
    for name, e in st["entries"].items():
        j = e["jerk"]
        body.append([_e(name), _iv(e["lockup_rate"], pct=True), _iv(j["median"]), _num(j["p95"]), _num(j["cvar95"]),
                     _num(j["worst"]), _iv(e["share_jerk_under_10"], pct=True),
                     _iv(e["share_jerk_under_17_64"], pct=True), _iv(e["wsl"]["median"], 3),
                     _iv(e["torque_hole"]["median"]), _iv(e["lock_time"]["median"], 3)])
    return _table(["entry", "lock-up rate", "median |jerk| (m/s³)", "p95", "CVaR95", "worst", "share < 10",
                   "share < 17.64", "median W_sl (J)", "median torque hole (N·m·s)", "median lock time (s)"],
                  body, attrs=' id="intervals"')


def pairs_html(result: BenchResult) -> str:
    """The table of the paired comparisons of |jerk| (every pair of entries).

    Parameters
    ----------
    result : BenchResult
        The benchmark's runs.
    """
    return _pairs_table(result.statistics()["pairs"], "jerk", 2, "median difference of |jerk| (m/s³)",
                        "lower |jerk|", "pairs")


def ranking_html(result: BenchResult) -> str:
    """The ranking by the ``bench-v2`` cost (a suite with splits) and the paired comparisons of the case costs.

    Parameters
    ----------
    result : BenchResult
        The benchmark's runs.
    """
    from ..bench.ranking import cost_ranking

    rk = cost_ranking(result.runs)
    body = []
    for name in rk["ranking"]:
        e = rk["entries"][name]
        p = e["parts"]
        body.append([str(e["rank"]), _e(name), _iv(e["mean"], 3), _iv(e["median"], 3), _num(p["friction"]),
                     _num(p["jerk"]), _num(p["hole"]), _num(p["lock"]), _num(p["penalty"]),
                     str(e["infeasible_cases"])])
    table = _table(["rank", "entry", "mean cost", "median cost", "W_sl term", "cabin-jerk term", "hole term",
                    "lock term", "penalties", "cases missing a condition"], body, attrs=' id="ranking"')
    return table + _pairs_table(rk["pairs"], "cost", 3, "median difference of the cost", "lower cost", "cost-pairs")


def step_cost_html(result: BenchResult) -> str:
    """The compute cost per controller step of every entry (empty when it was not measured).

    Parameters
    ----------
    result : BenchResult
        The benchmark's runs.
    """
    sc = result.step_cost
    if not sc:
        return ""
    body = []
    for name, e in sc["entries"].items():
        if "error" in e:
            body.append([_e(name), "–", "–", "–", "–", "–"])
            continue
        body.append([_e(name), str(e["calls"]), _num(e["mean_us"]), _num(e["p99_us"]), _num(e["worst_us"]),
                     _num(e["worst_wall_us"])])
    return (_table(["entry", "calls", "mean (µs)", "p99 (µs)", "worst (µs)", "longest single call (µs)"], body,
                   attrs=' id="step-cost"')
            + f"<p class='note'>The strategy's C step replayed on the inputs it saw in the closed loop of "
            f"{len(sc['cases'])} cases (the first of each family), timed by the monotonic clock around each call; "
            f"each sample the median of {sc['repeats']} repeats, the clock's reading "
            f"({sc['clock_overhead_ns']:.0f} ns) included; the longest single call includes interruptions by "
            "the operating system.</p>")
