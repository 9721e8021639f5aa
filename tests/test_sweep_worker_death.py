"""A Dask worker SIGKILLed mid-sweep: ``--resume`` ends with one row per scenario, equal to an uninterrupted run.

A separately started ``dask scheduler`` and two ``dask worker`` processes (one process and one thread each) on
loopback; ``modeshift sweep --scheduler`` runs as a subprocess.  Worker ``w1`` is started with a preload
(``tests/_dask_hold.py``) that holds every chunk it starts until the test releases it, so the test waits on
conditions, not on time: once the manifest lists a finished chunk (from ``w0``) and ``w1`` has signalled a held
chunk, ``w1`` (with its nanny: the whole process group) is killed while that chunk is certainly in flight and while
it holds no finished result.  Dask may reschedule its tasks on the surviving worker (the sweep completes) or report
them lost (exit 1, asking for ``--resume``); either way ``--resume`` on the surviving cluster must finish the sweep
without running a chunk finished before the kill again (not written again: same file inode, mtime and size, same
manifest record; not computed by the resume: the scheduler's transition log shows the resume computing exactly the
chunks the interrupted run had not written, each once), and the rows must be one per scenario and bit for bit those
of an uninterrupted in-process run with the same chunk size.  Every wait is bounded by a generous timeout
(:data:`WAIT_S`), so a loaded machine is slower, not failed.
"""

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from modeshift.sweep import parse_spec, read_rows, run_sweep

distributed = pytest.importorskip("distributed")

DASK = Path(sys.executable).parent / "dask"
HOLD_PRELOAD = Path(__file__).resolve().parent / "_dask_hold.py"

SPEC = """
[set]
"sim.duration_s" = 3.0
[grid]
"controller.r_w2" = [1, 4, 10]
[monte_carlo]
n = 1200
seed = 13
"vehicle.mass_kg" = { normal = [2300, 150] }
"road.grade_deg" = { uniform = [-3, 3] }
"""
CHUNK = 40
TOTAL = 3 * 1200
N_CHUNKS = TOTAL // CHUNK
POLL_S = 0.02
WAIT_S = 600.0
"""Bound of every wait on a condition (the cluster up, a chunk finished, a held chunk, the runs to end), s."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(args: list[str], **config: str) -> subprocess.Popen:
    """A ``dask`` process in a session (and process group) of its own, with Dask ``config`` as env variables."""
    # a scheduler transition log long enough to hold every transition of the test's tasks
    env = {**os.environ, "DASK_DISTRIBUTED__ADMIN__LOW_LEVEL_LOG_LENGTH": "100000", **config}
    return subprocess.Popen([str(DASK), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True, env=env)


def _stop(p: subprocess.Popen) -> None:
    """Terminate the process group of ``p``; SIGKILL it if it does not exit within a bounded wait."""
    for sig, wait in ((signal.SIGTERM, 15), (signal.SIGKILL, 10)):
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            pass
        try:
            p.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


@pytest.fixture(params=["reschedule", "lose"])
def cluster(request, tmp_path):
    """``(address, {worker name: Popen}, client, mode, hold)``: a scheduler and two workers on loopback, up and
    registered; ``w1`` holds every chunk it starts (``hold``: the folder of its signals, module docstring).

    ``reschedule``: Dask's default (a task whose worker died runs elsewhere); ``lose``: the scheduler allows no
    failure (``distributed.scheduler.allowed-failures = 0``), so the dead worker's tasks err with ``KilledWorker``.
    """
    if not DASK.exists():
        pytest.skip(f"dask command line not installed ({DASK} missing)")
    from distributed import Client

    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []
    workers: dict[str, subprocess.Popen] = {}
    client = None
    try:
        failures = {"lose": {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"}}.get(request.param, {})
        procs.append(_start(["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], **failures))
        hold = tmp_path / "hold"
        hold.mkdir()
        for name in ("w0", "w1"):
            held = {"MODESHIFT_TEST_HOLD_DIR": str(hold)} if name == "w1" else {}
            workers[name] = _start(["worker", addr, "--name", name, "--nworkers", "1", "--nthreads", "1",
                                    "--host", "127.0.0.1", "--no-dashboard", "--death-timeout", "60",
                                    "--preload", str(HOLD_PRELOAD)], **held)
            procs.append(workers[name])
        deadline = time.monotonic() + WAIT_S
        while client is None and time.monotonic() < deadline:
            assert all(p.poll() is None for p in procs), "a dask process exited while starting"
            try:
                client = Client(addr, timeout="2s")
            except (OSError, TimeoutError):
                time.sleep(0.1)
        assert client is not None, "the scheduler did not come up"
        client.wait_for_workers(2, timeout=max(1.0, deadline - time.monotonic()))
        yield addr, workers, client, request.param, hold
    finally:
        if client is not None:
            client.close()
        for p in reversed(procs):
            _stop(p)


def _done(manifest: Path) -> dict[str, dict]:
    """The manifest's finished chunks (empty while it is not there yet)."""
    try:
        return json.loads(manifest.read_text())["done"]
    except (FileNotFoundError, json.JSONDecodeError, KeyError):
        return {}


