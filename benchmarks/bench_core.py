"""The compiled closed loop: speed, memory and start-up, now and (optionally) against an older checkout.

Each figure is measured in a fresh child process, so that the same measurement code runs against
this checkout and, with ``--before SRC``, against another checkout's ``src`` folder in the same
run (the comparison the figures quote as "from"):

``one``
    One paper-mpc transition on ``paper-2014`` as a batch of one (``simulate_batch``, warm: the
    first call is excluded), median wall time over the repeats; and the same through
    ``modeshift.simulate`` (which also builds the trajectory DataFrame and integrates the energies).
``batch``
    paper-mpc metrics-only batches (``simulate_metrics``, vehicle mass varied) of 10,000 and
    100,000 transitions: transitions per second, median over the repeats, all cores.
``constrained``
    constrained-mpc on ``realistic``, a metrics-only batch of 2,000 transitions (vehicle mass varied): transitions
    per second, median over the repeats; and in another child the batch's peak resident memory (``ru_maxrss``)
    minus the resident memory before it (after a batch of two that loads the kernels and OSQP), with that per
    transition (``constrained_kB_per_tr``).
``memory``
    ``simulate_batch`` of 100,000 paper-mpc transitions with full trajectories: the child's peak
    resident memory (``ru_maxrss``) minus its resident memory before the run; and in another child the same
    with ``trajectory_precision="float32"`` (``memory_float32_MB``; a checkout without the option: none).
``cli``
    ``modeshift run --scenario paper-2014 --controller paper-mpc`` end to end (process start to
    exit), warm, median; and the first run after an install: the package copied without its bytecode
    caches (``__pycache__``), so that the run compiles every module of modeshift it imports, as the first run
    of an editable install does (and, for an older checkout that compiled kernels at run time, with an empty
    ``NUMBA_CACHE_DIR``).
``start``
    ``import modeshift`` in a fresh process (warm cache, median); and the first use of the plant
    alone after an install (as ``cli``'s first run): a process that imports modeshift, resets a ``Plant`` and
    steps it 100 samples (the C plant compiled at install needs no compilation at run time).

Usage::

    python benchmarks/bench_core.py [--before /path/to/other/checkout/src] [--only one,batch,...]
        [--repeats 7] [--json]

Targets: ``one`` <= 0.1 ms and ``simulate`` (with its DataFrame) <= 0.3 ms; ``batch`` >= 250,000/s on 2 cores
and 100k not slower per transition than 10k; ``constrained`` >= 10,000/s; ``memory`` <= 1 GB; ``cli`` warm
<= 0.6 s, first run <= 2 s; ``start``: the plant's first use < 5 s.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE_SRC = Path(__file__).resolve().parents[1] / "src"
TARGETS = {"one_ms": ("<=", 0.1), "simulate_ms": ("<=", 0.3), "batch_10k_per_s": (">=", 250_000),
           "batch_100k_per_s": (">=", 250_000), "constrained_per_s": (">=", 10_000), "memory_MB": ("<=", 1000),
           "cli_warm_s": ("<=", 0.6), "cli_first_s": ("<=", 2.0), "plant_first_s": ("<", 5.0)}

PLANT_FIRST = ("import numpy as np, modeshift; from modeshift.plant import Plant; "
               "from modeshift.scenario import ScenarioBatch; from modeshift.signals import Command; "
               "p = Plant(ScenarioBatch.from_scenarios([modeshift.load_scenario('paper-2014')])); p.reset(); "
               "one = np.ones(1); c = Command(60 * one, 20 * one, 10 * one, one > 0, 3 * one, np.nan * one)\n"
               "for _ in range(100): p.step(c)")
"""The plant's first use (API every checkout shares: ``Plant``, ``Command``)."""


