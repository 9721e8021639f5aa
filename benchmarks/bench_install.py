"""The install's build: how long ``pip install -e .`` takes to build modeshift and its compiled core.

Each repeat copies the checkout's tracked files (``git ls-files``) into a new folder, so that no build folder
or built module of the working tree is reused, and measures:

``install_s``
    ``pip install --no-deps -e COPY`` into a new virtual environment: pip's isolated build environment
    (setuptools, wheel and cffi, from pip's cache or the package index), the C core compiled and the editable
    install written. The dependencies are left out (``--no-deps``): they are wheels, downloaded or taken from
    the cache, and nothing of them is built.
``core_s``
    the C core alone, built in the copy by its build script (``src/modeshift/csrc/build_core.py``) with this
    interpreter: the part of ``install_s`` that is modeshift's own compilation.

Usage::

    python benchmarks/bench_install.py [--repeats 3] [--json]

Target: ``install_s`` <= 60 s. Medians over the repeats are printed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 60.0


def _copy_tracked(dest: Path) -> None:
    """Copy the checkout's tracked files (as a fresh clone has them) into ``dest``."""
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for name in filter(None, files.decode().split("\0")):
        src, dst = ROOT / name, dest / name
        if src.is_file():
            dst.parent.mkdir(parents=True, exist_ok=True)
            dst.write_bytes(src.read_bytes())


def _timed(cmd: list[str], cwd: Path) -> float:
    t = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{p.stderr[-2000:]}")
    return time.perf_counter() - t


def once() -> dict[str, float]:
    """One fresh copy: the editable install into a new environment, then the core's build alone."""
    with tempfile.TemporaryDirectory() as tmp:
        copy, venv = Path(tmp) / "modeshift", Path(tmp) / "venv"
        _copy_tracked(copy)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        install = _timed([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--no-deps", "-e", str(copy)],
                         copy)
        core = _timed([sys.executable, "src/modeshift/csrc/build_core.py"], copy)
        return {"install_s": install, "core_s": core}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.repeats < 1:
        ap.error("--repeats: at least 1")
    runs = [once() for _ in range(a.repeats)]
    res = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    if a.json:
        print(json.dumps(res))
        return
    for k, v in res.items():
        extra = f"target <= {TARGET_S:g} s: {'met' if v <= TARGET_S else 'NOT met'}" if k == "install_s" else ""
        print(f"{k:<12} {v:8.1f} s   (median of {a.repeats}; each: "
              f"{', '.join(f'{r[k]:.1f}' for r in runs)})  {extra}")


if __name__ == "__main__":
    main()