def _chunk_of(key: object) -> int:
    """Chunk index of a sweep task key ``modeshift-sweep-<hash>-chunk-<i>-<submission time ns>``."""
    return int(re.search(r"-chunk-(\d+)-\d+$", str(key)).group(1))


def _stamp(path: Path) -> tuple[int, int, int]:
    st = path.stat()
    return st.st_ino, st.st_mtime_ns, st.st_size


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The rows of the same sweep run in this process without interruption."""
    out = tmp_path_factory.mktemp("uninterrupted")
    run_sweep(parse_spec(tomllib.loads(SPEC)), out, chunk=CHUNK)
    return read_rows(out)


def test_worker_killed_mid_sweep_then_resume(cluster, uninterrupted, tmp_path):
    addr, workers, client, mode, hold = cluster

    def completions(dask_scheduler) -> list[tuple[str, str, str]]:
        # runs on the scheduler (a local function, pickled by value): the sweep tasks' transitions
        return [(str(t.key), t.start, t.finish) for t in dask_scheduler.transition_log
                if str(t.key).startswith("modeshift-sweep-")]

    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(SPEC)
    out = tmp_path / "out"
    manifest = out / "_manifest.json"
    cmd = [sys.executable, "-m", "modeshift.cli", "sweep", str(spec_path), "--out", str(out), "--scheduler", addr,
           "--chunk", str(CHUNK), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    victim = "w1"
    try:
        # wait for both conditions: a chunk finished (by w0) and a chunk held by w1; the sweep cannot end
        # meanwhile, since w1's chunk is not released
        deadline = time.monotonic() + WAIT_S
        before: dict[str, dict] = {}
        while not (before and any(hold.glob("started-*"))):
            assert proc.poll() is None, "the sweep ended while a chunk was held"
            assert time.monotonic() < deadline, f"after {WAIT_S:.0f} s: finished chunks {len(before)}, held " \
                                                f"{sorted(p.name for p in hold.glob('started-*'))}"
            before = _done(manifest)
            time.sleep(POLL_S)
        assert len(before) < N_CHUNKS
        stamps = {i: _stamp(out / v["file"]) for i, v in before.items()}
        by_name = {w["name"]: a for a, w in client.scheduler_info()["workers"].items()}
        assert client.processing().get(by_name[victim]), "the held chunk is not in flight on its worker"
        os.killpg(workers[victim].pid, signal.SIGKILL)
        workers[victim].wait(timeout=WAIT_S)
        _, stderr = proc.communicate(timeout=WAIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)
    deadline = time.monotonic() + WAIT_S
    while (survivors := {w["name"] for w in client.scheduler_info()["workers"].values()}) != {"w0", "w1"} - {victim}:
        assert time.monotonic() < deadline, f"the scheduler still lists {survivors} after {victim} was killed"
        time.sleep(0.1)

    first = json.loads(manifest.read_text())
    if mode == "reschedule":  # Dask ran the dead worker's tasks on the other one
        assert proc.returncode == 0, stderr
        assert first["complete"] and len(first["done"]) == N_CHUNKS
    else:  # lost chunks are reported, the others written, and the sweep asks for --resume
        assert proc.returncode == 1, stderr
        assert "KilledWorker" in stderr and "rerun with --resume" in stderr, stderr
        assert not first["complete"] and len(before) <= len(first["done"]) < N_CHUNKS
    for i, v in before.items():
        assert first["done"][i] == v

    t_resume_ns = time.time_ns()  # the sweep's task keys end in their submission time (ns)
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=WAIT_S)
    assert r.returncode == 0, r.stderr
    left = N_CHUNKS - len(first["done"])
    assert f"ran {left * CHUNK} transitions in {left} chunks" in r.stderr, r.stderr
    final = json.loads(manifest.read_text())
    assert final["complete"] and len(final["done"]) == N_CHUNKS
    # the chunks finished before the kill were not written again (same file, same record) ...
    for i, v in before.items():
        assert final["done"][i] == v
        assert _stamp(out / v["file"]) == stamps[i], f"chunk {i} was rewritten"
    # ... and the resume computed exactly the chunks the interrupted run had not written, each once
    computed: dict[int, int] = {}
    resumed: dict[int, int] = {}
    for key, start, finish in client.run_on_scheduler(completions):
        if start == "processing" and finish == "memory":
            i = _chunk_of(key)
            computed[i] = computed.get(i, 0) + 1
            if int(key.rsplit("-", 1)[1]) > t_resume_ns:
                resumed[i] = resumed.get(i, 0) + 1
    assert set(computed) == set(range(N_CHUNKS)), "the scheduler's log misses chunks"
    assert resumed == {i: 1 for i in range(N_CHUNKS) if str(i) not in first["done"]}

    rows = read_rows(out)
    assert len(rows) == TOTAL and rows["row"].is_unique
    assert (rows["row"].to_numpy() == np.arange(TOTAL)).all()
    pd.testing.assert_frame_equal(rows, uninterrupted, check_exact=True)
