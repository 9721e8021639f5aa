"""Latency of ``modeshift studio`` in a real browser: a slider change to the redrawn plot, and the first load.

For each strategy (paper-mpc, constrained-mpc) a studio is started in a subprocess
(``modeshift studio --no-browser -c NAME``) and driven by headless Chromium through Playwright:

* **first load**: from the start of the process to the page showing its metrics table and its
  plots painted with the first view (BokehJS's document idle: every root drawn once), split into
  the server's start (until it prints its address), the page's head (its first bytes: the browser's
  page opened, the page asked for and its answer begun), the rest of the page (the studio sends the
  head with the scripts at once and the rest once its server is made), the scripts still to run after
  the page's end, and the browser building and drawing the page (``page built``: from the scripts run,
  the session's document pulled over the websocket, built and painted).  The time the page is drawn is
  taken in the page, at the first frame where it is (``_FIRST_DRAWN``); the time the benchmark sees it
  is printed too: it comes later, and later still when the page is by then busy with the parts sent
  under the plots once the first screen is drawn;
* **slider to plot**: the ``controller.r_w2`` slider's model is moved in the page (as a drag
  does), and the time is taken in the page from the move until the plot's data source holds
  the new run and two animation frames have passed (the plot redrawn); ``--n`` moves,
  alternating between positions, after ``--warm`` unmeasured ones.  p50 and p95 are printed,
  and the median of each part of a move:

  - ``to server``: the move sent, received and handed to the page's code (browser clock to
    server clock, both the machine's wall clock);
  - ``simulate``: the strategies simulated (the server's timestamps on the view line);
  - ``server prep``: the curves, the table and the run line put into the page's models;
  - ``to browser``: the changes serialised, sent, and the patch's first frame received in the page;
  - ``apply``: from then until its last frame is handled (the patch decoded and applied to the
    page's models, the text panes redrawn);
  - ``render``: from then until the plot is redrawn (Bokeh's paint, style and layout).

  The browser's own counters (Chrome's ``Performance.getMetrics``) give the script, style and
  layout time per move and how many times styles and layout were computed again; the bytes the
  page received per move are counted too;
* **drag**: 80 moves of the slider, one every 8 ms (faster than a view is made), and the time from
  the last move until the page shows its value and has redrawn (median of 3 drags).

Targets: paper-mpc p50 <= 100 ms and p95 <= 200 ms; the constrained MPC <= 300 ms; first load <= 3 s.

Run: ``.venv/bin/python benchmarks/bench_studio.py [--n 60] [--before OTHER/src]`` (about a minute;
needs chromium and playwright; a busy machine shows in the figures).  ``--before`` measures another
checkout's ``src`` folder too, each strategy there just before here, so both see the same load.
``--loads K`` measures only the first load, K times per strategy (with ``--before``: alternating between
the checkouts), and prints the medians.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from modeshift.studio.probes import DRAG_JS

SRC = Path(__file__).resolve().parents[1] / "src"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--disable-dev-shm-usage"]

# installed before the page's scripts: timestamps of each websocket message's arrival and of the end of its
# handler (Bokeh applies a patch inside the handler), and the bytes received
_WS_PROBE = """
(() => {
  const log = window.__ms_ws = {frames: [], bytes: 0};
  const desc = Object.getOwnPropertyDescriptor(WebSocket.prototype, 'onmessage');
  Object.defineProperty(WebSocket.prototype, 'onmessage', {
    configurable: true,
    get() { return desc.get.call(this); },
    set(handler) {
      desc.set.call(this, handler == null ? handler : function (ev) {
        const t_in = performance.now();
        const d = ev.data;
        log.bytes += typeof d === 'string' ? d.length : (d.byteLength || d.size || 0);
        const head = typeof d === 'string' && d.startsWith('{"msgid"') && d.includes('"PATCH-DOC"');
        try { return handler.call(this, ev); }
        finally { log.frames.push([t_in, performance.now(), head]); }
      });
    },
  });
})();
"""

_MOVE = """
async (pos) => {
  const doc = Bokeh.documents[0];
  const all = Array.from(doc._all_models.values());
  const slider = all.find(m => Array.isArray(m.css_classes) && m.css_classes.includes('ms-controller-r_w2-slider'));
  const src = doc.get_model_by_name('ms-traj-0');
  if (!slider || !src) { throw new Error('slider or source not found'); }
  const ws = window.__ms_ws;
  const n_frames = ws ? ws.frames.length : 0, bytes0 = ws ? ws.bytes : 0;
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
  const t_end = performance.now();
  const out = {total: t_end - t0, origin: performance.timeOrigin, t0: t0, t_end: t_end};
  if (ws) {
    const fr = ws.frames.slice(n_frames);
    out.frames = fr;
    out.bytes = ws.bytes - bytes0;
  }
  const find = (root) => {
    const hit = root.querySelector('.ms-runs');
    if (hit) { return hit; }
    for (const e of root.querySelectorAll('*')) {
      if (e.shadowRoot) { const h = find(e.shadowRoot); if (h) { return h; } }
    }
    return null;
  };
  const info = find(document);
  if (info) { out.server = Object.fromEntries(['recv', 'start', 'sim', 'done'].map(k => [k, +info.dataset[k]])); }
  return out;
}
"""

_DRAG = DRAG_JS

_DRAWN = "() => Bokeh.documents.length > 0 && Bokeh.documents[0].is_idle"
"""The page drawn: every root's view has painted once (BokehJS's document idle), the plots with the first view."""

_FIRST_DRAWN = """
(() => {
  const poll = () => {
    const B = window.Bokeh;
    const d = B && B.documents && B.documents.length > 0 ? B.documents[0] : null;
    if (d && d.roots().length > 0 && d.is_idle) { window.__ms_drawn = performance.timeOrigin + performance.now(); }
    else { requestAnimationFrame(poll); }
  };
  requestAnimationFrame(poll);
})();
"""
"""Installed before the page's scripts: the page's wall clock (ms) at the first frame where the document is drawn
(:data:`_DRAWN`), taken in the page itself.  The benchmark sees the page drawn later, after its own round trips,
and later still when the page's main thread is by then busy with the next message (the parts under the plots,
sent once the first screen is drawn): the first load is this time, not the benchmark's."""

