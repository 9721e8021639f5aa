"""Speed of a whole drive cycle: one UDDS (1369 s, 136,900 samples at 10 ms) of cycle-car, now and (optionally)
against an older checkout.

Each figure is measured in a fresh child process, so that the same measurement code runs against this checkout
and, with ``--before SRC``, against another checkout's ``src`` folder in the same run:

``udds_ms``
    ``run_cycle_batch`` of one scenario through the whole UDDS, metrics only, warm (the first run excluded),
    median wall time over the repeats: the strategy built, the rows packed, the reference filtered, the loop run.
``udds_cpu_ms``
    the same run's processor time (``time.process_time``, median): less sensitive than the wall time to the
    other processes of a shared machine.
``udds_loop_ms``, ``udds_loop_cpu_ms``
    the closed loop alone within it (``modeshift.cycle.loop.run_cycles_serial``, median wall and processor
    time): the rest is Python's set-up (the strategy, the rows, the reference speed filtered over the trace).
``udds_record_ms``
    the whole run keeping every sample (24 rows of 136,900).
``first_run_s``
    a fresh process that imports modeshift and runs the UDDS once (metrics only): what a user's first
    ``modeshift cycle`` costs beyond the interpreter (with a numba loop: its compilation or cache load).

Usage::

    python benchmarks/bench_cycle.py [--before /path/to/other/checkout/src] [--controller NAME] [--cycle NAME]
        [--repeats 7] [--json]

Target: ``udds_ms`` <= 10 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE_SRC = Path(__file__).resolve().parents[1] / "src"
TARGETS = {"udds_ms": ("<=", 10.0)}

# measurement code run in the child (only API the older checkouts share: load_scenario, ScenarioBatch,
# modeshift.cycle.load_trace / run_cycle_batch)
CHILD = r'''
import json, statistics, sys, time
t_start = time.perf_counter()
import modeshift
from modeshift.cycle import load_trace, run_cycle_batch
from modeshift.scenario import ScenarioBatch

what, repeats, controller, cycle = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
trace = load_trace(cycle)
batch = ScenarioBatch.from_scenarios([modeshift.load_scenario("cycle-car")])
out = {}
if what == "first":
    r = run_cycle_batch(batch, trace, controller, record=False, parallel=False)
    out["first_run_s"] = time.perf_counter() - t_start
else:
    from modeshift.cycle import loop
    serial, loop_ts, loop_cpu = loop.run_cycles_serial, [], []

    def timed_loop(*args):
        t, c = time.perf_counter(), time.process_time()
        serial(*args)
        loop_ts.append(time.perf_counter() - t)
        loop_cpu.append(time.process_time() - c)

    loop.run_cycles_serial = timed_loop  # run_cycle_batch calls the loop through the module
    for record, key in ((False, "udds_ms"), (True, "udds_record_ms")):
        r = run_cycle_batch(batch, trace, controller, record=record, parallel=False)  # warm
        ts, cpu = [], []
        loop_ts.clear()
        loop_cpu.clear()
        for _ in range(repeats):
            t, c = time.perf_counter(), time.process_time()
            r = run_cycle_batch(batch, trace, controller, record=record, parallel=False)
            ts.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        out[key] = 1e3 * statistics.median(ts)
        if not record:
            out["udds_cpu_ms"] = 1e3 * statistics.median(cpu)
            out["udds_loop_ms"] = 1e3 * statistics.median(loop_ts)
            out["udds_loop_cpu_ms"] = 1e3 * statistics.median(loop_cpu)
    out["samples"] = int(r.rec.shape[2])
    s = r.summary(0)
    out["engagements"] = s["n_clutch_start"] + s["n_ev_to_hybrid"]
    out["status_ok"] = float(r.status(0) == "ok")
print("RESULT " + json.dumps(out))
'''


def child(src: Path, what: str, repeats: int, controller: str, cycle: str) -> dict[str, float]:
    """Run one measurement in a fresh interpreter that imports ``modeshift`` from ``src``."""
    e = dict(os.environ, PYTHONPATH=str(src))
    p = subprocess.run([sys.executable, "-c", CHILD, what, str(repeats), controller, cycle], env=e,
                       capture_output=True, text=True)
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"{what} failed under {src}:\n{p.stderr[-2000:]}")


def measure(srcs: list[Path], repeats: int, controller: str, cycle: str) -> list[dict[str, float]]:
    """The figures of each checkout, each figure of the checkouts taken one after the other (a shared machine's
    speed drifts over minutes: the two measurements of a ratio stay next to each other)."""
    res: list[dict[str, float]] = [{} for _ in srcs]
    for what, n in (("warm", repeats), ("first", 1)):
        for out, src in zip(res, srcs, strict=True):
            out.update(child(src, what, n, controller, cycle))
    return res


def verdict(key: str, value: float) -> str:
    if key not in TARGETS:
        return ""
    op, target = TARGETS[key]
    ok = {"<=": value <= target, ">=": value >= target}[op]
    return f"target {op} {target:g}: {'met' if ok else 'NOT met'}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", type=Path, help="another checkout's src folder, measured in the same run")
    ap.add_argument("--controller", default="paper-mpc")
    ap.add_argument("--cycle", default="udds")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    now, *rest = measure([HERE_SRC, *([a.before] if a.before else [])], a.repeats, a.controller, a.cycle)
    before = rest[0] if rest else {}
    if a.json:
        print(json.dumps({"now": now, "before": before}, indent=2))
        return
    print(f"{a.cycle}, {a.controller}, cycle-car: medians of {a.repeats} warm runs")
    print(f"{'figure':20s} {'now':>12s} {'before':>12s} {'ratio':>8s}  target")
    for k, v in now.items():
        b = before.get(k)
        ratio = f"{v / b:8.2f}" if b else " " * 8
        bs = f"{b:12.4g}" if b is not None else " " * 12
        print(f"{k:20s} {v:12.4g} {bs} {ratio}  {verdict(k, v)}")


if __name__ == "__main__":
    main()
