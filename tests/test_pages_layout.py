"""The pages as a reader sees them: laid out by headless Chromium at two widths, figures checked for their legends.

Each page is loaded at 1280 and at 800 CSS pixels with a script that measures the layout: the page is never wider
than the window, a table wider than the page scrolls inside its own box, the leaderboard's tables fit a desktop
window, no number cell breaks over two lines, and no word of a command line (``--set``) breaks.  A screenshot of
each is written beside the page (``*.png``), for a person to look at.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import modeshift

HERE = Path(__file__).resolve().parent
DEFAULTS = HERE / "data" / "bench-tuned-defaults.toml"

_LAYOUT = """
<script>
window.addEventListener('load', function () {
  function lines(el) {
    var r = document.createRange(); r.selectNodeContents(el);
    var tops = Array.prototype.map.call(r.getClientRects(), function (x) { return x.width > 0 ? x.top : null; })
      .filter(function (x) { return x !== null; }).sort(function (a, b) { return a - b; });
    var n = tops.length ? 1 : 0;
    for (var i = 1; i < tops.length; i++) { if (tops[i] - tops[i - 1] > 6) n++; }
    return n;
  }
  var res = {page: document.documentElement.scrollWidth, window: document.documentElement.clientWidth,
             numbers: 0, wrapped: [], tokens: 0, broken: [], wider: [], unboxed: []};
  document.querySelectorAll('td:not(.l)').forEach(function (td) {
    if (!td.textContent.trim()) return;
    res.numbers++;
    if (lines(td) > 1) res.wrapped.push(td.textContent.trim());
  });
  document.querySelectorAll('code.cmd .tok').forEach(function (s) {
    res.tokens++;
    if (lines(s) > 1) res.broken.push(s.textContent);
  });
  var body = document.body.getBoundingClientRect();
  document.querySelectorAll('table').forEach(function (t) {
    var r = t.getBoundingClientRect();
    if (r.right <= body.right + 1) return;
    res.wider.push(t.id || '?');
    var box = t.parentElement;
    if (!(box && getComputedStyle(box).overflowX === 'auto' && box.getBoundingClientRect().right <= body.right + 1))
      res.unboxed.push(t.id || '?');
  });
  var out = document.createElement('pre'); out.id = 'layout-check';
  out.textContent = 'LAYOUT=' + JSON.stringify(res);
  document.body.appendChild(out);
});
</script>
"""


def _chromium() -> str:
    for name in ("/usr/bin/chromium", "chromium", "chromium-browser"):
        p = shutil.which(name)
        if p:
            return p
    pytest.skip("headless Chromium not installed (Debian package 'chromium')")


def layout(page: Path, width: int, tmp: Path) -> dict:
    """Chromium's layout of ``page`` at ``width`` CSS pixels, measured by :data:`_LAYOUT`; a screenshot beside it."""
    exe = _chromium()
    check = page.with_name(f"{page.stem}-check-{width}.html")
    check.write_text(page.read_text(encoding="utf-8").replace("</body>", _LAYOUT + "</body>"), encoding="utf-8")
    base = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--hide-scrollbars",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            f"--user-data-dir={tmp / 'profile'}", f"--window-size={width},4000", "--virtual-time-budget=10000"]
    p = subprocess.run([*base, "--dump-dom", check.as_uri()], capture_output=True, text=True, timeout=120)
    m = re.search(r"LAYOUT=(\{.*?\})\s*</pre>", p.stdout)
    assert m, f"no layout from chromium (rc {p.returncode}): {p.stderr[-500:]}"
    subprocess.run([*base, f"--screenshot={page.with_name(f'{page.stem}-{width}.png')}", page.as_uri()],
                   capture_output=True, timeout=120)
    return json.loads(m.group(1).replace("&quot;", '"'))


def _assert_readable(res: dict) -> None:
    assert res["page"] <= res["window"], res  # the page is never wider than the window
    assert res["unboxed"] == [], res  # a wide table scrolls inside its box
    assert res["numbers"] > 0 and res["wrapped"] == [], res["wrapped"][:5]
    assert res["broken"] == [], res["broken"][:5]


@pytest.fixture(scope="module")
def bench_page(tmp_path_factory, bench_v1_nominal_realistic):
    from modeshift.report.bench import write_bench_outputs

    res = bench_v1_nominal_realistic
    out = tmp_path_factory.mktemp("bench") / "out"
    write_bench_outputs(res, out, command="modeshift bench --cases nominal,realistic --set-like-words-stay-whole")
    return out / "leaderboard.html", res


@pytest.fixture(scope="module")
def cycle_run():
    from modeshift.cycle import run_cycle

    sc = modeshift.load_scenario("cycle-car")
    return sc, run_cycle(sc, "synthetic", "paper-mpc", record=True)