_LOAD = """
() => {
  const nav = performance.getEntriesByType('navigation')[0];
  return {response_start: nav.responseStart, response_end: nav.responseEnd,
          dom_content_loaded: nav.domContentLoadedEventEnd,
          load: nav.loadEventEnd, now: performance.now()};
}
"""

_PARTS = ("to server", "simulate", "server prep", "to browser", "apply", "render")
_COUNTERS = ("ScriptDuration", "RecalcStyleDuration", "LayoutDuration", "TaskDuration", "RecalcStyleCount",
             "LayoutCount")


def _r_w2_text(position: float) -> str:
    """The text the ``controller.r_w2`` box shows for a slider position (the studio's own rule)."""
    sys.path.insert(0, str(SRC))
    from modeshift.studio.controls import control_specs, format_value, slider_to_value

    spec = next(c for c in control_specs("paper-2014", ["paper-mpc"]) if c.key == "controller.r_w2")
    return format_value(slider_to_value(spec, position))


def _start(controller: str, src: Path = SRC) -> tuple[subprocess.Popen, str, float]:
    env = {**os.environ, "PYTHONPATH": str(src) + os.pathsep + os.environ.get("PYTHONPATH", "")}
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


def clock_offset_ms(page) -> float:
    """The page's wall clock (``performance.timeOrigin + performance.now()``) minus Python's ``time.time()``, ms.

    The smallest of several round trips is kept; its half is the error.

    Parameters
    ----------
    page : playwright Page
        The page.
    """
    best = (math.inf, 0.0)
    for _ in range(15):
        a = time.time()
        js = page.evaluate("() => performance.timeOrigin + performance.now()")
        b = time.time()
        best = min(best, (b - a, js - 500.0 * (a + b)))
    return best[1]


def parts_of(move: dict, offset_ms: float = 0.0) -> dict[str, float] | None:
    """A move's time split into its parts (ms), from the page's and the server's timestamps.

    Parameters
    ----------
    move : dict
        What the page's probe returned for one move.
    offset_ms : float
        The page's clock minus the server's (:func:`clock_offset_ms`).

    Returns
    -------
    dict or None
        One entry per part (``_PARTS``); None when the timestamps are missing.
    """
    srv, frames = move.get("server"), move.get("frames")
    if not srv or not frames or not all(np.isfinite(v) for v in srv.values()):
        return None
    origin = move["origin"] - offset_ms
    start, sim, done = (srv[k] - origin for k in ("start", "sim", "done"))  # on the page's clock, ms
    heads = [i for i, f in enumerate(frames) if f[2]]  # the first frame of each document patch
    if not heads:
        return None
    first = heads[0]
    last = (heads[1] if len(heads) > 1 else len(frames)) - 1  # its last buffer: the patch is applied after it
    arrive, applied = frames[first][0], frames[last][1]
    return {"to server": start - move["t0"], "simulate": sim - start, "server prep": done - sim,
            "to browser": arrive - done, "apply": applied - arrive, "render": move["t_end"] - applied}


