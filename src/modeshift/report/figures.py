"""The paper's figures 3-17 (and a user experiment's) with matplotlib's Agg backend.

Each :class:`~modeshift.experiments.FigureSpec` of an experiment becomes one PNG
and one SVG.  A figure draws every run of the experiment: with several
controllers (Table 1) one line per controller, the baseline overlaid as in the
paper's figures 4-10; with varied values (sections 4.2 and 4.3) one line per
value.  Where the baseline dwarfs the proposed strategy (jerk, friction work) a
second panel shows the proposed strategy alone, so that its curve is readable.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402

from ..experiments import ExperimentResult, FigureSpec  # noqa: E402
from ..fileio import make_dir, save_figure  # noqa: E402
from ..simulate import BatchResult  # noqa: E402

__all__ = ["FigureFile", "CONTROLLER_LABELS", "make_figures", "default_figures"]

CONTROLLER_LABELS: dict[str, str] = {
    "paper-mpc": "The novel strategy (MPC)",
    "baseline": "The baseline, eq. (32)",
}
"""Legend names of the strategies (the paper's wording)."""

_RC = {
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "font.size": 10,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "legend.fontsize": 8.5,
    "axes.grid": True,
    "grid.alpha": 0.35,
    "lines.linewidth": 1.6,
    "svg.hashsalt": "modeshift",
    "svg.fonttype": "none",
}

_COLORS = ["#1f5fa8", "#d1495b", "#2a9d3f", "#e08e0b", "#7b3fa0", "#3b8ea5", "#6b4f2a"]


@dataclass(frozen=True)
class FigureFile:
    """A written figure."""

    number: int
    title: str
    experiment: str
    png: Path
    svg: Path


def default_figures() -> tuple[FigureSpec, ...]:
    """Figures of an experiment file that asks for none: jerk and clutch torque with work."""
    return (
        FigureSpec(1, "jerk", "Vehicle jerk"),
        FigureSpec(2, "clutch_torque_work", "Clutch torque T_c and clutch friction work"),
    )


def _series(res: ExperimentResult) -> list[tuple[str, str, BatchResult, int, str]]:
    """(label, controller, batch result, column, colour) of every run to draw."""
    exp = res.experiment
    out = []
    multi_c = len(exp.controllers) > 1
    k = 0
    for c in exp.controllers:
        for j in range(exp.n_variants):
            if multi_c and exp.n_variants == 1:
                label = CONTROLLER_LABELS.get(c, c)
            elif multi_c:
                label = f"{CONTROLLER_LABELS.get(c, c)}, {exp.labels[j]}"
            else:
                label = exp.labels[j]
            out.append((label, c, res.runs[c], j, _COLORS[k % len(_COLORS)]))
            k += 1
    return out


def _cum_work(br: BatchResult, j: int) -> tuple[np.ndarray, np.ndarray]:
    Ts = float(br.t_s[1] - br.t_s[0]) if br.t_s.size > 1 else 0.01
    t = np.concatenate([br.t_s, [br.t_s[-1] + Ts]])
    return t, np.concatenate([[0.0], np.cumsum(br.W_fric_J[:, j])])


def _lock_line(ax: Axes, br: BatchResult, j: int, color: str) -> None:
    tl = float(br.metrics["lock_time_s"][j])
    if np.isfinite(tl):
        ax.axvline(tl, color=color, lw=0.7, ls="-.", alpha=0.5)


def _plot_kind(ax: Axes, kind: str, series: list[tuple[str, str, BatchResult, int, str]], what: str = "T_c") -> None:
    """Draw one panel of ``kind``."""
    for label, _c, br, j, col in series:
        t = br.t_s
        n = t.size
        if kind == "demand_torque":
            ax.plot(t, br.T_dem_Nm[:, j], color=col, label=label)
        elif kind == "speeds":
            ax.plot(t, br.omega_m_rad_s[:n, j], color=col, label=f"{label}: ω_m (motor)")
            ax.plot(t, br.omega_e_rad_s[:n, j], color=col, ls="--", label=f"{label}: ω_e (engine)")
        elif kind == "jerk":
            ax.plot(t, br.jerk_m_s3[:, j], color=col, label=label)
        elif kind == "acceleration":
            ax.plot(t, br.a_m_s2[:, j], color=col, label=label)
        elif kind == "vehicle_speed":
            ax.plot(t, br.v_m_s[:n, j] * 3.6, color=col, label=label)
        elif kind == "friction_work":
            tw, w = _cum_work(br, j)
            ax.plot(tw, w, color=col, label=label)
        elif kind == "motor_torque":
            ax.plot(t, br.T_m_Nm[:, j], color=col, label=label)
        elif kind == "engine_torque":
            ax.plot(t, br.T_e_Nm[:, j], color=col, label=label)
        elif kind == "clutch_torque":
            # solid while the clutch slips (T_c is a control variable, eq. (5)); thin
            # dotted once locked (the torque the locked clutch transmits, eq. (6))
            tl = float(br.metrics["lock_time_s"][j])
            k = int(np.searchsorted(t, tl)) if np.isfinite(tl) else n
            ax.plot(t[: k + 1], br.T_c_Nm[: k + 1, j], color=col, label=label)
            if k < n:
                ax.plot(t[k:], br.T_c_Nm[k:, j], color=col, lw=0.9, ls=":", alpha=0.7)
        else:  # pragma: no cover - kinds are validated when the file is read
            raise ValueError(f"figure kind {kind!r}")
        if kind in ("speeds", "clutch_torque", "friction_work"):
            _lock_line(ax, br, j, col)


_YLABEL = {
    "demand_torque": "Demand torque T_dem (N·m)",
    "speeds": "Angular speed (rad/s)",
    "jerk": "Vehicle jerk (m/s³)",
    "acceleration": "Vehicle acceleration (m/s²)",
    "vehicle_speed": "Vehicle speed (km/h)",
    "friction_work": "Clutch friction work W_sl (J)",
    "motor_torque": "Motor torque T_m (N·m)",
    "engine_torque": "Engine torque T_e (N·m)",
    "clutch_torque": "Clutch torque T_c (N·m)",
}


def _locked_note(ax: Axes) -> None:
    ax.set_title(
        "dotted: after lock-up, torque the locked clutch transmits; vertical: lock-up",
        loc="right",
        fontsize=7.5,
        color="0.3",
    )


def _finish(ax: Axes, kind: str, t_end: float, legend: bool = True) -> None:
    ax.set_xlim(0.0, t_end)
    ax.set_xlabel("Time t (s)")
    ax.set_ylabel(_YLABEL[kind])
    if legend:
        ax.legend(loc="best", framealpha=0.9)


def _draw(spec: FigureSpec, res: ExperimentResult) -> Any:
    series = _series(res)
    exp = res.experiment
    t_end = float(exp.scenario.sim.duration_s)
    kind = spec.kind
    zoom = kind in ("jerk", "friction_work", "acceleration") and len(exp.controllers) > 1
    if kind == "clutch_torque_work":
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 6.6), sharex=True)
        _plot_kind(a1, "clutch_torque", series)
        _plot_kind(a2, "friction_work", series)
        _finish(a1, "clutch_torque", t_end)
        _finish(a2, "friction_work", t_end, legend=False)
        _locked_note(a1)
        a1.set_xlabel("")
        a1.set_title("(a) Clutch torque T_c", fontsize=10, loc="left")
        a2.set_title("(b) Cumulative clutch friction work W_sl, eq. (31)", fontsize=10, loc="left")
    elif zoom:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.0, 6.6), sharex=True)
        _plot_kind(a1, kind, series)
        first = [s for s in series if s[1] == exp.controllers[0]]
        _plot_kind(a2, kind, first)
        _finish(a1, kind, t_end)
        _finish(a2, kind, t_end)
        a1.set_xlabel("")
        a1.set_title("(a) Both strategies", fontsize=10, loc="left")
        a2.set_title(
            f"(b) {CONTROLLER_LABELS.get(exp.controllers[0], exp.controllers[0])} alone (zoom)", fontsize=10, loc="left"
        )
    else:
        fig, ax = plt.subplots(figsize=(7.0, 4.3))
        if kind == "demand_torque":
            series = series[:1]
            series = [("T_dem (same for every strategy)", *series[0][1:])]
        _plot_kind(ax, kind, series)
        _finish(ax, kind, t_end)
        if kind == "clutch_torque":
            _locked_note(ax)
        if kind == "speeds":
            ax.legend(loc="best", framealpha=0.9, ncol=1)
    fig.suptitle(f"Figure {spec.number}: {spec.title}", fontsize=11)
    fig.tight_layout()
    return fig


def make_figures(res: ExperimentResult, outdir: Path, used: set[str] | None = None) -> list[FigureFile]:
    """Write the figures of one experiment as PNG and SVG.

    Parameters
    ----------
    res : ExperimentResult
    outdir : Path
        Directory for the files (created).
    used : set of str, optional
        File stems already written by other experiments (updated); a clash
        prefixes the experiment name.

    Returns
    -------
    list of FigureFile
    """
    make_dir(outdir)
    used = set() if used is None else used
    specs = res.experiment.figures or default_figures()
    out = []
    with plt.rc_context(_RC):
        for spec in specs:
            stem = f"fig{spec.number:02d}_{spec.kind}"
            if stem in used:
                stem = f"{res.experiment.name}_{stem}"
            used.add(stem)
            fig = _draw(spec, res)
            png, svg = outdir / f"{stem}.png", outdir / f"{stem}.svg"
            save_figure(fig, png, metadata={"Software": "modeshift"})
            save_figure(fig, svg, metadata={"Date": None, "Creator": "modeshift"})
            plt.close(fig)
            out.append(FigureFile(spec.number, spec.title, res.experiment.name, png, svg))
    return out
