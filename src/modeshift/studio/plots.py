"""The studio's Bokeh figures: speeds, torques, acceleration, jerk, slip, W_sl and mode bands, time axes linked.

Each strategy drawn has a slot (0 to 2) with its own colour and its own
:class:`~bokeh.models.ColumnDataSource` (named ``ms-traj-<slot>`` and
``ms-modes-<slot>``); a new run replaces a slot's data, and the browser redraws.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["COLOURS", "MODE_COLOURS", "TraceFigures", "HistogramFigures"]

COLOURS = ("#1f77b4", "#d62728", "#2ca02c")
"""One colour per strategy slot."""
MODE_COLOURS = {1: "#dbe9f6", 2: "#fde0c5", 3: "#f9c5c5", 4: "#d5f0d5"}
"""Mode bands: 1 electric, 2 engine start, 3 slip (synchronisation), 4 hybrid."""
MODE_NAMES = {1: "1 electric drive", 2: "2 engine start", 3: "3 clutch slip", 4: "4 hybrid drive"}

_SIGNALS: dict[str, tuple[str, str, tuple[tuple[str, str, str], ...]]] = {
    # figure: (title, unit, ((column, label, dash), ...))
    "speed": ("Speeds: ω_m solid, ω_e dashed, ω_ref dotted", "rad/s",
              (("omega_m", "ω_m", "solid"), ("omega_e", "ω_e", "dashed"), ("omega_ref", "ω_ref", "dotted"))),
    "torque": ("Torques: T_m solid, T_c dashed, T_e dot-dash, T_dem dotted", "N m",
               (("T_m", "T_m", "solid"), ("T_c", "T_c", "dashed"), ("T_e", "T_e", "dotdash"),
                ("T_dem", "T_dem", "dotted"))),
    "accel": ("Acceleration", "m/s^2", (("a", "a", "solid"),)),
    "jerk": ("Jerk, with the 10 and 17.64 m/s^3 limits", "m/s^3", (("jerk", "jerk", "solid"),)),
    "slip": ("Slip ω_e − ω_m", "rad/s", (("slip", "slip", "solid"),)),
    "wsl": ("Clutch friction work W_sl so far", "J", (("W_sl", "W_sl", "solid"),)),
}
_EMPTY_COLS = ("t_s", "omega_m", "omega_e", "omega_ref", "T_m", "T_c", "T_e", "T_dem", "a", "jerk", "slip", "W_sl",
               "mode")


def _empty() -> dict[str, list[float]]:
    return {k: [] for k in _EMPTY_COLS}


class TraceFigures:
    """The time plots of the view, for up to ``slots`` strategies.

    Parameters
    ----------
    slots : int
        Most strategies drawn at once.
    """

    def __init__(self, slots: int = 3):
        from bokeh.models import ColumnDataSource, DataRange1d, HoverTool, Span

        self.slots = slots
        self.sources = [ColumnDataSource(_empty(), name=f"ms-traj-{i}") for i in range(slots)]
        self.mode_sources = [ColumnDataSource({"left": [], "right": [], "bottom": [], "top": [], "colour": [],
                                               "mode": [], "strategy": []}, name=f"ms-modes-{i}")
                             for i in range(slots)]
        self.x_range = DataRange1d(name="ms-time-range")
        self.figures: dict[str, Any] = {}
        self.renderers: list[list[tuple[Any, str]]] = [[] for _ in range(slots)]
        self._bands: list[dict[str, Any] | None] = [None] * slots
        for key, (title, unit, _) in _SIGNALS.items():
            fig = self._figure(title, unit)
            fig.add_tools(HoverTool(tooltips=[("", "$name"), ("t", "@t_s{0.000} s"),
                                              ("value", f"$y{{0.000}} {unit}")], mode="mouse"))
            self.figures[key] = fig
        for lim, colour in ((10.0, "#ff7f0e"), (17.64, "#8c1d1d")):
            for sign in (1, -1):
                self.figures["jerk"].add_layout(Span(location=sign * lim, dimension="width", line_color=colour,
                                                     line_dash="dashed", line_width=1.5))
        modes = self._figure("Modes: 1 EV, 2 start, 3 slip, 4 hybrid", "", height=130)
        modes.yaxis.visible = False
        modes.add_tools(HoverTool(tooltips=[("strategy", "@strategy"), ("mode", "@mode"),
                                            ("from", "@left{0.000} s"), ("to", "@right{0.000} s")]))
        self.figures["modes"] = modes

    def _ensure(self, i: int) -> None:
        """Add slot ``i``'s lines to the figures (on its first use: a page drawing one strategy stays light)."""
        if self.renderers[i]:
            return
        for key, (_, _, sigs) in _SIGNALS.items():
            fig = self.figures[key]
            for col, label, dash in sigs:
                r = fig.line("t_s", col, source=self.sources[i], color=COLOURS[i], line_dash=dash,
                             line_width=2 if dash == "solid" else 1.6, name=label)
                self.renderers[i].append((r, label))
        r = self.figures["modes"].quad(left="left", right="right", bottom="bottom", top="top", fill_color="colour",
                                       line_color=COLOURS[i], line_width=1, source=self.mode_sources[i])
        self.renderers[i].append((r, "mode"))

    def _figure(self, title: str, unit: str, height: int = 210) -> Any:
        from bokeh.plotting import figure

        fig = figure(title=title, height=height, sizing_mode="stretch_width", x_range=self.x_range,
                     tools="pan,xwheel_zoom,box_zoom,reset,save", active_scroll="xwheel_zoom",
                     x_axis_label="t [s]", y_axis_label=f"[{unit}]" if unit else "", output_backend="canvas")
        fig.title.text_font_size = "10pt"
        fig.toolbar.logo = None
        return fig

    def layout(self) -> Any:
        """The figures in a grid, two per row, the mode bands across the bottom."""
        from bokeh.layouts import gridplot

        f = self.figures
        return gridplot([[f["speed"], f["torque"]], [f["accel"], f["jerk"]], [f["slip"], f["wsl"]],
                         [f["modes"], None]], sizing_mode="stretch_width", merge_tools=True,
                        toolbar_location="right")

    def update(self, runs: Sequence[Any]) -> None:
        """Draw the runs, one slot each; empty the unused slots.

        Parameters
        ----------
        runs : sequence of StrategyRun
            The view's runs (at most ``slots``).
        """
        from .results import mode_segments

        for i in range(self.slots):
            if i < len(runs):
                self._ensure(i)
                run = runs[i]
                cols = {k: np.asarray(v, dtype=float) for k, v in run.columns.items()}
                self.sources[i].data = cols
                t = cols["t_s"]
                Ts = float(t[1] - t[0]) if len(t) > 1 else 0.01
                seg = mode_segments(t, cols["mode"], Ts)
                n = len(seg["mode"])
                top = float(len(runs) - i)
                bands = {
                    **seg, "bottom": [top - 0.9] * n, "top": [top - 0.1] * n,
                    "colour": [MODE_COLOURS.get(int(m), "#eeeeee") for m in seg["mode"]],
                    "mode": [MODE_NAMES.get(int(m), str(m)) for m in seg["mode"]], "strategy": [run.controller] * n}
                if bands != self._bands[i]:
                    self.mode_sources[i].data = bands
                    self._bands[i] = bands
                for r, label in self.renderers[i]:  # set only what changed: every change is sent to the page
                    if r.name != f"{run.controller} {label}":
                        r.name = f"{run.controller} {label}"
                    if not r.visible:
                        r.visible = True
            elif self.renderers[i] and self.renderers[i][0][0].visible:
                self.sources[i].data = _empty()
                self.mode_sources[i].data = {k: [] for k in self.mode_sources[i].data}
                self._bands[i] = None
                for r, _ in self.renderers[i]:
                    r.visible = False