def _load_parts(t_url: float, t_goto: float, nav: dict) -> dict[str, float]:
    """The first load's parts before the page is built (s): the address printed, the page's first bytes (its
    head: the page asked for, and answered), the rest of the page, its scripts run after it."""
    return {"server start": t_url, "page head": t_goto - t_url + nav["response_start"] / 1e3,
            "page rest": (nav["response_end"] - nav["response_start"]) / 1e3,
            "scripts": (nav["dom_content_loaded"] - nav["response_end"]) / 1e3}


def _drawn(page, t_start: float) -> tuple[float, float]:
    """Wait for the page drawn with its metrics; the time it was drawn (the page's own, :data:`_FIRST_DRAWN`) and
    the time the benchmark saw it, both in s from ``t_start`` (``time.perf_counter()`` at the studio's start)."""
    page.wait_for_selector("#ms-metrics")
    page.wait_for_function(_DRAWN, polling="raf")
    seen = time.perf_counter() - t_start
    page.wait_for_function("() => window.__ms_drawn !== undefined")
    offset_ms = clock_offset_ms(page)  # the page's wall clock minus time.time()
    drawn_wall = (page.evaluate("() => window.__ms_drawn") - offset_ms) / 1e3
    return drawn_wall - (time.time() - time.perf_counter() + t_start), seen


def first_load(controller: str, browser, src: Path = SRC) -> dict:
    """One first load alone: the studio started, the page loaded and drawn, the studio stopped.

    Parameters
    ----------
    controller : str
        Strategy drawn.
    browser : playwright Browser
        The headless Chromium.
    src : Path
        The ``src`` folder of the checkout measured.

    Returns
    -------
    dict
        ``first_load_s`` (the page drawn, by the page's clock), ``seen_s`` (when the benchmark saw it) and
        ``load`` (the first load's parts, s), as :func:`measure` gives them.
    """
    proc, url, t_start = _start(controller, src)
    try:
        t_url = time.perf_counter() - t_start
        page = browser.new_page(viewport={"width": 1600, "height": 1100})
        page.add_init_script(_FIRST_DRAWN)
        page.set_default_timeout(60000)
        t_goto = time.perf_counter()
        page.goto(url)
        first, seen = _drawn(page, t_start)
        nav = page.evaluate(_LOAD)
        page.close()
        load = _load_parts(t_url, t_goto - t_start, nav)
        load["page built"] = first - sum(load.values())
        return {"first_load_s": first, "seen_s": seen, "load": load}
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()


def measure(controller: str, n: int, warm: int, browser, src: Path = SRC) -> dict:
    """First load and slider-to-plot latencies for one strategy, with their parts.

    Parameters
    ----------
    controller : str
        Strategy drawn.
    n, warm : int
        Measured and unmeasured slider moves.
    browser : playwright Browser
        The headless Chromium.
    src : Path
        The ``src`` folder of the checkout measured.
    """
    proc, url, t_start = _start(controller, src)
    try:
        t_url = time.perf_counter() - t_start
        page = browser.new_page(viewport={"width": 1600, "height": 1100})
        page.add_init_script(_WS_PROBE)
        page.add_init_script(_FIRST_DRAWN)
        page.set_default_timeout(60000)
        t_goto = time.perf_counter()
        page.goto(url)
        first, _ = _drawn(page, t_start)
        nav = page.evaluate(_LOAD)
        positions = [0.9, 1.1]  # log10 of r_w2: about 7.9 and 12.6
        offset = clock_offset_ms(page)
        cdp = page.context.new_cdp_session(page)
        cdp.send("Performance.enable")
        lat, parts, nbytes = [], [], []
        c0: dict[str, float] = {}
        for i in range(warm + n):
            if i == warm:
                c0 = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
            mv = page.evaluate(_MOVE, positions[i % 2] + 0.01 * (i % 7))
            if i >= warm:
                lat.append(mv["total"])
                nbytes.append(mv.get("bytes", 0))
                p = parts_of(mv, offset)
                if p is not None:
                    parts.append(p)
        c1 = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
        drags = []
        for k in range(3):  # a drag: 80 moves, one every 8 ms; how long after the last its view is shown
            steps = [round(0.3 + 0.01 * i + 0.001 * k, 4) for i in range(80)][:: 1 if k % 2 == 0 else -1]
            drags.append(page.evaluate(_DRAG, [steps, _r_w2_text(steps[-1]), 8]))
        page.close()
        a = np.array(lat)
        counters = {k: (c1.get(k, 0.0) - c0.get(k, 0.0)) / n for k in _COUNTERS}
        load = _load_parts(t_url, t_goto - t_start, nav)
        load["page built"] = first - sum(load.values())
        return {"url_s": t_url, "first_load_s": first, "p50_ms": float(np.percentile(a, 50)),
                "p95_ms": float(np.percentile(a, 95)), "max_ms": float(a.max()), "n": len(a),
                "parts": {k: float(np.median([p[k] for p in parts])) for k in _PARTS} if parts else {},
                "counters": counters, "bytes": float(np.median(nbytes)), "load": load,
                "drag_ms": float(np.median(drags))}
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()


