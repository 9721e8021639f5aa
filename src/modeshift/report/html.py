"""One self-contained HTML page: tables, figures (embedded PNG), provenance, versions.

The page needs no network: every figure is embedded as a base64 PNG data URI
(the SVG beside it is linked for print quality), the style sheet is inline and
there is no script.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..experiments import ExperimentResult
from ..fileio import write_text
from ..metrics import METRIC_KEYS
from ..scenario import Scenario, field_specs
from .figures import CONTROLLER_LABELS, FigureFile

__all__ = ["write_html", "METRIC_LABELS", "value_text", "cmd_html", "CSS"]

METRIC_LABELS: dict[str, str] = {
    "transition_duration_s": "Mode transition duration (s)",
    "slip_start_s": "Slipping starts at (s)",
    "lock_time_s": "Lock-up at (s)",
    "slip_duration_s": "Slipping friction duration (s)",
    "max_abs_jerk_m_s3": "Max |jerk| in the transition (m/s³)",
    "max_abs_jerk_horizon_m_s3": "Max |jerk| over the run (m/s³)",
    "accel_min_m_s2": "Acceleration, min (m/s²)",
    "accel_max_m_s2": "Acceleration, max (m/s²)",
    "clutch_friction_work_J": "Clutch friction work W_sl (J)",
}
"""Human names of the metric keys."""

_CSS = """
body{font-family:Georgia,'DejaVu Serif',serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;
line-height:1.45}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:1px solid #bbb;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.8em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right}th{background:#f0f0f0}
td.l,th.l{text-align:left}tr.fail td{background:#fff1f0}td.ok{color:#16702e}td.bad{color:#b3261e;font-weight:bold}
figure{margin:1.5em 0;text-align:center}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.9em;color:#444}code,pre{background:#f6f6f6;padding:.1em .3em;font-size:.9em}
.note{color:#555;font-size:.9em}div.wrap{overflow-x:auto;max-width:100%}
td{white-space:nowrap}td.l{white-space:normal}th{white-space:normal;vertical-align:bottom}
code.cmd .tok,.num{white-space:nowrap}span.key{font-size:.85em;color:#555}
img{max-width:100%;height:auto}
"""
"""Shared by the report, the leaderboard and the cycle pages: numbers never wrap (a cell of digits stays one
line; a table wider than the page scrolls inside its box), text cells wrap at spaces, a command wraps only
between its words (``--set`` stays whole)."""


def cmd_html(command: str) -> str:
    """A shell command as HTML that wraps only at its spaces: each word a no-wrap span (copies as typed).

    Parameters
    ----------
    command : str
        The command line.

    Examples
    --------
    >>> cmd_html("run --set a=1").split(" ")
    ['<code', 'class="cmd"><span', 'class="tok">run</span>', '<span', 'class="tok">--set</span>', '<span', \
'class="tok">a=1</span></code>']
    """
    return '<code class="cmd">' + " ".join(f'<span class="tok">{_e(w)}</span>' for w in command.split(" ")) + "</code>"


CSS = _CSS


def _e(s: Any) -> str:
    return html.escape(str(s), quote=True)


def _num(v: Any, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        if v != 0 and (abs(v) >= 1e4 or abs(v) < 1e-3):
            return f"{v:.3e}"
        return f"{v:.{nd}f}"
    return _e(v)


def _table(
    head: Sequence[str],
    rows: Sequence[Sequence[str]],
    attrs: str = "",
    left: int = 1,
    row_classes: Sequence[str] | None = None,
) -> str:
    out = [f"<div class='wrap'><table{attrs}><thead><tr>"]
    out += [f'<th class="l">{_e(h)}</th>' if i < left else f"<th>{_e(h)}</th>" for i, h in enumerate(head)]
    out.append("</tr></thead><tbody>")
    for n, r in enumerate(rows):
        cls = f' class="{row_classes[n]}"' if row_classes and row_classes[n] else ""
        out.append(
            f"<tr{cls}>"
            + "".join(
                (c if c.startswith("<td") else (f'<td class="l">{c}</td>' if i < left else f"<td>{c}</td>"))
                for i, c in enumerate(r)
            )
            + "</tr>"
        )
    out.append("</tbody></table></div>")
    return "".join(out)


def _table1_html(res: ExperimentResult, tolerance: Mapping[str, Mapping[str, tuple[str, float]]]) -> str:
    by_c = {r["controller"]: r for r in res.rows}
    cs = [c for c in ("paper-mpc", "baseline") if c in by_c] or list(by_c)
    head = ["Index"]
    for c in cs:
        name = CONTROLLER_LABELS.get(c, c)
        head += [f"{name}: paper", "modeshift", "deviation", "within tolerance"]
    rows, classes = [], []
    for k in METRIC_KEYS:
        if not any(f"paper_{k}" in by_c[c] for c in cs):
            continue
        row = [_e(METRIC_LABELS[k])]
        failed = False
        for c in cs:
            r = by_c[c]
            p, o = r.get(f"paper_{k}"), r.get(k)
            if p is None:
                row += ["–", _num(o), "–", "–"]
                continue
            dev = None if o is None else o - p
            rel = "" if (dev is None or p == 0) else f" ({100 * dev / abs(p):+.1f} %)"
            tol = tolerance.get(c, {}).get(k)
            if tol is None:
                verdict = "–"
            else:
                kind, size = tol
                ok = dev is not None and (abs(dev) <= size * abs(p) if kind == "rel" else abs(dev) <= size)
                failed |= not ok
                lim = f"±{100 * size:.0f} %" if kind == "rel" else f"±{size:g}"
                verdict = f'<td class="{"ok" if ok else "bad"}">{"yes" if ok else "NO"} ({lim})</td>'
            row += [_num(p), _num(o), (_num(dev) + rel) if dev is not None else "–", verdict]
        rows.append(row)
        classes.append("fail" if failed else "")
    return _table(head, rows, attrs=' id="table1"', row_classes=classes)


SHORT_LABELS: dict[str, str] = {
    "transition_duration_s": "transition (s)",
    "slip_start_s": "slip from (s)",
    "lock_time_s": "lock-up (s)",
    "slip_duration_s": "slipping (s)",
    "max_abs_jerk_m_s3": "max |jerk| (m/s³)",
    "max_abs_jerk_horizon_m_s3": "max |jerk|, whole run (m/s³)",
    "accel_min_m_s2": "accel. min (m/s²)",
    "accel_max_m_s2": "accel. max (m/s²)",
    "clutch_friction_work_J": "W_sl (J)",
}
"""Column heads of the study tables."""


def _study_html(res: ExperimentResult, with_paper: bool = True) -> str:
    exp = res.experiment
    vary = list(exp.vary)
    ref_keys = [k for k in METRIC_KEYS if any(f"paper_{k}" in r for r in res.rows)] if with_paper else []
    head = ["controller", *vary, "status", *[SHORT_LABELS[k] for k in METRIC_KEYS]]
    head += [f"paper: {SHORT_LABELS[k]}" for k in ref_keys]
    rows = []
    for r in res.rows:
        rows.append(
            [
                _e(r["controller"]),
                *[_num(r[k], 4) for k in vary],
                _e(r["status"]),
                *[_num(r[k]) for k in METRIC_KEYS],
                *[_num(r.get(f"paper_{k}")) for k in ref_keys],
            ]
        )
    return _table(head, rows, attrs=f' id="study-{_e(exp.name)}"', left=1)


def _figure_html(f: FigureFile, root: Path) -> str:
    data = base64.b64encode(f.png.read_bytes()).decode("ascii")
    try:
        svg_rel = f.svg.relative_to(root).as_posix()
    except ValueError:
        svg_rel = f.svg.as_posix()
    return (
        f'<figure id="fig{f.number}"><img alt="Figure {f.number}: {_e(f.title)}" '
        f'src="data:image/png;base64,{data}"><figcaption>Figure {f.number}: {_e(f.title)} '
        f'(experiment <code>{_e(f.experiment)}</code>; <a href="{_e(svg_rel)}">SVG</a>)</figcaption></figure>'
    )


def _provenance_html(sc: Scenario) -> str:
    specs = field_specs()
    flat = sc.to_flat()
    rows = []
    order = {"fitted": 0, "assumed": 1, "paper": 2}
    items = []
    for key, why in sc.provenance.items():
        kind = why.split(":", 1)[0].strip() if ":" in why else "other"
        items.append((order.get(kind, 3), key, kind, why))
    for _o, key, kind, why in sorted(items):
        if key not in flat:
            continue
        spec = specs[key]
        reason = why.split(":", 1)[1].strip() if ":" in why else why
        rows.append(
            [f"{_e(spec.doc)} <span class='key'><code>{_e(key)}</code></span>", _e(kind),
             f'<td class="num">{_e(value_text(spec, flat[key]))}</td>', f'<td class="l">{_e(reason)}</td>']
        )
    missing = [k for k in flat if k not in sc.provenance]
    note = ""
    if missing:
        note = f'<p class="note">No recorded source for: {", ".join(_e(k) for k in missing)}.</p>'
    return _table(["quantity", "source", "value used", "reason"], rows, attrs=' id="provenance"', left=2) + note


_NO_UNIT = ("", "-", "1")


def value_text(spec: Any, value: Any) -> str:
    """A scenario value as a reader reads it: switches as on/off, choices as named, counts in words.

    Parameters
    ----------
    spec : FieldSpec
        The value's field (unit, kind).
    value : object
        The value.

    Returns
    -------
    str
        ``"on"``, ``"held"``, ``"1 sample"``, ``"2300 kg"``, ``"0.015"`` (no unit for a ratio).

    Examples
    --------
    >>> from modeshift.scenario import field_specs
    >>> s = field_specs()
    >>> value_text(s["actuators.limits"], False), value_text(s["actuators.engine_delay_samples"], 1)
    ('off', '1 sample')
    >>> value_text(s["vehicle.mass_kg"], 2300.0), value_text(s["road.f_r"], 0.015)
    ('2300 kg', '0.015')
    """
    if spec.boolean or isinstance(value, bool):
        return "on" if value else "off"
    if spec.choices is not None or isinstance(value, str):
        return str(value)
    num = f"{value:g}" if isinstance(value, float) else str(value)
    unit = spec.unit
    if unit in _NO_UNIT:
        return num
    if unit == "samples" and value == 1:
        unit = "sample"
    return f"{num} {unit}"


def write_html(
    path: Path,
    results: Mapping[str, ExperimentResult],
    figures: Sequence[FigureFile],
    *,
    claims: Sequence[tuple[str, str, bool]],
    tolerance: Mapping[str, Mapping[str, tuple[str, float]]],
    versions: Mapping[str, str],
    command: str,
    wall_time_s: float,
    bench_page: str | None = None,
) -> None:
    """Write the report page.

    Parameters
    ----------
    path : Path
        The ``index.html`` to write; figure links are relative to its folder.
    results : mapping of str to ExperimentResult
        The experiments, in the order to show them; ``table1`` (if present) is
        shown side by side with the paper.
    figures : sequence of FigureFile
    claims : sequence of (claim, evidence, holds)
        The paper's claims checked against this run's numbers.
    tolerance : mapping
        Agreement with Table 1 required per controller and metric (``("rel"|"abs", size)``).
    versions : mapping of str to str
    command : str
        The command that made the report.
    wall_time_s : float
        Time the runs and figures took, s.
    bench_page : str, optional
        The benchmark's leaderboard page relative to the report's folder, linked when given.
    """
    root = path.parent
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        "<title>modeshift: reproduction of Sun et al. (2015), section 4</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>Reproduction of section 4 of Sun et al., “A Novel Torque Coordination Control Strategy of a "
        "Single-Shaft Parallel HEV Based on MPC” (Mathematical Problems in Engineering 2015, article 960678)</h1>",
        f"<p>Made by {cmd_html(command)} in {wall_time_s:.1f} s. "
        "Every number below is computed by this run; the paper's numbers are shown beside them where the paper "
        "states them (Table 1). The paper's text states no numbers for the studies of sections 4.2 and 4.3; "
        "the values shown for them are computed here.</p>",
    ]
    if bench_page is not None:
        parts.append(f"<p id='bench-link'>The paper's MPC against the literature's rival strategies on a fixed suite "
                     f"of cases: <a href='{_e(bench_page)}'>the benchmark's leaderboard</a>.</p>")
    if claims:
        parts.append("<h2 id='claims'>The paper's claims, checked against this run</h2>")
        rows = [
            [
                _e(c),
                f'<td class="l">{_e(ev)}</td>',
                f'<td class="{"ok" if ok else "bad"}">{"holds" if ok else "does NOT hold"}</td>',
            ]
            for c, ev, ok in claims
        ]
        parts.append(_table(["claim", "this run", "verdict"], rows, attrs=' id="claims-table"', left=2))
    if "table1" in results:
        t1 = results["table1"]
        parts.append("<h2 id='table1-section'>Table 1 (section 4.1): paper, modeshift, deviation</h2>")
        parts.append(_table1_html(t1, tolerance))
        far = [f"{r['controller']} {METRIC_LABELS[k]}: modeshift {r[k]:.3f}, paper {r[f'paper_{k}']:g}"
               for r in t1.rows for k in METRIC_KEYS
               if r.get(f"paper_{k}") not in (None, 0) and r.get(k) is not None
               and abs(r[k] - r[f"paper_{k}"]) > 0.3 * abs(r[f"paper_{k}"])]
        if far:
            parts.append("<p id='table1-gaps'><b>More than 30 % off the paper:</b> " + _e("; ".join(far))
                         + ". docs/reproduction.md explains each gap and its cause.</p>")
        by_c = {r["controller"]: r for r in t1.rows}
        b_max = by_c.get("baseline", {}).get("paper_accel_max_m_s2")
        m_min = by_c.get("paper-mpc", {}).get("paper_accel_min_m_s2")
        if b_max is not None and m_min is not None and b_max < m_min:
            parts.append(
                "<p class='note' id='accel-max-note'>The baseline's maximum acceleration: both strategies start "
                "from the same acceleration at t = 0 (same demand, same state), so the baseline's maximum cannot "
                f"lie below the MPC's minimum. The paper's {b_max:g} m/s² for the baseline lies below its own "
                f"{m_min:g} m/s² for the MPC, so it cannot be reached under a shared demand.</p>"
            )
        parts.append(
            "<p class='note'>Deviation = modeshift − paper (relative in brackets). 'Within tolerance': the "
            "agreement with Table 1 that modeshift's test suite requires, where one is set (kind and size in "
            "brackets). Red rows miss one.</p>"
        )
    parts.append("<h2 id='studies'>Every study</h2>")
    for name, res in results.items():
        exp = res.experiment
        sec = f"section {exp.section}: " if exp.section else ""
        parts.append(f"<h3 id='{_e(name)}'>{_e(sec + exp.title)} (<code>{_e(name)}</code>)</h3>")
        if exp.vary:
            parts.append(
                "<p>Varied: "
                + ", ".join(
                    f"<code>{_e(k)}</code> = {_e(', '.join(f'{v:g}' for v in vals))}" for k, vals in exp.vary.items()
                )
                + "</p>"
            )
        if name == "table1":
            parts.append("<p class='note'>The paper's values are in <a href='#table1'>Table 1</a> above.</p>")
        elif not any(k.startswith("paper_") for r in res.rows for k in r):
            parts.append("<p class='note'>The paper's numbers for this study: not stated in the paper's text; "
                         "computed here.</p>")
        parts.append(_study_html(res, with_paper=name != "table1"))
    parts.append("<h2 id='figures'>Figures</h2>")
    parts += [_figure_html(f, root) for f in figures]
    first = next(iter(results.values()), None)
    if first is not None:
        sc = first.experiment.scenario
        parts.append(f"<h2 id='values'>Scenario <code>{_e(sc.name)}</code>: fitted, assumed and paper values</h2>")
        parts.append(
            "<p>Values the paper leaves unsaid are either <b>assumed</b> (with the reason) or <b>fitted</b> "
            "(with the fit that produced them); the rest are the paper's.</p>"
        )
        parts.append(_provenance_html(sc))
    parts.append("<h2 id='versions'>Versions</h2>")
    parts.append(
        _table(["package", "version"], [[_e(k), _e(v)] for k, v in versions.items()], attrs=' id="versions-table"')
    )
    parts.append("</body></html>")
    write_text(path, "\n".join(parts) + "\n")
