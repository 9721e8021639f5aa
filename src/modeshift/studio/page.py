"""The studio's page: one per browser session, with its own values, runs and Monte Carlo.

The page only wires widgets to the plain functions of :mod:`.session`,
:mod:`.results`, :mod:`.montecarlo` and :mod:`.takeaway`.  A value the page
sends is read as a ``--set`` value and validated as the command line does; no
value is ever used as a path.
"""

from __future__ import annotations

import asyncio
import html
import io
import time
from typing import Any

from panel.io.document import unlocked

__all__ = ["StudioPage", "make_page", "SLIDER_WAIT_MS"]

_TABLE_CSS = ("<style>table { border-collapse: collapse; font-size: 12px; } "
              "td, th { border-bottom: 1px solid #ddd; padding: 2px 8px; text-align: right; } "
              "td:first-child, th:first-child { text-align: left; font-family: monospace; }</style>")
_ERROR_STYLE = {"color": "#b00020", "font-family": "monospace", "font-size": "13px", "white-space": "pre-wrap"}


SLIDER_WAIT_MS = 5
"""How long the server waits after a slider's move for more moves of it before running the view, ms.

A drag sends a move every frame or so, faster than a view is simulated and sent.  The moves
that arrive while a view is being made are read one right after the other once it is done;
waiting a few milliseconds lets them count as one (the last position), so the page follows the
drag instead of working through a backlog (a drag of 80 moves, one every 8 ms, ended 2.5 to 5.5 s
behind without the wait, 0.13 to 0.25 s behind with it, on a busy 2-core machine).  Panel's
default is 50 ms.
"""


def _widgets() -> tuple[type, type]:
    """The slider and text box of a control, answering at once (Panel waits 50 ms for more changes by default).

    A typed value is one change: it runs at once.  A slider waits :data:`SLIDER_WAIT_MS` for more moves.
    """
    import panel as pn

    global _WIDGETS
    if _WIDGETS is None:
        slider = type("StudioSlider", (pn.widgets.FloatSlider,), {"_debounce": SLIDER_WAIT_MS})
        text = type("StudioText", (pn.widgets.TextInput,), {"_debounce": 0})
        _WIDGETS = (slider, text)
    return _WIDGETS


_WIDGETS: tuple[type, type] | None = None


def _held() -> Any:
    """Hold the session's model changes and send them as one message when the block ends.

    Without it each change (the box's text, each source, the table, the run line) is a message
    of its own, and the browser lays out and repaints the plots after each of them.
    """
    import panel as pn

    return pn.io.hold()


def _table_html(rows: list[list[str]], table_id: str, colours: list[str] | None = None) -> str:
    head, *body = rows
    th = "".join(
        f'<th style="color:{colours[j - 2]}">{html.escape(c)}</th>' if colours and j >= 2 and j - 2 < len(colours)
        else f"<th>{html.escape(c)}</th>" for j, c in enumerate(head))
    trs = "".join(
        f'<tr data-metric="{html.escape(r[0])}">' + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
        for r in body)
    return f'{_TABLE_CSS}<table id="{table_id}"><thead><tr>{th}</tr></thead><tbody>{trs}</tbody></table>'