def _print(c: str, r: dict, label: str) -> None:
    targets = {"paper-mpc": (100.0, 200.0)}
    t50, t95 = targets.get(c, (300.0, 300.0))
    print(f"{c:16s}{label} slider -> redrawn plot: p50 {r['p50_ms']:6.1f} ms (target {t50:g}), "
          f"p95 {r['p95_ms']:6.1f} ms (target {t95:g}), max {r['max_ms']:6.1f} ms over {r['n']} moves; "
          f"URL printed after {r['url_s']:.2f} s, first load {r['first_load_s']:.2f} s (target 3)")
    if r["parts"]:
        print("    a move's parts (medians, ms): " + ", ".join(f"{k} {v:.1f}" for k, v in r["parts"].items()))
    cn = r["counters"]
    print(f"    browser per move: script {1e3 * cn['ScriptDuration']:.1f} ms, style "
          f"{1e3 * cn['RecalcStyleDuration']:.1f} ms ({cn['RecalcStyleCount']:.1f} times), layout "
          f"{1e3 * cn['LayoutDuration']:.1f} ms ({cn['LayoutCount']:.1f} times), all tasks "
          f"{1e3 * cn['TaskDuration']:.1f} ms; {r['bytes'] / 1e3:.1f} kB received")
    print("    first load's parts (s): " + ", ".join(f"{k} {v:.2f}" for k, v in r["load"].items()))
    print(f"    a drag of 80 moves, one every 8 ms: its last position shown {r['drag_ms']:.0f} ms after it "
          "(median of 3)")


def _print_loads(c: str, rounds: list[list[dict]], labels: list[str]) -> None:
    for j, label in enumerate(labels):
        runs = [r[j] for r in rounds]
        firsts = [r["first_load_s"] for r in runs]
        seen = [r["seen_s"] for r in runs]
        parts = {k: float(np.median([r["load"][k] for r in runs])) for k in runs[0]["load"]}
        print(f"{c:16s}{label} first load: median {np.median(firsts):.2f} s (target 3) over {len(runs)} "
              f"({', '.join(f'{x:.2f}' for x in firsts)}; seen by the benchmark {np.median(seen):.2f} s); "
              "its parts (medians, s): "
              + ", ".join(f"{k} {v:.2f}" for k, v in parts.items()))


def main() -> None:
    """Measure and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=60, help="measured slider moves per strategy")
    ap.add_argument("--warm", type=int, default=5, help="unmeasured moves first")
    ap.add_argument("--controllers", nargs="+", default=["paper-mpc", "constrained-mpc"])
    ap.add_argument("--before", type=Path,
                    help="another checkout's src folder, measured in the same run just before this one")
    ap.add_argument("--loads", type=int, default=0,
                    help="only the first load, this many times per strategy (and per checkout, alternating): medians")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("no chromium on this machine (apt-get install chromium)")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    srcs = ([(" (before)", args.before.resolve())] if args.before else []) + [(" (now)" if args.before else "", SRC)]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        for c in args.controllers:
            if args.loads > 0:
                _print_loads(c, [[first_load(c, browser, src) for label, src in srcs] for _ in range(args.loads)],
                             [label for label, _ in srcs])
                continue
            for label, src in srcs:
                _print(c, measure(c, args.n, args.warm, browser, src), label)
        browser.close()
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