# measurement code run in the child (only API the older checkouts share: load_scenario,
# ScenarioBatch.broadcast / from_scenarios, simulate_batch, simulate_metrics, simulate)
CHILD = r'''
import json, resource, statistics, sys, time
import numpy as np
import modeshift
from modeshift.scenario import ScenarioBatch
from modeshift.simulate import simulate_batch, simulate_metrics

what, repeats = sys.argv[1], int(sys.argv[2])


def masses(sc, n):
    return ScenarioBatch.broadcast(sc, {"vehicle.mass_kg": np.linspace(0.9, 1.2, n) * sc.vehicle.mass_kg})[0]


def median_time(fn, repeats):
    fn()  # warm: compile or load the kernels
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


out = {}
if what == "one":
    sc = modeshift.load_scenario("paper-2014")
    b = ScenarioBatch.from_scenarios([sc])
    out["one_ms"] = 1e3 * median_time(lambda: simulate_batch(b, "paper-mpc"), 20 * repeats)
    out["simulate_ms"] = 1e3 * median_time(lambda: modeshift.simulate(sc, "paper-mpc"), 5 * repeats)
elif what == "batch":
    sc = modeshift.load_scenario("paper-2014")
    for n, key in ((10_000, "batch_10k_per_s"), (100_000, "batch_100k_per_s")):
        b = masses(sc, n)
        out[key] = n / median_time(lambda: simulate_metrics(b, "paper-mpc"), repeats if n < 50_000 else 3)
elif what == "constrained":
    b = masses(modeshift.load_scenario("realistic"), 2000)
    out["constrained_per_s"] = 2000 / median_time(lambda: simulate_metrics(b, "constrained-mpc"), max(3, repeats // 2))
elif what == "constrained_memory":
    sc = modeshift.load_scenario("realistic")
    simulate_metrics(masses(sc, 2), "constrained-mpc")  # kernels and OSQP loaded before the baseline
    b = masses(sc, 2000)
    with open("/proc/self/statm") as fh:
        before = int(fh.read().split()[1]) * resource.getpagesize() / 1e6
    simulate_metrics(b, "constrained-mpc")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3
    out["constrained_memory_MB"] = peak - before
    out["constrained_kB_per_tr"] = 1e3 * (peak - before) / 2000
elif what in ("memory", "memory_float32"):
    import inspect
    opt = {"trajectory_precision": "float32"} if what == "memory_float32" else {}
    if opt and "trajectory_precision" not in inspect.signature(simulate_batch).parameters:
        print("RESULT {}")  # a checkout without the option
        sys.exit(0)
    sc = modeshift.load_scenario("paper-2014")
    simulate_batch(ScenarioBatch.from_scenarios([sc]), "paper-mpc")  # kernels loaded before the baseline
    b = masses(sc, 100_000)
    with open("/proc/self/statm") as fh:
        before = int(fh.read().split()[1]) * resource.getpagesize() / 1e6
    r = simulate_batch(b, "paper-mpc", **opt)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3
    out[what + "_MB"] = peak - before
    if not opt:
        out["memory_rows"] = int(r.size)
print("RESULT " + json.dumps(out))
'''


def child(src: Path, what: str, repeats: int, env: dict[str, str] | None = None) -> dict[str, float]:
    """Run one measurement in a fresh interpreter that imports ``modeshift`` from ``src``."""
    e = dict(os.environ, PYTHONPATH=str(src), **(env or {}))
    p = subprocess.run([sys.executable, "-c", CHILD, what, str(repeats)], env=e, capture_output=True, text=True)
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"{what} failed under {src}:\n{p.stderr[-2000:]}")