@pytest.fixture(scope="module")
def cycle_page(cycle_run, tmp_path_factory):
    from modeshift.report.cycle import write_cycle_report

    sc, res = cycle_run
    return write_cycle_report(res, sc, tmp_path_factory.mktemp("cycle") / "out")


@pytest.mark.parametrize("width", [1280, 800])
def test_leaderboard_page_layout(bench_page, width, tmp_path):
    page, _ = bench_page
    res = layout(page, width, tmp_path)
    _assert_readable(res)
    assert res["tokens"] > 20  # the commands are written word by word
    if width >= 1280:
        assert not {"leaderboard", "leaderboard-more"} & set(res["wider"]), res


@pytest.mark.parametrize("width", [1280, 800])
def test_cycle_page_layout(cycle_page, width, tmp_path):
    _assert_readable(layout(cycle_page, width, tmp_path))


def test_cycle_page_tables_show_labels(cycle_page, cycle_run):
    from modeshift.cycle.labels import CYCLE_LABELS
    from modeshift.report.cycle import TRANSITION_LABELS

    html = cycle_page.read_text(encoding="utf-8")
    _, res = cycle_run
    results = html.split("id='results'")[1].split("</table>")[0]
    firsts = re.findall(r"<tr><td class='l'>(.*?)</td>", results)
    assert len(firsts) == len(res.summary)
    for key, cell in zip(res.summary, firsts, strict=True):
        if key in CYCLE_LABELS:
            assert cell.startswith(CYCLE_LABELS[key].replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;"))
    assert sum(k in CYCLE_LABELS for k in res.summary) >= len(res.summary) - 2
    heads = re.findall(r"<th>(.*?)</th>", html.split("id='transitions'")[1].split("</tr>")[0])
    assert heads and all(h in (TRANSITION_LABELS.get(c, c) for c in res.transitions.columns) for h in heads)
    assert not [h for h in heads if re.fullmatch(r"[a-z0-9_]+_[a-zA-Z0-9]+", h)], heads  # no raw column names


# --- figures: legends beside the axes, the temperature axis on its trace ------------------------------------------


def _captured(monkeypatch):
    from matplotlib.figure import Figure

    figs = []
    real = Figure.savefig

    def savefig(self, *a, **k):
        figs.append(self)
        return real(self, *a, **k)

    monkeypatch.setattr(Figure, "savefig", savefig)
    return figs


def _legends_clear_of_axes(fig) -> list[str]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)  # a closed figure keeps no canvas of its own
    canvas.draw()
    r = canvas.get_renderer()
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]
    assert legends, "a figure without a legend"
    bad = []
    for lg in legends:
        lb = lg.get_window_extent(r)
        for ax in fig.axes:
            if lb.overlaps(ax.get_window_extent(r)):
                bad.append(ax.get_ylabel() or ax.get_title())
    return bad


def test_cycle_figures_keep_legends_off_the_traces_and_fit_the_temperature(cycle_run, monkeypatch, tmp_path):
    from modeshift.report.cycle import cycle_figures

    sc, res = cycle_run
    figs = _captured(monkeypatch)
    limit = float(sc.supervisor.clutch_temp_max_C)
    cycle_figures(res, limit, tmp_path)
    assert len(figs) == 3
    for fig in figs:
        assert _legends_clear_of_axes(fig) == []
    temp = res.trajectory["clutch_temp_C"].to_numpy(dtype=float)
    ax = next(a for a in figs[1].axes if "clutch" in a.get_ylabel())
    lo, hi = ax.get_ylim()
    span = float(np.nanmax(temp) - np.nanmin(temp))
    assert lo <= np.nanmin(temp) and hi >= np.nanmax(temp)
    assert limit - np.nanmax(temp) > 10 * span  # this trace stays far below the limit ...
    assert hi - lo <= max(3 * span, 10.0)  # ... and fills its axis instead of a band at the bottom of 60-250 °C


def test_bench_figures_keep_legends_off_the_traces(bench_page, monkeypatch, tmp_path):
    from modeshift.report.bench import write_bench_outputs

    _, res = bench_page
    figs = _captured(monkeypatch)
    write_bench_outputs(res, tmp_path / "again", command="modeshift bench")
    assert figs
    for fig in figs:
        assert _legends_clear_of_axes(fig) == [], fig.get_suptitle()


def test_temperature_axis_includes_a_limit_the_trace_comes_near():
    from modeshift.report.cycle import temperature_axis

    lo, hi = temperature_axis(np.array([60.0, 230.0]), 250.0)
    assert lo <= 60.0 and hi >= 250.0
    lo, hi = temperature_axis(np.array([60.0, 60.0]), 250.0)
    assert hi - lo >= 5.0 and hi < 250.0