class StudioPage:
    """One browser session's page.

    Parameters
    ----------
    setup : Setup
        The base scenario and the strategies first drawn.
    """

    def __init__(self, setup: Any):
        import panel as pn

        from ..control import STRATEGIES
        from ..export.emitters import generated_strategies
        from ..scenario import load_scenario
        from .controls import MAX_STRATEGIES, control_specs, groups_of
        from .plots import TraceFigures
        from .takeaway import spread_text

        self.setup = setup
        self.base = load_scenario(setup.scenario)
        self.specs = control_specs(setup.scenario)
        self.controllers = list(setup.controllers)
        self.scenario = self.base
        self.overrides: dict[str, Any] = {}
        self.runs: list[Any] = []
        self.n_runs = 0
        self._syncing = False
        self._mc_running = False
        self._t_recv_epoch: float | None = None  # when the last slider move reached the page's code
        self._moved: str | None = None  # the control whose slider is being moved
        self._completed = False  # the tooltips and the parts under the plots added (complete())

        self.sliders: dict[str, Any] = {}
        self.texts: dict[str, Any] = {}
        self.groups = groups_of(self.specs)
        self.cards: dict[str, Any] = {}
        self.card_column = pn.Column(sizing_mode="stretch_width")
        self.strategy_pick = pn.widgets.MultiChoice(
            label=f"Strategies (up to {MAX_STRATEGIES})", options=list(STRATEGIES), value=list(self.controllers),
            max_items=MAX_STRATEGIES, sizing_mode="stretch_width", css_classes=["ms-strategies"])
        self.strategy_pick.param.watch(self._on_strategies, "value")
        self.error = pn.pane.HTML("", css_classes=["ms-error", "ms-page-error"], visible=False,
                                  sizing_mode="stretch_width", styles=_ERROR_STYLE)
        # fixed sizes: a new view changes their text, not the page's layout (no re-layout on every move)
        self.info = pn.pane.HTML("", css_classes=["ms-info"], height=22, width=900)
        self.metrics = pn.pane.HTML("", css_classes=["ms-table", "ms-metrics"], width=420, height=310)
        self.table1 = pn.pane.HTML("", css_classes=["ms-table", "ms-table1"], width=420, height=220,
                                   visible=self.base.name == "paper-2014")
        self.runline = pn.widgets.TextAreaInput(label="Run line (reproduces the view)", value="", height=90,
                                                disabled=True, sizing_mode="stretch_width",
                                                css_classes=["ms-runline-text"])
        self.copy = pn.widgets.Button(label="Copy run line", color="primary", css_classes=["ms-copy"])
        self.copy.js_on_click(args={"src": self.runline}, code="""
            const text = src.value;
            window.__ms_copied = text;
            if (navigator.clipboard) { navigator.clipboard.writeText(text).catch(() => {}); }
        """)
        gen = [c for c in STRATEGIES if c in generated_strategies()]
        self.export_pick = pn.widgets.Select(label="Strategy to hand out", options=gen,
                                             value=self.controllers[0] if self.controllers[0] in gen else gen[0],
                                             css_classes=["ms-export-pick"])
        self.downloads = [
            pn.widgets.FileDownload(callback=self._scenario_file, filename="studio-scenario.toml",
                                    label="Save scenario TOML", embed=False,
                                    css_classes=["ms-dl-scenario"]),
            pn.widgets.FileDownload(callback=self._sweep_file, filename="studio-sweep.toml",
                                    label="Sweep file about this point", embed=False, css_classes=["ms-dl-sweep"]),
            pn.widgets.FileDownload(callback=self._c_file, filename="controller-c.zip", label="Controller as C",
                                    embed=False, css_classes=["ms-dl-c"]),
            pn.widgets.FileDownload(callback=self._fmu_file, filename="controller.fmu", label="Controller as FMU",
                                    embed=False, css_classes=["ms-dl-fmu"]),
        ]
        self.export_error = pn.pane.HTML("", css_classes=["ms-error", "ms-export-error"], visible=False,
                                         styles=_ERROR_STYLE)
        self.mc_button = pn.widgets.Button(label="Run Monte Carlo (200 draws)", color="success",
                                           css_classes=["ms-mc"])
        self.mc_button.on_click(self._on_monte_carlo)
        self.mc_progress = pn.indicators.Progress(value=0, max=200, visible=False, sizing_mode="stretch_width")
        self.mc_text = pn.pane.HTML(f"<small>Spreads about the current values: {html.escape(spread_text())}. "
                                    "The first strategy drawn is run.</small>", css_classes=["ms-mc-text"],
                                    sizing_mode="stretch_width")
        self.traces = TraceFigures()
        self.hists: Any = None  # made on the first Monte Carlo
        self.hist_column = pn.Column(sizing_mode="stretch_width")
        self._show_groups()
        self.refresh()

        from .results import table1_rows

        self.table1.object = ("<b>Table 1 of Sun et al. (the paper's figures)</b>"
                              + _table_html(table1_rows(), "ms-table1"))
        sidebar = pn.Column(
            pn.pane.HTML(f"<h3 style='margin:4px 0'>modeshift studio</h3><small>base scenario "
                         f"<code>{html.escape(setup.scenario)}</code>; each control: slider, or type any value "
                         "and press Enter (hover the <b>?</b> for unit, range, default, provenance)</small>"),
            self.strategy_pick, self.card_column, width=430, scroll=True, height=1000)
        self.below = pn.Column(sizing_mode="stretch_width")  # filled by complete(), after the first paint
        main = pn.Column(
            self.error, self.info,
            pn.Row(pn.pane.Bokeh(self.traces.layout(), sizing_mode="stretch_width"),
                   pn.Column(self.metrics, self.table1, width=430), sizing_mode="stretch_width"),
            self.below, sizing_mode="stretch_width")
        self.view = pn.Row(sidebar, main, sizing_mode="stretch_width")

    def _below_first_screen(self) -> list[Any]:
        """The run line, the take-away and the Monte Carlo: the parts of the page under its plots."""
        import panel as pn

        return [
            pn.Row(pn.Column(self.runline, self.copy, sizing_mode="stretch_width"),
                   pn.Column(self.export_pick, pn.Row(*self.downloads[:2]), pn.Row(*self.downloads[2:]),
                             self.export_error, width=460), sizing_mode="stretch_width"),
            pn.Column(pn.Row(self.mc_button, self.mc_text, sizing_mode="stretch_width"), self.mc_progress,
                      self.hist_column, sizing_mode="stretch_width")]

    def complete(self, doc: Any = None) -> None:
        """Add the boxes' tooltips and the parts under the plots (once): called once the first screen is drawn.

        The first document the browser builds is then the controls, the plots and the metrics
        only; the rest comes as one change after the first paint.  The controls of a group
        first shown later are made with their tooltips.

        Parameters
        ----------
        doc : bokeh.document.Document, optional
            The session's document: its set of models is computed once, at the end, instead of
            after each tooltip and part added (each time over the whole page).
        """
        import contextlib

        if self._completed:
            return
        self._completed = True
        once = doc.models.freeze() if doc is not None else contextlib.nullcontext()
        with _held(), once:  # one message; the document's models found once
            for s in self.specs:  # the boxes' tooltips (the "?"): Bokeh models of their own
                if s.key in self.texts:
                    self.texts[s.key].description = s.tooltip
            self.below.extend(self._below_first_screen())

    # -- values ---------------------------------------------------------------------------------------
    def _on_slider(self, spec: Any, position: float) -> None:
        from .controls import format_value, slider_to_value

        if self._syncing:
            return
        self._t_recv_epoch = time.time()
        self._moved = spec.key  # its slider stays where the user put it (not sent back rounded)
        try:
            with _held():  # the box's new text, the run and the redraw go to the browser as one message
                self.texts[spec.key].value = format_value(slider_to_value(spec, position))
        finally:
            self._moved = None

    def _on_strategies(self, event: Any) -> None:
        self.controllers = list(event.new)
        self._show_groups()
        self.refresh()

    def _show_groups(self) -> None:
        """Show the main values and the gains of the strategies drawn (a group's controls are made on first use)."""
        for title, owners, specs in self.groups:
            wanted = not owners or any(c in self.controllers for c in owners)
            if wanted and title not in self.cards:
                self.cards[title] = self._card(title, specs)
                self.card_column.append(self.cards[title])
            if title in self.cards:
                self.cards[title].visible = wanted

    def _card(self, title: str, specs: list[Any]) -> Any:
        import panel as pn

        from .controls import format_value, value_to_slider

        rows = []
        slider_type, text_type = _widgets()
        for s in specs:
            css = "ms-" + s.key.replace(".", "-")
            slider = slider_type(
                label=s.key + (" (log slider)" if s.log else ""), start=s.slider_start, end=s.slider_end, step=s.step,
                value=value_to_slider(s, s.value), show_value=False,
                css_classes=[css + "-slider"], sizing_mode="stretch_width", margin=(2, 5))
            text = text_type(label=f"[{s.unit}]" if s.unit not in ("", "-") else "value",
                                        value=format_value(s.value), width=120, css_classes=[css + "-text"],
                                        description=s.tooltip if self._completed else None, margin=(2, 5))
            slider.param.watch(lambda ev, spec=s: self._on_slider(spec, ev.new), "value")
            text.param.watch(lambda ev: self.refresh(), "value")
            self.sliders[s.key], self.texts[s.key] = slider, text
            rows.append(pn.Row(slider, text, sizing_mode="stretch_width"))
        head = pn.pane.HTML(f"<b>{html.escape(title)}</b>", margin=(4, 5, 0, 5))
        return pn.Column(head, *rows, sizing_mode="stretch_width", margin=(4, 2),
                         styles={"border": "1px solid #ddd", "border-radius": "4px"})

    def refresh(self) -> None:
        """Read every control, validate as ``modeshift run --set`` does, run and redraw; or show the error."""
        with _held():
            self._refresh()

    def _refresh(self) -> None:
        from ..errors import InputError
        from .controls import value_to_slider
        from .results import metrics_table, run_view
        from .session import check_strategies, error_line, overrides_from_texts, run_lines, scenario_for

        t_start_epoch = time.time()
        t_recv_epoch, self._t_recv_epoch = self._t_recv_epoch or t_start_epoch, None
        texts = {k: w.value for k, w in self.texts.items()}
        try:
            controllers = check_strategies(self.controllers, "strategies")
            overrides = overrides_from_texts(self.base, texts)
            scenario = scenario_for(self.setup, overrides)
        except InputError as exc:
            self._set_valid(False, error_line(exc))
            return
        t0 = time.perf_counter()
        runs = run_view(scenario, controllers)
        ms = 1e3 * (time.perf_counter() - t0)
        t_sim_epoch = time.time()
        self.scenario, self.overrides, self.runs = scenario, overrides, runs
        self.n_runs += 1
        self._syncing = True
        try:
            for s in self.specs:  # a typed value moves its slider (an unchanged position sends nothing)
                if s.key in self.sliders and s.key != self._moved:
                    self.sliders[s.key].value = value_to_slider(s, float(scenario.get(s.key)))
        finally:
            self._syncing = False
        with unlocked():  # the figures' sources are Bokeh models, changed directly: send the changes
            self.traces.update(runs)
        from .plots import COLOURS

        self.metrics.object = "<b>Metrics</b>" + _table_html(metrics_table(runs), "ms-metrics", list(COLOURS))
        self.runline.value = "\n".join(run_lines(self.setup, scenario, overrides, controllers))
        key = ", ".join(f"<b style='color:{COLOURS[i]}'>{html.escape(c)}</b>" for i, c in enumerate(controllers))
        stamps = " ".join(f"data-{k}='{1e3 * v:.1f}'" for k, v in (
            ("recv", t_recv_epoch), ("start", t_start_epoch), ("sim", t_sim_epoch), ("done", time.time())))
        self.info.object = (f"<small class='ms-runs' data-runs='{self.n_runs}' {stamps}>{key} &middot; "
                            f"view {self.n_runs}: "
                            f"{len(runs)} strategies simulated in {ms:.0f} ms, page updated in "
                            f"{1e3 * (time.perf_counter() - t0) - ms:.0f} ms; {len(overrides)} values set</small>")
        self._set_valid(True, "")

    def _set_valid(self, ok: bool, message: str) -> None:
        self.error.object = html.escape(message)
        self.error.visible = not ok
        for w in (*self.downloads, self.copy, self.mc_button):
            w.disabled = not ok or (w is self.mc_button and self._mc_running)

    # -- take-away ------------------------------------------------------------------------------------
    def _guard(self, make: Any) -> Any:
        from ..errors import InputError
        from .session import error_line

        try:
            name, blob = make()
        except InputError as exc:
            self.export_error.object = html.escape(error_line(exc))
            self.export_error.visible = True
            return None
        except Exception as exc:  # a build that failed (compiler): say so on the page
            self.export_error.object = html.escape(f"failed: {type(exc).__name__}: {str(exc).splitlines()[0]}")
            self.export_error.visible = True
            return None
        self.export_error.visible = False
        return name, io.BytesIO(blob)

    def _download(self, index: int, make: Any) -> Any:
        out = self._guard(make)
        if out is None:
            return io.BytesIO(b"")
        name, buf = out
        self.downloads[index].filename = name
        return buf

    def _scenario_file(self) -> Any:
        from .takeaway import scenario_toml

        return self._download(0, lambda: ("studio-scenario.toml", scenario_toml(
            self.setup.scenario, self.scenario, self.overrides).encode()))

    def _sweep_file(self) -> Any:
        from .takeaway import sweep_document, sweep_toml

        return self._download(1, lambda: ("studio-sweep.toml", sweep_toml(sweep_document(
            self.setup.scenario, self.scenario, self.overrides, self.controllers[0])).encode()))

    def _c_file(self) -> Any:
        from .takeaway import controller_c_zip

        return self._download(2, lambda: controller_c_zip(self.scenario, self.export_pick.value))

    def _fmu_file(self) -> Any:
        from .takeaway import controller_fmu

        return self._download(3, lambda: controller_fmu(self.scenario, self.export_pick.value))

    # -- Monte Carlo ----------------------------------------------------------------------------------
    async def _on_monte_carlo(self, event: Any) -> None:
        from .montecarlo import MC_CHUNK, plan_monte_carlo, run_chunk, summarize

        if self._mc_running:
            return
        controller = self.controllers[0]
        plan = plan_monte_carlo(self.setup.scenario, self.scenario, self.overrides, controller)
        self._mc_running = True
        self.mc_button.disabled = True
        self.mc_progress.max, self.mc_progress.value, self.mc_progress.visible = plan.size, 0, True
        loop = asyncio.get_running_loop()
        parts = []
        try:
            for start in range(0, plan.size, MC_CHUNK):
                stop = min(start + MC_CHUNK, plan.size)
                parts.append(await loop.run_in_executor(None, run_chunk, plan, start, stop))
                self.mc_progress.value = stop
            summary = summarize(controller, parts)
            if self.hists is None:
                import panel as pn

                from .plots import HistogramFigures

                self.hists = HistogramFigures()
                self.hist_column.append(pn.pane.Bokeh(self.hists.layout(), sizing_mode="stretch_width"))
            with unlocked():
                self.hists.update(summary.jerk, summary.W_sl, 0)
            self.mc_text.object = "<div class='ms-mc-summary'>" + "<br>".join(
                html.escape(x) for x in summary.lines()) + "</div>"
        finally:
            self._mc_running = False
            self.mc_button.disabled = False
            self.mc_progress.visible = False


def make_page(setup: Any, complete: bool = True) -> Any:
    """A fresh page for one browser session (its own values, runs and Monte Carlo).

    Parameters
    ----------
    setup : Setup
        The base scenario and the strategies first drawn.
    complete : bool
        Return the whole page's layout (True), or the :class:`StudioPage` whose layout
        (``.view``) holds only the first screen until :meth:`StudioPage.complete` is called.
    """
    page = StudioPage(setup)
    if complete:
        page.complete()
        return page.view
    return page
