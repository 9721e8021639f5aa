"""The HTML report of a drive cycle: its results, its transitions, and three figures.

Figures: the speed trace with the driven speed and the modes shaded (electric, cranking, engagement,
hybrid, hand-back), the clutch temperature (with the limit) and the battery's state of charge, and the
histogram of the transitions' largest |jerk| with the comfort limits 10 and 17.64 m/s^3.  The page is
self-contained (figures embedded as PNG).
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..cycle.checks import FUEL_CORRECTION_METHOD
from ..fileio import make_dir, save_figure, write_text
from ..metrics import JERK_LIMITS_M_S3
from ..scenario import Scenario

__all__ = ["write_cycle_report", "cycle_figures", "temperature_axis", "MODE_STYLE", "TRANSITION_LABELS",
           "CYCLE_REPORT_FILES"]

CYCLE_REPORT_FILES = ("index.html", "cycle_speed_modes.png", "cycle_clutch_temperature.png",
                      "cycle_jerk_histogram.png")
"""The files :func:`write_cycle_report` writes into its folder."""

MODE_STYLE: dict[int, tuple[str, str]] = {
    1: ("electric", "#ffffff"),
    5: ("cranking", "#f4b183"),
    2: ("engine run-up", "#ffe699"),
    3: ("synchronisation (slip)", "#f8cbad"),
    4: ("hybrid (locked)", "#c5e0b4"),
    6: ("hand-back", "#bdd7ee"),
    7: ("release", "#9dc3e6"),
}
"""Recorded mode -> (label, shading colour) of the speed figure."""

TRANSITION_LABELS: dict[str, str] = {
    "kind": "transition",
    "t_start_s": "start (s)",
    "t_end_s": "end (s)",
    "outcome": "outcome",
    "why": "reason",
    "max_abs_jerk_m_s3": "largest |jerk| (m/s³)",
    "friction_work_J": "friction work W_sl (J)",
    "clutch_temp_peak_C": "clutch temperature, peak (°C)",
    "torque_shortfall_max_Nm": "torque shortfall, max (N m)",
    "torque_hole_Nms": "torque hole (N m s)",
    "v_start_m_s": "speed at the start (m/s)",
}
"""Column headings of the transitions table (a column without one shows its name)."""


def _css() -> str:
    from .html import CSS

    return CSS + "div.tall{max-height:30em;overflow-y:auto}\n"


def _e(s: Any) -> str:
    return html.escape(str(s), quote=True)


def _num(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _runs(mode: np.ndarray) -> list[tuple[int, int, int]]:
    """Runs ``(start, stop, mode)`` of equal consecutive modes."""
    if mode.size == 0:
        return []
    cut = np.flatnonzero(np.diff(mode) != 0) + 1
    starts = np.concatenate([[0], cut])
    stops = np.concatenate([cut, [mode.size]])
    return [(int(a), int(b), int(mode[a])) for a, b in zip(starts, stops, strict=True)]


def temperature_axis(temp_C: np.ndarray, limit_C: float) -> tuple[float, float]:
    """The temperature axis of the clutch figure: the trace's own range, with the limit when it is near.

    The limit is on the axis when the trace comes within its own span of it (or passes it); otherwise the
    axis fits the trace (at least 5 K tall), so that a trace of a few kelvin is not drawn flat.

    Parameters
    ----------
    temp_C : ndarray
        The clutch temperature trace, °C.
    limit_C : float
        The supervisor's temperature limit, °C.

    Examples
    --------
    >>> temperature_axis(np.array([60.0, 63.3]), 250.0)
    (58.0, 65.0)
    >>> lo, hi = temperature_axis(np.array([60.0, 240.0]), 250.0); hi > 250.0
    True
    """
    fin = temp_C[np.isfinite(temp_C)]
    t_lo, t_hi = (float(fin.min()), float(fin.max())) if fin.size else (limit_C - 5.0, limit_C)
    span = max(t_hi - t_lo, 5.0)
    if limit_C - t_hi <= span:
        t_hi = max(t_hi, limit_C)
        span = max(t_hi - t_lo, 5.0)
    mid = 0.5 * (t_lo + t_hi)
    pad = 0.1 * span
    return (float(math.floor(min(t_lo, mid - span / 2) - pad)), float(math.ceil(max(t_hi, mid + span / 2) + pad)))


def cycle_figures(result: Any, temp_limit_C: float, outdir: Path) -> list[tuple[str, Path]]:
    """Draw the three figures of a recorded cycle into ``outdir``; return ``(caption, png path)`` pairs.

    Parameters
    ----------
    result : CycleResult
        A cycle run with its trajectory recorded.
    temp_limit_C : float
        The supervisor's clutch temperature limit (drawn as a line).
    outdir : Path
        Folder for the PNG files.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    tj = result.trajectory
    t = tj["t_s"].to_numpy()
    mode = np.nan_to_num(tj["mode"].to_numpy(), nan=1.0).astype(int)
    files = []
    fig, ax = plt.subplots(figsize=(11, 4.2), layout="constrained")
    seen = set()
    for a, b, m in _runs(mode):
        if m == 1:
            continue
        label, color = MODE_STYLE.get(m, (f"mode {m}", "#dddddd"))
        ax.axvspan(t[a] - (t[1] - t[0]), t[b - 1], color=color, lw=0, alpha=0.9)
        seen.add(m)
    ax.plot(t, tj["v_trace_m_s"] * 3.6, color="#888888", lw=1.0, label="trace")
    ax.plot(t, tj["v_m_s"] * 3.6, color="#1f4e79", lw=0.9, label="vehicle")
    handles, labels = ax.get_legend_handles_labels()
    for m in sorted(seen):
        handles.append(Patch(color=MODE_STYLE[m][1]))
        labels.append(MODE_STYLE[m][0])
    fig.legend(handles, labels, loc="outside right upper", fontsize=8)  # beside the axes, over no trace
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed (km/h)")
    ax.set_xlim(0, t[-1])
    ax.set_title(f"{result.trace.name}: speed and modes ({result.controller} on {result.scenario})")
    p = outdir / CYCLE_REPORT_FILES[1]
    save_figure(fig, p, dpi=110)
    plt.close(fig)
    files.append(("Speed trace and the driven speed; shaded: the modes the supervisor was in", p))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(11, 5), sharex=True, layout="constrained")
    temp = tj["clutch_temp_C"].to_numpy(dtype=float)
    a1.plot(t, temp, color="#c00000", lw=1.0, label="clutch plates")
    lo, hi = temperature_axis(temp, temp_limit_C)
    a1.set_ylim(lo, hi)
    if temp_limit_C <= hi:
        a1.axhline(temp_limit_C, color="#c00000", ls="--", lw=0.8, label=f"limit {temp_limit_C:g} °C")
    else:  # the limit is far above the trace: the axis fits the trace, the limit is said in words
        a1.plot([], [], color="#c00000", ls="--", lw=0.8, label=f"limit {temp_limit_C:g} °C (above the axis)")
    a1.set_ylabel("clutch plates (°C)")
    a2.plot(t, tj["soc"], color="#2e75b6", lw=1.0, label="state of charge")
    a2.set_ylabel("state of charge")
    a2.set_xlabel("time (s)")
    a2.set_xlim(0, t[-1])
    h1, l1 = a1.get_legend_handles_labels()
    h2, l2 = a2.get_legend_handles_labels()
    fig.legend(h1 + h2, l1 + l2, loc="outside right upper", fontsize=8)
    p = outdir / CYCLE_REPORT_FILES[2]
    save_figure(fig, p, dpi=110)
    plt.close(fig)
    files.append(("Clutch plate temperature (lumped thermal model) and the battery's state of charge", p))

    trs = result.transitions
    ran = trs[trs["outcome"].isin(["completed", "aborted"])]
    fig, ax = plt.subplots(figsize=(8, 3.8), layout="constrained")
    for kind, color in (("electric->hybrid (clutch start)", "#c55a11"), ("electric->hybrid (ISG start)", "#bf9000"),
                        ("hybrid->electric", "#2e75b6")):
        vals = ran.loc[ran["kind"] == kind, "max_abs_jerk_m_s3"].to_numpy()
        if vals.size:
            hi = max(20.0, float(np.nanmax(ran["max_abs_jerk_m_s3"])) * 1.05)
            ax.hist(vals, bins=np.linspace(0, hi, 31), alpha=0.7, color=color, label=f"{kind} ({vals.size})")
    for lim, name in ((v, f"{v:g} m/s³ ({where})") for where, v in JERK_LIMITS_M_S3.items()):
        ax.axvline(lim, color="k", ls="--", lw=0.8)
        ax.text(lim, ax.get_ylim()[1] * 0.95, " " + name, fontsize=8, va="top")
    ax.set_xlabel("largest |jerk| of a transition (m/s³)")
    ax.set_ylabel("transitions")
    if ax.get_legend_handles_labels()[0]:
        fig.legend(fontsize=8, loc="outside lower center", ncol=3)
    p = outdir / CYCLE_REPORT_FILES[3]
    save_figure(fig, p, dpi=110)
    plt.close(fig)
    files.append(("Largest |jerk| of each transition (from its start to 0.5 s after its end)", p))
    return files


