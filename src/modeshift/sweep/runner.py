"""Running a sweep: chunks of batched simulations, in-process or on a Dask cluster.

Each chunk is one batched closed-loop run (:func:`ScenarioBatch.broadcast` then
:func:`modeshift.simulate.simulate_metrics`, the metrics-only path of
:func:`~modeshift.simulate.simulate_batch`, bit-identical metrics).  Without a
scheduler the chunks run one after another in this process (a batch already
keeps the core busy in compiled and vectorised code; no process pool of our own).
With ``scheduler="tcp://host:port"`` the chunks are Dask tasks on that cluster;
the workers only compute and return Arrow tables, and this process writes every
chunk (so the workers need no shared file system).

The rows of a chunk and their columns: :mod:`.rows`; the checks of the arguments:
:mod:`.checks`; the connection to a scheduler: :mod:`.scheduler` (all re-exported here).

Integrity (see :mod:`.store`): a run takes the output directory's lock before
it writes anything and holds it to the end, so a second run on the same
directory is refused; ``resume`` validates the manifest against the spec and
verifies every listed chunk (size, SHA-256, Parquet footer, the spec hash and
row range in the file's metadata, the ``row`` column) and computes again every
chunk that fails, saying which and why; :func:`read_rows` returns only listed,
verified chunks and names the files it leaves out.

Limits and timeouts, each checked before the lock or the manifest is written:

* rows: see :data:`~modeshift.sweep.spec.DEFAULT_MAX_ROWS` (``--max-rows``);
* ``chunk``: 1 to :data:`~modeshift.sweep.store.MAX_CHUNK` transitions, and at
  most :data:`~modeshift.sweep.store.MAX_CHUNKS` chunks in a sweep (the default
  chunk, :data:`DEFAULT_CHUNK`, grows for sweeps of more than 50 million rows);
* ``scheduler``: ``tcp://host:port`` or ``tls://host:port``; the connection must
  be made within ``connect_timeout_s`` (:data:`DEFAULT_CONNECT_TIMEOUT_S`,
  ``--connect-timeout``) and the scheduler must answer the Dask handshake and a
  first request within ``answer_timeout_s`` (:data:`DEFAULT_ANSWER_TIMEOUT_S`,
  ``--answer-timeout``); otherwise one line names ``--scheduler`` and nothing is
  written, so a plain retry works.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..scenario import ScenarioError
from . import store
from .checks import (
    DEFAULT_ANSWER_TIMEOUT_S,
    DEFAULT_CONNECT_TIMEOUT_S,
    MAX_TIMEOUT_S,
    check_chunk,
    check_out,
    check_timeout,
    parse_scheduler_address,
)
from .rows import compute_chunk, row_columns
from .scheduler import connect_scheduler
from .spec import SweepSpec

__all__ = ["DEFAULT_CHUNK", "DEFAULT_CONNECT_TIMEOUT_S", "DEFAULT_ANSWER_TIMEOUT_S", "MAX_TIMEOUT_S",
           "SweepWarning", "compute_chunk", "run_sweep", "SweepSummary", "read_rows", "check_chunk", "check_out",
           "check_timeout", "parse_scheduler_address", "connect_scheduler"]

DEFAULT_CHUNK = 5000
"""Transitions per chunk unless ``--chunk`` says otherwise (more for sweeps of more than 50 million rows, so that
there are at most :data:`~modeshift.sweep.store.MAX_CHUNKS` chunks)."""


class SweepWarning(UserWarning):
    """A notice about a sweep directory: a chunk that failed verification, a file the manifest does not list,
    a lock taken over from a run that died."""


def _warn(line: str) -> None:
    warnings.warn(line, SweepWarning, stacklevel=3)


@dataclass
class SweepSummary:
    """What a call of :func:`run_sweep` did."""

    out: Path
    total_rows: int
    n_chunks: int
    done_chunks: int
    ran_chunks: int
    ran_rows: int
    seconds: float
    lost: dict[int, str] = field(default_factory=dict)
    """Chunks whose task raised (a dead worker, ...): chunk index -> reason; rerun with ``--resume``."""
    status_counts: dict[str, int] = field(default_factory=dict)
    rejected: dict[int, str] = field(default_factory=dict)
    """Listed chunks that failed verification on resume and were computed again: chunk index -> reason."""

    @property
    def complete(self) -> bool:
        """Every chunk is written."""
        return self.done_chunks == self.n_chunks


def _status_key(s: str) -> str:
    return s.split(":", 1)[0]


def _status_counts(statuses: list[str]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for s in statuses:
        counts[_status_key(s)] = counts.get(_status_key(s), 0) + 1
    return counts


# --- the manifest and the chunks of a run -------------------------------------------------------------------------


def _columns(spec: SweepSpec) -> list[str]:
    return row_columns(spec.varied, spec.cycle is not None)


def _count(n: int, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def _stray_notice(out: Path, manifest: dict[str, Any] | None, pending: set[int], notice: Callable[[str], None],
                  rejected: dict[int, str] | None = None) -> None:
    said = {store.chunk_name(i) for i in rejected or {}}  # already named, with the reason
    strays = [f for f in store.stray_files(out, manifest) if f not in said]
    replaced = [f for f in strays if any(f == store.chunk_name(i) for i in pending)]
    other = [f for f in strays if f not in replaced]
    if replaced:
        notice(f"--out {out}: {_count(len(replaced), 'chunk file')} not listed in the manifest, computed again "
               f"and replaced: {', '.join(replaced[:5])}{', ...' if len(replaced) > 5 else ''}")
    if other:
        notice(f"--out {out}: {_count(len(other), 'file')} not listed in the manifest, left alone and never read as "
               f"rows (pandas.read_parquet of the folder would read them): {', '.join(other[:5])}"
               f"{', ...' if len(other) > 5 else ''}")


def _prepare(spec: SweepSpec, out: Path, resume: bool, chunk: int | None,
             notice: Callable[[str], None]) -> tuple[dict[str, Any], dict[int, str]]:
    """Create the manifest of ``out``, or validate it and verify its chunks (under the lock)."""
    h = spec.spec_hash()
    manifest = store.read_manifest(out)
    if manifest is not None and not resume:
        raise ScenarioError(f"--out {out}: holds a sweep already; allowed: --resume to finish it, or another --out")
    if manifest is None:
        if any(out.glob("part-*.parquet")):
            raise ScenarioError(f"--out {out}: holds Parquet chunks but no {store.MANIFEST}; allowed: an empty "
                                "directory")
        if chunk is not None:
            size = chunk
        else:
            size = max(DEFAULT_CHUNK, math.ceil(spec.size / store.MAX_CHUNKS))
        manifest = {
            "format": store.FORMAT,
            "spec_hash": h,
            "spec": spec.to_dict(),
            "spec_text": spec.text,
            "varied": spec.varied,
            "total_rows": spec.size,
            "chunk_size": size,
            "n_chunks": math.ceil(spec.size / size),
            "columns": _columns(spec),
            "done": {},
            "complete": False,
        }
        store.validate_manifest(json.loads(json.dumps(manifest)), str(out / store.MANIFEST))
        store.write_manifest(out, manifest)
        _stray_notice(out, manifest, set(), notice)
        return manifest, {}
    where = str(out / store.MANIFEST)
    if manifest["spec_hash"] != h:
        _changed_file(manifest["spec"], spec.to_dict(), out)
        raise ScenarioError(f"--resume: the sweep spec or its base scenario changed since {out} was started "
                            f"(hash {manifest['spec_hash'][:12]} there, {h[:12]} now); allowed: the same spec")
    for key, want in (("spec", json.loads(json.dumps(spec.to_dict()))), ("total_rows", spec.size),
                      ("varied", spec.varied), ("columns", _columns(spec))):
        if manifest[key] != want:
            raise InputError(f"{where}: {key}: differs from the sweep spec although the spec hash agrees; allowed: "
                             "a manifest as modeshift sweep wrote it (restore it, or run the sweep again into a new "
                             "--out)", field=where)
    if chunk is not None and chunk != manifest["chunk_size"]:
        raise ScenarioError(f"--chunk: got {chunk}; allowed: {manifest['chunk_size']}, "
                            f"the chunk size {out} was started with")
    if manifest["n_chunks"] > store.MAX_CHUNKS or manifest["chunk_size"] > store.MAX_CHUNK:
        raise InputError(f"{where}: chunk_size: got {manifest['chunk_size']} ({manifest['n_chunks']} chunks); "
                         f"allowed: at most {store.MAX_CHUNK} rows a chunk and {store.MAX_CHUNKS} chunks", field=where)
    rejected: dict[int, str] = {}
    for k in sorted(manifest["done"], key=int):
        rec = manifest["done"][k]
        try:
            table = store.read_chunk(out, manifest, int(k), columns=["status"])
            counts = _status_counts(table.column("status").to_pylist())
            if counts != rec["status"]:
                raise store.ChunkError(f"status counts {counts} in the file, {rec['status']} in the manifest")
        except store.ChunkError as exc:
            rejected[int(k)] = str(exc)
            notice(f"--resume: chunk {k} ({rec['file']}) failed verification: {exc}; computing it again")
    if rejected:
        for i in rejected:
            del manifest["done"][str(i)]
        manifest["complete"] = False
        store.write_manifest(out, manifest)
    manifest["complete"] = len(manifest["done"]) == manifest["n_chunks"]
    pending = {i for i in range(manifest["n_chunks"]) if str(i) not in manifest["done"]}
    _stray_notice(out, manifest, pending, notice, rejected)
    return manifest, rejected


def _changed_file(old: dict[str, Any], new: dict[str, Any], out: Path) -> None:
    """Refuse a resume whose named files changed, naming the file (one line); return if none did."""
    before, now = old.get("files") or {}, new.get("files") or {}
    for path in sorted(set(before) | set(now)):
        a, b = before.get(path), now.get(path)
        if a != b:
            raise ScenarioError(f"--resume: {path} changed since {out} was started (SHA-256 {str(a)[:12]} there, "
                                f"{str(b)[:12]} now); allowed: the same files as when it was started (or another "
                                "--out)", field="--resume")
    if old.get("cycle_trace_sha256") != new.get("cycle_trace_sha256"):
        raise ScenarioError(f"--resume: the drive cycle {new.get('cycle')}'s trace changed since {out} was started; "
                            "allowed: the same trace (or another --out)", field="--resume")


def _chunk_args(spec: SweepSpec, manifest: dict[str, Any], i: int) -> tuple[Any, ...]:
    size = manifest["chunk_size"]
    start, stop = i * size, min((i + 1) * size, spec.size)
    draw = spec.draw_index(start, stop) if spec.draws else None
    args = (spec.base, spec.controller, start, spec.columns(start, stop), spec.seed, draw)
    if spec.cycle is None:
        return args
    return (*args, spec.trace if spec.trace is not None else spec.cycle)  # the trace read when the spec was loaded


def _iter_local(spec: SweepSpec, manifest: dict[str, Any], pending: list[int]):
    for i in pending:
        yield i, compute_chunk(*_chunk_args(spec, manifest, i)), None


def _iter_dask(spec: SweepSpec, manifest: dict[str, Any], pending: list[int], client: Any):
    from distributed import as_completed

    width = max(2, 2 * sum(client.nthreads().values()))
    todo = list(pending)
    futures: dict[Any, int] = {}

    def submit() -> None:
        while todo and len(futures) < width:
            i = todo.pop(0)
            f = client.submit(compute_chunk, *_chunk_args(spec, manifest, i), pure=False, retries=1,
                              key=f"modeshift-sweep-{manifest['spec_hash'][:10]}-chunk-{i}-{time.time_ns()}")
            futures[f] = i

    submit()
    ac = as_completed(list(futures), loop=client.loop)
    for f in ac:
        i = futures.pop(f)
        try:
            table, error = f.result(), None
        except Exception as exc:  # noqa: BLE001 - a lost chunk is reported, the others go on
            table, error = None, f"{type(exc).__name__}: {exc}"
        finally:
            # the rows are here: let the cluster forget them now, not when ``f`` is next rebound; a worker
            # dying while it still held a wanted result would make Dask compute a finished chunk again
            f.release()
        yield i, table, error
        n_before = len(futures)
        submit()
        for g in list(futures)[n_before:]:
            ac.add(g)


def run_sweep(spec: SweepSpec, out: str | Path, *, scheduler: str | Any | None = None, resume: bool = False,
              chunk: int | None = None, progress: Callable[[int, int], None] | None = None,
              notice: Callable[[str], None] | None = None,
              connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
              answer_timeout_s: float = DEFAULT_ANSWER_TIMEOUT_S) -> SweepSummary:
    """Run (or finish) a sweep into ``out``.

    Order: the arguments are checked, the scheduler (if any) is connected and
    checked, then ``out`` is created and locked (:class:`~modeshift.sweep.store.OutputLock`,
    held to the end), then the manifest is written, or, with ``resume``,
    validated and every listed chunk verified (failing ones are computed again).

    Parameters
    ----------
    spec : SweepSpec
    out : str or Path
        Output directory (Parquet chunks, ``_manifest.json``, ``_lock`` while running).
    scheduler : str or distributed.Client, optional
        Dask scheduler address ``tcp://host:port`` or ``tls://host:port`` (or a client); None: in-process.
    resume : bool
        Finish the sweep in ``out``: only the chunks not yet written, or failing verification, run.
    chunk : int, optional
        Transitions per chunk (default :data:`DEFAULT_CHUNK`; a resumed sweep keeps its own).
    progress : callable, optional
        ``progress(rows_done, rows_total)`` after every written chunk (and once at start).
    notice : callable, optional
        ``notice(line)`` for each one-line notice: a chunk that failed verification, files the manifest
        does not list, a lock taken over from a run that died, a scheduler without workers (default:
        :class:`SweepWarning` warnings).
    connect_timeout_s : float
        Seconds to connect to ``scheduler`` (default :data:`DEFAULT_CONNECT_TIMEOUT_S`).
    answer_timeout_s : float
        Seconds for ``scheduler`` to answer once connected (default :data:`DEFAULT_ANSWER_TIMEOUT_S`).

    Returns
    -------
    SweepSummary

    Raises
    ------
    InputError
        ``out`` is locked by another run, holds another sweep or an inconsistent manifest, the spec
        changed since it was started, bad ``chunk``, a scheduler that cannot be reached or does not answer.
    """
    notice = notice if notice is not None else _warn
    out = check_out(out)
    if chunk is not None:
        check_chunk(chunk, spec.size)
    connect_timeout_s = check_timeout(connect_timeout_s, "--connect-timeout")
    answer_timeout_s = check_timeout(answer_timeout_s, "--answer-timeout")
    client, own = None, False
    if scheduler is not None:
        if isinstance(scheduler, str):
            client = connect_scheduler(scheduler, connect_timeout_s=connect_timeout_s,
                                       answer_timeout_s=answer_timeout_s, notice=notice)
            own = True
        else:
            client = scheduler
    try:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"--out {out}: cannot create the directory ({exc.strerror or exc}); allowed: a "
                             "writable directory path", field="--out") from None
        with store.OutputLock(out, notice):
            return _run_locked(spec, out, client, resume, chunk, progress, notice)
    finally:
        if own:
            client.close()


def _run_locked(spec: SweepSpec, out: Path, client: Any, resume: bool, chunk: int | None,
                progress: Callable[[int, int], None] | None, notice: Callable[[str], None]) -> SweepSummary:
    manifest, rejected = _prepare(spec, out, resume, chunk, notice)
    store.clean_temporaries(out)
    size, n_chunks = manifest["chunk_size"], manifest["n_chunks"]
    pending = [i for i in range(n_chunks) if str(i) not in manifest["done"]]
    rows_done = sum(v["rows"] for v in manifest["done"].values())
    if progress is not None:
        progress(rows_done, spec.size)
    t0 = time.perf_counter()
    ran_chunks = ran_rows = 0
    lost: dict[int, str] = {}
    it = _iter_local(spec, manifest, pending) if client is None else _iter_dask(spec, manifest, pending, client)
    for i, table, error in it:
        if table is None:
            lost[i] = error or "unknown error"
            continue
        expected = min(size, spec.size - i * size)
        if table.num_rows != expected:
            lost[i] = f"chunk returned {table.num_rows} rows, expected {expected}"
            continue
        rec = store.write_chunk(out, i, table, spec_hash=manifest["spec_hash"], first_row=i * size, chunk_size=size)
        rec["status"] = _status_counts(table.column("status").to_pylist())
        manifest["done"][str(i)] = rec
        manifest["complete"] = len(manifest["done"]) == n_chunks
        store.write_manifest(out, manifest)
        ran_chunks += 1
        ran_rows += table.num_rows
        rows_done += table.num_rows
        if progress is not None:
            progress(rows_done, spec.size)
    totals: dict[str, int] = {}
    for v in manifest["done"].values():
        for k, c in v["status"].items():
            totals[k] = totals.get(k, 0) + c
    return SweepSummary(out, spec.size, n_chunks, len(manifest["done"]), ran_chunks, ran_rows,
                        time.perf_counter() - t0, lost, totals, rejected)


def read_rows(out: str | Path, *, notice: Callable[[str], None] | None = None) -> Any:
    """The rows of the listed, verified chunks of ``out`` as a pandas DataFrame sorted by ``row``.

    The manifest is validated (an inconsistent one raises :class:`InputError`);
    each listed chunk is verified (:func:`~modeshift.sweep.store.read_chunk`)
    before its rows are used.  A chunk that fails, and every file the manifest
    does not list, is left out with a one-line notice.

    Parameters
    ----------
    out : str or Path
        Sweep directory.
    notice : callable, optional
        ``notice(line)`` for each chunk or file left out (default: :class:`SweepWarning` warnings).
    """
    import pandas as pd

    notice = notice if notice is not None else _warn
    out = Path(out)
    manifest = store.read_manifest(out) if out.is_dir() else None
    if manifest is None:
        raise InputError(f"{out}: holds no sweep ({store.MANIFEST} not found); allowed: a directory written by "
                         "modeshift sweep", field=str(out))
    frames = []
    for k in sorted(manifest["done"], key=int):
        rec = manifest["done"][k]
        try:
            frames.append(store.read_chunk(out, manifest, int(k)).to_pandas())
        except store.ChunkError as exc:
            notice(f"{out}: chunk {k} ({rec['file']}) left out: {exc}; finish with modeshift sweep SPEC --out {out} "
                   "--resume")
    strays = store.stray_files(out, manifest)
    if strays:
        notice(f"{out}: {_count(len(strays), 'file')} not listed in the manifest and not read: {', '.join(strays[:5])}"
               f"{', ...' if len(strays) > 5 else ''}")
    if not frames:
        return pd.DataFrame(columns=manifest["columns"])
    df = pd.concat(frames, ignore_index=True)
    return df.sort_values("row", kind="stable").reset_index(drop=True)