def _median_wall(cmd: list[str], env: dict[str, str], repeats: int) -> float:
    """Median wall time of ``cmd`` as a fresh process (after one run that warms the caches)."""
    subprocess.run(cmd, env=env, capture_output=True, check=True)
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run(cmd, env=env, capture_output=True, check=True)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def _first_wall(cmd: list[str], env: dict[str, str]) -> float:
    """Wall time of ``cmd`` as the first run after an install.

    The package under ``env["PYTHONPATH"]`` is copied without its ``__pycache__`` folders (every module of it
    compiled to bytecode by the run), and ``NUMBA_CACHE_DIR`` is a fresh folder (for a checkout with kernels
    compiled at run time).
    """
    with tempfile.TemporaryDirectory() as tmp:
        fresh = Path(tmp) / "src"
        shutil.copytree(Path(env["PYTHONPATH"]) / "modeshift", fresh / "modeshift",
                        ignore=shutil.ignore_patterns("__pycache__"))
        first = dict(env, PYTHONPATH=str(fresh), NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        t = time.perf_counter()
        subprocess.run(cmd, env=first, capture_output=True, check=True)
        return time.perf_counter() - t


def _python_env(src: Path) -> dict[str, str]:
    """This environment with ``src`` first on the path and bytecode written as on a user's machine (a shell that sets
    ``PYTHONDONTWRITEBYTECODE`` would otherwise make every run compile every module, the warm ones too)."""
    e = dict(os.environ, PYTHONPATH=str(src))
    e.pop("PYTHONDONTWRITEBYTECODE", None)
    return e


def cli(src: Path, repeats: int) -> dict[str, float]:
    """``modeshift run`` end to end, warm (median) and its first run after an install."""
    e = _python_env(src)
    with tempfile.TemporaryDirectory() as out:
        # the console script's entry point (``modeshift.cli:app``), the same in both layouts
        cmd = [sys.executable, "-c", "import sys; from modeshift.cli import app; sys.argv[0] = 'modeshift'; app()",
               "run", "--scenario", "paper-2014", "--controller", "paper-mpc", "--out", out]
        return {"cli_warm_s": _median_wall(cmd, e, repeats), "cli_first_s": _first_wall(cmd, e)}


def start(src: Path, repeats: int) -> dict[str, float]:
    """``import modeshift`` (warm, median) and the plant's first use after an install."""
    e = _python_env(src)
    return {"import_s": _median_wall([sys.executable, "-c", "import modeshift"], e, repeats),
            "plant_first_s": _first_wall([sys.executable, "-c", PLANT_FIRST], e)}


def measure(src: Path, only: list[str], repeats: int) -> dict[str, float]:
    res: dict[str, float] = {}
    for what in only:
        if what == "cli":
            res.update(cli(src, repeats))
        elif what == "start":
            res.update(start(src, repeats))
        else:
            res.update(child(src, what, repeats))
            if what == "constrained":
                res.update(child(src, "constrained_memory", repeats))
            if what == "memory":
                res.update(child(src, "memory_float32", repeats))
    return res


def verdict(key: str, value: float) -> str:
    if key not in TARGETS:
        return ""
    op, target = TARGETS[key]
    ok = {"<=": value <= target, ">=": value >= target, "<": value < target}[op]
    return f"target {op} {target:g}: {'met' if ok else 'NOT met'}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", type=Path, help="another checkout's src folder, measured in the same run")
    ap.add_argument("--only", default="one,batch,constrained,memory,cli,start")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    only = [w.strip() for w in a.only.split(",") if w.strip()]
    # figure by figure, this checkout and then the other: on a shared machine whose speed drifts over minutes, the
    # two measurements of a ratio are taken next to each other, not in two halves of the run
    now, before = {}, {}
    for what in only:
        now.update(measure(HERE_SRC, [what], a.repeats))
        if a.before:
            before.update(measure(a.before, [what], a.repeats))
    if a.json:
        print(json.dumps({"now": now, "before": before}, indent=2))
        return
    print(f"{'figure':20s} {'now':>12s} {'before':>12s} {'ratio':>8s}  target")
    for k, v in now.items():
        b = before.get(k)
        ratio = f"{(v / b if b else float('nan')):8.2f}" if b else " " * 8
        bs = f"{b:12.4g}" if b is not None else " " * 12
        print(f"{k:20s} {v:12.4g} {bs} {ratio}  {verdict(k, v)}")
    if "batch_10k_per_s" in now and "batch_100k_per_s" in now:
        slower = now["batch_100k_per_s"] < now["batch_10k_per_s"]
        print(f"100k per transition {'slower' if slower else 'not slower'} than 10k "
              f"({now['batch_100k_per_s'] / now['batch_10k_per_s']:.2f}x the rate)")


if __name__ == "__main__":
    main()
