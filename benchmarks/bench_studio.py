"""Latency of ``modeshift studio`` in a real browser: a slider change to the redrawn plot, and the first load.

For each strategy (paper-mpc, constrained-mpc) a studio is started in a subprocess
(``modeshift studio --no-browser -c NAME``) and driven by headless Chromium through Playwright:

* **first load**: from the start of the process to the page showing its metrics table (the
  first view simulated and drawn);
* **slider to plot**: the ``controller.r_w2`` slider's model is moved in the page (as a drag
  does), and the time is taken in the page from the move until the plot's data source holds
  the new run and two animation frames have passed (the plot redrawn); ``--n`` moves,
  alternating between positions, after ``--warm`` unmeasured ones.  p50 and p95 are printed.

Targets: paper-mpc p50 <= 100 ms and p95 <= 200 ms; the constrained MPC <= 300 ms; first load <= 3 s.

Run: ``.venv/bin/python benchmarks/bench_studio.py [--n 60]`` (about a minute; needs chromium and
playwright; a busy machine shows in the figures).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

SRC = Path(__file__).resolve().parents[1] / "src"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--disable-dev-shm-usage"]

_MOVE = """
async (pos) => {
  const doc = Bokeh.documents[0];
  const all = Array.from(doc._all_models.values());
  const slider = all.find(m => Array.isArray(m.css_classes) && m.css_classes.includes('ms-controller-r_w2-slider'));
  const src = doc.get_model_by_name('ms-traj-0');
  if (!slider || !src) { throw new Error('slider or source not found'); }
  const d0 = src.data;
  const t0 = performance.now();
  slider.value = pos;
  await new Promise((resolve, reject) => {
    const t_end = t0 + 20000;
    function poll() {
      if (src.data !== d0) { requestAnimationFrame(() => requestAnimationFrame(resolve)); }
      else if (performance.now() > t_end) { reject(new Error('no redraw within 20 s')); }
      else { requestAnimationFrame(poll); }
    }
    poll();
  });
  return performance.now() - t0;
}
"""


def _start(controller: str) -> tuple[subprocess.Popen, str, float]:
    env = {**os.environ, "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "modeshift", "studio", "--no-browser", "-c", controller],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    while True:
        line = proc.stdout.readline()
        if not line:
            raise SystemExit(f"the studio did not start: {proc.stderr.read()[-800:]}")
        m = re.search(r"(http://\S+/)", line)
        if m:
            return proc, m.group(1), t0


def measure(controller: str, n: int, warm: int, browser) -> dict[str, float]:
    """First load and slider-to-plot latencies for one strategy.

    Parameters
    ----------
    controller : str
        Strategy drawn.
    n, warm : int
        Measured and unmeasured slider moves.
    browser : playwright Browser
        The headless Chromium.
    """
    proc, url, t_start = _start(controller)
    try:
        t_url = time.perf_counter() - t_start
        page = browser.new_page(viewport={"width": 1600, "height": 1100})
        page.set_default_timeout(60000)
        page.goto(url)
        page.wait_for_selector("#ms-metrics")
        first = time.perf_counter() - t_start
        positions = [0.9, 1.1]  # log10 of r_w2: about 7.9 and 12.6
        lat = []
        for i in range(warm + n):
            ms = page.evaluate(_MOVE, positions[i % 2] + 0.01 * (i % 7))
            if i >= warm:
                lat.append(ms)
        page.close()
        a = np.array(lat)
        return {"url_s": t_url, "first_load_s": first, "p50_ms": float(np.percentile(a, 50)),
                "p95_ms": float(np.percentile(a, 95)), "max_ms": float(a.max()), "n": len(a)}
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()


def main() -> None:
    """Measure and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=60, help="measured slider moves per strategy")
    ap.add_argument("--warm", type=int, default=5, help="unmeasured moves first")
    ap.add_argument("--controllers", nargs="+", default=["paper-mpc", "constrained-mpc"])
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("no chromium on this machine (apt-get install chromium)")
    targets = {"paper-mpc": (100.0, 200.0)}
    load = os.getloadavg()[0]
    print(f"machine: {os.cpu_count()} cores, load average {load:.1f} at the start")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        for c in args.controllers:
            r = measure(c, args.n, args.warm, browser)
            t50, t95 = targets.get(c, (300.0, 300.0))
            print(f"{c:16s} slider -> redrawn plot: p50 {r['p50_ms']:6.1f} ms (target {t50:g}), "
                  f"p95 {r['p95_ms']:6.1f} ms (target {t95:g}), max {r['max_ms']:6.1f} ms over {r['n']} moves; "
                  f"URL printed after {r['url_s']:.2f} s, first load {r['first_load_s']:.2f} s (target 3)")
        browser.close()
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