class HistogramFigures:
    """The Monte Carlo histograms: max |jerk| with the limits, and W_sl; one colour per strategy slot."""

    def __init__(self) -> None:
        from bokeh.models import ColumnDataSource, HoverTool, Span
        from bokeh.plotting import figure

        self.figures = {}
        self.sources = {}
        for key, title, unit in (("jerk", "Monte Carlo: max |jerk| per draw", "m/s^3"),
                                 ("wsl", "Monte Carlo: clutch friction work W_sl per draw", "J")):
            fig = figure(title=title, height=220, sizing_mode="stretch_width", tools="pan,box_zoom,reset,save",
                         x_axis_label=f"[{unit}]", y_axis_label="draws")
            fig.toolbar.logo = None
            fig.title.text_font_size = "10pt"
            src = ColumnDataSource({"left": [], "right": [], "count": [], "colour": []}, name=f"ms-hist-{key}")
            fig.quad(left="left", right="right", bottom=0, top="count", fill_color="colour", line_color="white",
                     fill_alpha=0.8, source=src)
            fig.add_tools(HoverTool(tooltips=[("from", f"@left{{0.000}} {unit}"), ("to", f"@right{{0.000}} {unit}"),
                                              ("draws", "@count")]))
            self.figures[key], self.sources[key] = fig, src
        for lim, colour in ((10.0, "#ff7f0e"), (17.64, "#8c1d1d")):
            self.figures["jerk"].add_layout(Span(location=lim, dimension="height", line_color=colour,
                                                 line_dash="dashed", line_width=1.5))

    def update(self, jerk: np.ndarray, wsl: np.ndarray, slot: int = 0, bins: int = 30) -> None:
        """Draw the histograms of one Monte Carlo.

        Parameters
        ----------
        jerk, wsl : ndarray
            Max |jerk| (m/s^3) and W_sl (J) per draw (NaN: a draw without the value).
        slot : int
            The strategy's slot (its colour).
        bins : int
            Number of bins.
        """
        for key, x in (("jerk", jerk), ("wsl", wsl)):
            x = np.asarray(x, dtype=float)
            x = x[np.isfinite(x)]
            if x.size == 0:
                self.sources[key].data = {"left": [], "right": [], "count": [], "colour": []}
                continue
            lo, hi = float(x.min()), float(x.max())
            if hi <= lo:
                lo, hi = lo - 0.5 * max(abs(lo), 1e-6), hi + 0.5 * max(abs(hi), 1e-6)
            counts, edges = np.histogram(x, bins=bins, range=(lo, hi))
            self.sources[key].data = {"left": edges[:-1], "right": edges[1:], "count": counts.astype(float),
                                      "colour": [COLOURS[slot % len(COLOURS)]] * len(counts)}

    def layout(self) -> Any:
        """Both histograms side by side."""
        from bokeh.layouts import row

        return row(self.figures["jerk"], self.figures["wsl"], sizing_mode="stretch_width")