def write_cycle_report(result: Any, scenario: Scenario, out: Path) -> Path:
    """Write ``out/index.html`` (with the figures beside it) for a recorded cycle; return its path.

    Parameters
    ----------
    result : CycleResult
        A cycle run with its trajectory recorded.
    scenario : Scenario
        The scenario it ran.
    out : Path
        The folder.
    """
    make_dir(out, named_by_user=True)
    figs = cycle_figures(result, float(scenario.supervisor.clutch_temp_max_C), out)
    from ..cycle.labels import CYCLE_LABELS

    def label(k: str, labels: dict[str, str]) -> str:
        if k not in labels:
            return _e(k)
        return f"{_e(labels[k])} <span class='key'><code>{_e(k)}</code></span>"

    rows = "".join(f"<tr><td class='l'>{label(k, CYCLE_LABELS)}</td><td>{_e(_num(v))}</td></tr>"
                   for k, v in result.summary.items())
    trs = result.transitions
    head = "".join(f"<th>{_e(TRANSITION_LABELS.get(c, c))}</th>" for c in trs.columns)
    body = "".join("<tr>" + "".join(f"<td class='l'>{_e(v)}</td>" if isinstance(v, str) else f"<td>{_e(_num(v))}</td>"
                                    for v in r) + "</tr>"
                   for r in trs.itertuples(index=False))
    fig_html = ""
    for cap, p in figs:
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        fig_html += (f"<figure><img alt='{_e(cap)}' src='data:image/png;base64,{data}'>"
                     f"<figcaption>{_e(cap)} ({_e(p.name)})</figcaption></figure>")
    page = (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{_e(result.trace.name)} – "
            f"modeshift cycle</title><meta name='viewport' content='width=device-width, initial-scale=1'>"
            f"<style>{_css()}</style></head><body>"
            f"<h1>Drive cycle {_e(result.trace.name)}: {_e(result.controller)} on {_e(result.scenario)}</h1>"
            f"<p class='note'>Trace: {_e(result.trace.source)}, {result.trace.duration_s:g} s, "
            f"{result.trace.distance_m / 1000:.2f} km. Status: {_e(result.status)}.</p>"
            f"<p class='note'>Fuel corrected for ΔSOC: {_e(FUEL_CORRECTION_METHOD)}.</p>"
            f"<h2>Results</h2><div class='wrap'><table id='results'><tr><th class='l'>result</th><th>value</th></tr>"
            f"{rows}</table></div>"
            f"<h2>Figures</h2>{fig_html}"
            f"<h2>Transitions</h2><div class='wrap tall'><table id='transitions'><tr>{head}</tr>{body}</table></div>"
            "</body></html>")
    p = out / CYCLE_REPORT_FILES[0]
    write_text(p, page)
    return p
