"""``modeshift reproduce``: every file is written; the page renders in headless Chromium."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest

from modeshift.experiments import PAPER_EXPERIMENTS
from modeshift.metrics import METRIC_KEYS
from modeshift.paper import TABLE1

VARIED = {
    "sensitivity_rw2": "controller.r_w2",
    "sensitivity_epsilon": "supervisor.epsilon_rad_s",
    "adaptiveness_fr": "road.f_r",
    "adaptiveness_driver": "driver.demand_rate_Nm_s",
}
FIGURES = range(3, 18)


@pytest.fixture(scope="module")
def report(reproduced: tuple[Path, str]) -> Path:
    return reproduced[0]


def test_reproduce_writes_results_csvs_figures_and_page(report: Path) -> None:
    data = json.loads((report / "results.json").read_text())
    assert list(data) == list(PAPER_EXPERIMENTS)
    for name, rows in data.items():
        assert rows, name
        for row in rows:
            assert set(METRIC_KEYS) <= set(row)
            if name in VARIED:
                assert VARIED[name] in row
        with (report / f"{name}.csv").open() as fh:
            assert len(list(csv.DictReader(fh))) == len(rows)
    t1 = {r["controller"]: r for r in data["table1"]}
    for c, ref in TABLE1.items():
        assert all(t1[c][f"paper_{k}"] == v for k, v in ref.items())
    for n in FIGURES:
        pngs = list((report / "figures").glob(f"fig{n:02d}_*.png"))
        svgs = list((report / "figures").glob(f"fig{n:02d}_*.svg"))
        assert len(pngs) >= 1 and len(svgs) == len(pngs), n
        assert pngs[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = (report / "index.html").read_text()
    assert 'id="table1"' in page and "http://" not in page and "https://" not in page
    assert page.count("data:image/png;base64,") == len(FIGURES)
    for key in ("modeshift", "numpy", "scipy", "python"):
        assert f'<td class="l">{key}</td>' in page
    assert "modeshift reproduce --out" in re.sub(r"<[^>]+>", "", page)  # a command's words are no-wrap spans
    assert "assumed" in page and "driver.T_dem0_Nm" in page
    meta = json.loads((report / "meta.json").read_text())
    assert meta["claims"] and all("holds" in c for c in meta["claims"])


_CHECK = """
<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); });
  var t1 = document.getElementById('table1');
  var out = document.createElement('pre');
  out.id = 'modeshift-check';
  out.textContent = 'IMAGES=' + imgs.length + ' BROKEN=' + bad.length +
    ' TABLE1ROWS=' + (t1 ? t1.tBodies[0].rows.length : -1) +
    ' WIDTH=' + document.body.scrollWidth;
  document.body.appendChild(out);
});
</script>
"""


def test_page_renders_in_headless_chromium(report: Path, render_dom) -> None:
    page = (report / "index.html").read_text()
    check = report / "check.html"  # beside the page, so relative links resolve the same way
    check.write_text(page.replace("</body>", _CHECK + "</body>"))
    stdout, stderr, rc = render_dom(check)
    m = re.search(r"IMAGES=(\d+) BROKEN=(\d+) TABLE1ROWS=(-?\d+)", stdout)
    assert m, f"no check output from chromium (rc {rc}): {stderr[-500:]}"
    images, broken, rows = map(int, m.groups())
    assert images == len(FIGURES)
    assert broken == 0
    assert rows >= 7  # every Table 1 index the paper states
    assert "Table 1" in stdout and "397.960" in stdout


_MAKING_WORDS = ("issue", "foundation", "withheld", "our copy", "review", "ticket", "helper")


def _page_text(page: str) -> str:
    import html

    text = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", page)
    return html.unescape(re.sub(r"<[^>]+>", " ", text))


def test_page_speaks_of_the_vehicle_not_of_how_modeshift_was_made(report: Path) -> None:
    page = (report / "index.html").read_text(encoding="utf-8")
    text = _page_text(page)
    low = text.lower()
    for word in _MAKING_WORDS:
        assert word not in low, (word, low[max(0, low.find(word) - 80) : low.find(word) + 80])
    shown = {int(n) for n in re.findall(r'<figure id="fig(\d+)"', page)}
    assert shown == set(FIGURES)
    for sentence in re.split(r"(?<=[.;:])\s", text):
        if "missing" in sentence.lower():
            named = {int(n) for n in re.findall(r"Fig(?:ure|\.)\s*(\d+)", sentence)}
            assert not named & shown, f"claims a figure that is there is missing: {sentence!r}"
    # the paper was published in 2015; 2014 survives only in the scenario name paper-2014
    assert "2014" not in text.replace("paper-2014", "")
    assert "2015" in page[: page.index("</h1>")]
    assert "not stated in the paper's text; computed here" in text
    assert "cannot be reached under a shared demand" in text
