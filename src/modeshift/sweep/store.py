"""The sweep's output directory: a lock, Parquet chunks and a manifest, written atomically and verified.

Layout of ``DIR``::

    _lock                   held by the one run writing DIR (pid, host, start time)
    _manifest.json          spec, spec hash, chunk size, finished chunks (size and SHA-256 of each file)
    part-000000.parquet     rows 0 .. chunk-1 (its Parquet metadata: spec hash, chunk, first row, rows)
    part-000001.parquet     ...

One writer: a run takes the lock (:class:`~modeshift.sweep.lock.OutputLock`, an exclusive
``fcntl.flock`` on ``_lock``) before it writes anything and holds it to the
end; a second run on the same directory is refused.  The kernel releases the
lock of a process that dies, even by ``kill -9``; the next run then finds the
dead run's pid, host and start time in ``_lock`` and says that it takes the
lock over.

Each chunk is written to a hidden temporary file, flushed to disk and renamed
over its final name (``os.replace``, atomic on POSIX); the manifest is then
rewritten the same way and records the chunk's file size and SHA-256.  A kill
at any instant leaves every listed chunk complete; a chunk written but not yet
listed is simply run again (its rows are the same, and its file name is its
own, so no row is duplicated).

Nothing is trusted that can be checked.  :func:`read_manifest` validates the
manifest against its schema (types, required keys, ``n_chunks`` equal to
``ceil(total_rows / chunk_size)``, every listed chunk's name, rows and status
counts) and refuses an inconsistent one with one line.  :func:`read_chunk`
verifies a listed chunk before any of its rows is used, in this order: file
size, SHA-256, Parquet footer, the sweep metadata in the file (spec hash,
chunk index, first row, rows, chunk size), the columns and their types, the
row count, and that the ``row`` column is exactly the chunk's range.  Files
that the manifest does not list are never read as rows (:func:`stray_files`
names them).  Names starting with ``_`` or ``.`` are ignored by Parquet
dataset readers, so ``pandas.read_parquet(DIR)`` reads the chunks (and any
other Parquet file put in ``DIR``: :func:`modeshift.sweep.read_rows` reads only
the listed, verified ones).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import stat
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..fileio import describe_mode, read_fd_at_most, write_bytes
from .lock import LOCK, OutputLock

__all__ = ["MANIFEST", "MAX_MANIFEST_BYTES", "LOCK", "FORMAT", "META_KEY", "MAX_CHUNK", "MAX_CHUNKS",
           "chunk_name", "chunk_rows",
           "write_atomic", "encode_chunk", "write_chunk", "read_manifest", "validate_manifest", "write_manifest",
           "clean_temporaries", "read_chunk", "ChunkError", "stray_files", "OutputLock"]

MANIFEST = "_manifest.json"
FORMAT = "modeshift-sweep/2"
"""Format of the manifest and of the chunks' metadata (``/1``: before chunks carried their own metadata)."""
META_KEY = b"modeshift.sweep"
"""Key of the sweep metadata in each chunk's Parquet schema metadata."""

MAX_CHUNK = 100_000
"""Most transitions in one chunk.  A chunk is one batch held in memory while it runs: about 2 kB a transition
for ``baseline`` and ``paper-mpc``, about 350 kB for the constrained MPCs on ``realistic`` (measured), so 100,000
transitions take 0.2 to 35 GB."""
MAX_CHUNKS = 10_000
"""Most chunks in one sweep.  The manifest lists every chunk and is rewritten after each one; 10,000 chunks keep
it near 2 MB."""

MAX_MANIFEST_BYTES = 2000 * MAX_CHUNKS + (1 << 20)
"""Largest manifest read (about 2 kB a chunk for :data:`MAX_CHUNKS` chunks, and 1 MiB for the spec's text)."""

_REPORT_DIR = "_report"
_HEX64 = re.compile(r"[0-9a-f]{64}")
_CHUNK_FILE = re.compile(r"part-(\d{6,})\.parquet")


def chunk_name(i: int) -> str:
    """File name of chunk ``i``.

    Parameters
    ----------
    i : int
        Chunk index (rows ``i * chunk_size`` on).
    """
    return f"part-{i:06d}.parquet"


def chunk_rows(manifest: dict[str, Any], i: int) -> tuple[int, int]:
    """First row and number of rows of chunk ``i`` of a (validated) manifest.

    Parameters
    ----------
    manifest : dict
        The sweep's manifest.
    i : int
        Chunk index.
    """
    size, total = manifest["chunk_size"], manifest["total_rows"]
    first = i * size
    return first, min(size, total - first)


def write_atomic(path: Path, write: Any) -> None:
    """Write ``path`` through a new temporary file in the same directory, then rename (never through a link).

    Parameters
    ----------
    path : Path
        Final file name (a symbolic link there is replaced, not followed).
    write : callable
        ``write(f)`` writes the content into the binary file-like object ``f``.

    Raises
    ------
    modeshift.fileio.WriteError
        The file could not be written (one line naming it, e.g. a full disk).
    """
    import io

    buf = io.BytesIO()
    write(buf)
    write_bytes(path, buf.getvalue(), durable=True)


def _chunk_meta(spec_hash: str, i: int, first_row: int, rows: int, chunk_size: int) -> dict[str, Any]:
    return {"format": FORMAT, "spec_hash": spec_hash, "chunk": i, "first_row": first_row, "rows": rows,
            "chunk_size": chunk_size}


def encode_chunk(table: Any, *, spec_hash: str, i: int, first_row: int, chunk_size: int) -> bytes:
    """The Parquet bytes of chunk ``i``, its sweep metadata in the schema metadata under :data:`META_KEY`.

    Parameters
    ----------
    table : pyarrow.Table
        The chunk's rows.
    spec_hash : str
        The sweep's spec hash.
    i : int
        Chunk index.
    first_row : int
        Index of the chunk's first row.
    chunk_size : int
        The sweep's chunk size.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    meta = _chunk_meta(spec_hash, i, first_row, table.num_rows, chunk_size)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), META_KEY: json.dumps(meta).encode()})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def write_chunk(out: Path, i: int, table: Any, *, spec_hash: str, first_row: int,
                chunk_size: int) -> dict[str, Any]:
    """Write chunk ``i`` atomically; return its manifest record (without the status counts).

    Parameters
    ----------
    out : Path
        Sweep directory.
    i : int
        Chunk index.
    table : pyarrow.Table
        The chunk's rows.
    spec_hash : str
        The sweep's spec hash (written into the file's metadata).
    first_row : int
        Index of the chunk's first row.
    chunk_size : int
        The sweep's chunk size.

    Returns
    -------
    dict
        ``file``, ``rows``, ``bytes`` and ``sha256`` of the written file.
    """
    blob = encode_chunk(table, spec_hash=spec_hash, i=i, first_row=first_row, chunk_size=chunk_size)
    name = chunk_name(i)
    write_atomic(out / name, lambda f: f.write(blob))
    return {"file": name, "rows": table.num_rows, "bytes": len(blob), "sha256": hashlib.sha256(blob).hexdigest()}


# --- the manifest -------------------------------------------------------------------------------------------------

_KEYS = ("format", "spec_hash", "spec", "spec_text", "varied", "total_rows", "chunk_size", "n_chunks", "columns",
         "done", "complete")
_DONE_KEYS = ("file", "rows", "bytes", "sha256", "status")


def _short(v: Any, limit: int = 60) -> str:
    r = repr(v)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def validate_manifest(m: Any, where: str) -> dict[str, Any]:
    """Check a manifest read from JSON against the schema; return it or raise :class:`InputError` (one line).

    Parameters
    ----------
    m : object
        The parsed JSON.
    where : str
        The manifest's name in messages (``"<dir>/_manifest.json"``).

    Returns
    -------
    dict
        ``m``, whose keys, types and chunk records are consistent.
    """
    tail = "allowed: a manifest as modeshift sweep wrote it (restore it, or run the sweep again into a new --out)"

    def bad(key: str, msg: str) -> InputError:
        return InputError(f"{where}: {key}: {msg}; {tail}", field=where)

    if not isinstance(m, dict):
        raise InputError(f"{where}: got a JSON {type(m).__name__}; {tail}", field=where)
    fmt = m.get("format")
    if fmt != FORMAT:
        if isinstance(fmt, str) and fmt.startswith("modeshift-sweep/"):
            raise InputError(f"{where}: format {fmt!r} (written by an earlier modeshift, whose chunks cannot be "
                             f"verified); allowed: {FORMAT!r} (run the sweep again into a new --out)", field=where)
        raise bad("format", f"got {_short(fmt)}, not a modeshift sweep manifest")
    missing = [k for k in _KEYS if k not in m]
    if missing:
        raise bad(missing[0], "missing")
    unknown = sorted(set(m) - set(_KEYS))
    if unknown:
        raise bad(unknown[0], "unknown key")
    if not (isinstance(m["spec_hash"], str) and _HEX64.fullmatch(m["spec_hash"])):
        raise bad("spec_hash", f"got {_short(m['spec_hash'])}, not 64 hexadecimal digits")
    spec = m["spec"]
    if not isinstance(spec, dict):
        raise bad("spec", f"got {_short(spec)}, not a table")
    for k, t in (("scenario", str), ("controller", str), ("set", dict), ("grid", dict)):
        if not isinstance(spec.get(k), t):
            raise bad(f"spec.{k}", f"got {_short(spec.get(k))}, not a {t.__name__}")
    mc = spec.get("monte_carlo", "missing")
    if mc is not None and not (isinstance(mc, dict) and _is_int(mc.get("n")) and mc["n"] >= 1):
        raise bad("spec.monte_carlo", f"got {_short(mc)}, not null or a table with an integer n >= 1")
    for k, v in spec["grid"].items():
        if not (isinstance(v, list) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                  for x in v)):
            raise bad(f"spec.grid.{k}", f"got {_short(v)}, not a non-empty list of numbers")
    if not isinstance(m["spec_text"], str):
        raise bad("spec_text", f"got {_short(m['spec_text'])}, not a string")
    varied = m["varied"]
    expected_varied = list(spec["grid"]) + [k for k in (mc or {}) if k not in ("n", "seed")]
    if not (isinstance(varied, list) and all(isinstance(v, str) for v in varied) and len(set(varied)) == len(varied)):
        raise bad("varied", f"got {_short(varied)}, not a list of distinct names")
    if sorted(varied) != sorted(expected_varied):  # the manifest's tables are written with sorted keys
        raise bad("varied", f"got {_short(varied)}, but the spec varies {_short(expected_varied)}")
    for k in ("total_rows", "chunk_size", "n_chunks"):
        if not (_is_int(m[k]) and m[k] >= 1):
            raise bad(k, f"got {_short(m[k])}, not an integer >= 1")
    total, size, n_chunks = m["total_rows"], m["chunk_size"], m["n_chunks"]
    spec_rows = math.prod(len(v) for v in spec["grid"].values()) * (mc["n"] if mc else 1)
    if total != spec_rows:
        raise bad("total_rows", f"got {total}, but the spec has {spec_rows} transitions")
    if n_chunks != math.ceil(total / size):
        raise bad("chunk_size", f"got {size} with total_rows {total} and n_chunks {n_chunks}, which need "
                  f"chunk_size {math.ceil(total / n_chunks)}")
    cols = m["columns"]
    if not (isinstance(cols, list) and all(isinstance(c, str) for c in cols) and len(set(cols)) == len(cols)
            and cols[: len(varied) + 3] == ["row", *varied, "seed", "draw"] and cols[-1:] == ["status"]):
        raise bad("columns", f"got {_short(cols)}, not row, the varied names, seed, draw, the metrics, status")
    done = m["done"]
    if not isinstance(done, dict):
        raise bad("done", f"got {_short(done)}, not a table of chunk index to record")
    for k, rec in done.items():
        if not (k.isdigit() and str(int(k)) == k and int(k) < n_chunks):
            raise bad("done", f"got chunk {k!r}; allowed chunk indices 0 to {n_chunks - 1}")
        i = int(k)
        key = f"done.{k}"
        if not (isinstance(rec, dict) and sorted(rec) == sorted(_DONE_KEYS)):
            raise bad(key, f"got {_short(rec)}, not a record with {', '.join(_DONE_KEYS)}")
        if rec["file"] != chunk_name(i):
            raise bad(f"{key}.file", f"got {_short(rec['file'])}, not {chunk_name(i)}")
        rows = min(size, total - i * size)
        if not (_is_int(rec["rows"]) and rec["rows"] == rows):
            raise bad(f"{key}.rows", f"got {_short(rec['rows'])}; chunk {i} of {size} rows holds {rows}")
        if not (_is_int(rec["bytes"]) and rec["bytes"] >= 1):
            raise bad(f"{key}.bytes", f"got {_short(rec['bytes'])}, not an integer >= 1")
        if not (isinstance(rec["sha256"], str) and _HEX64.fullmatch(rec["sha256"])):
            raise bad(f"{key}.sha256", f"got {_short(rec['sha256'])}, not 64 hexadecimal digits")
        st = rec["status"]
        if not (isinstance(st, dict) and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0
                                             for v in st.values()) and sum(st.values()) == rows):
            raise bad(f"{key}.status", f"got {_short(st)}, not counts of the {rows} rows by status")
    if not isinstance(m["complete"], bool):
        raise bad("complete", f"got {_short(m['complete'])}, not true or false")
    return m


def read_manifest(out: Path) -> dict[str, Any] | None:
    """The validated manifest of ``out`` (None if there is none); raise :class:`InputError` (one line) if invalid.

    Parameters
    ----------
    out : Path
        Sweep directory.
    """
    p = Path(out) / MANIFEST
    where = str(p)
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        return None
    if not stat.S_ISREG(st.st_mode):  # a link is not followed: nothing outside the folder is read
        raise InputError(f"{where}: is {describe_mode(st.st_mode)}; allowed: the manifest modeshift sweep wrote (a "
                         "regular file)", field=where)
    size = st.st_size
    limit = MAX_MANIFEST_BYTES
    if size > limit:
        raise InputError(f"{where}: {size} bytes; allowed: at most {limit} (a manifest of at most {MAX_CHUNKS} "
                         "chunks)", field=where)
    try:
        m = json.loads(_read_no_follow(p, limit + 1).decode("utf-8"))
    except OSError as exc:
        raise InputError(f"{where}: cannot be read ({exc.strerror or exc}); allowed: the manifest modeshift sweep "
                         "wrote (a regular file)", field=where) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{where}: not valid JSON ({exc}); allowed: the manifest modeshift sweep wrote (restore "
                         "it, or run the sweep again into a new --out)", field=where) from None
    return validate_manifest(m, where)


def _read_no_follow(path: Path, max_bytes: int) -> bytes:
    """At most ``max_bytes`` of a regular file, opened without following a link or blocking on a FIFO."""
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(0, "not a regular file")
        return read_fd_at_most(fd, max_bytes)
    finally:
        os.close(fd)


def write_manifest(out: Path, manifest: dict[str, Any]) -> None:
    """Rewrite the manifest atomically.

    Parameters
    ----------
    out : Path
        Sweep directory.
    manifest : dict
        The manifest (JSON-able).
    """
    blob = (json.dumps(manifest, indent=1, sort_keys=True) + "\n").encode()
    write_atomic(out / MANIFEST, lambda f: f.write(blob))


def clean_temporaries(out: Path) -> None:
    """Remove temporary files left by a killed run (call it only while holding the lock).

    Parameters
    ----------
    out : Path
        Sweep directory.
    """
    for p in out.glob(".*.tmp"):
        p.unlink(missing_ok=True)


# --- verified chunks ----------------------------------------------------------------------------------------------


class ChunkError(Exception):
    """A listed chunk failed verification; the message says why (one line)."""


def _expected_schema(manifest: dict[str, Any]) -> list[tuple[str, str]]:
    types = {"row": "int64", "seed": "int64", "draw": "int64", "status": "string"}
    return [(c, types.get(c, "double")) for c in manifest["columns"]]


def read_chunk(out: Path, manifest: dict[str, Any], i: int, *, columns: list[str] | None = None) -> Any:
    """Chunk ``i`` of the sweep in ``out``, verified; raise :class:`ChunkError` if it fails a check.

    The checks run in order and nothing past a failed one is read: the file
    exists, its size and SHA-256 are those the manifest recorded, its Parquet
    footer reads, its sweep metadata names this sweep's spec hash, this chunk,
    its first row, row count and chunk size, its columns and types are the
    manifest's, it holds the expected number of rows, and its ``row`` column is
    exactly ``first_row .. first_row + rows - 1``.

    Parameters
    ----------
    out : Path
        Sweep directory.
    manifest : dict
        Its validated manifest; chunk ``i`` must be listed in ``done``.
    i : int
        Chunk index.
    columns : list of str, optional
        Columns to read (``row`` is always checked); None: all.

    Returns
    -------
    pyarrow.Table
    """
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    rec = manifest["done"][str(i)]
    path = Path(out) / rec["file"]
    first, rows = chunk_rows(manifest, i)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        raise ChunkError("missing") from None
    if not stat.S_ISREG(st.st_mode):  # a link is not followed: nothing outside the folder is read
        raise ChunkError(f"not the file the sweep wrote: it is {describe_mode(st.st_mode)}")
    if st.st_size != rec["bytes"]:
        what = "empty" if st.st_size == 0 else ("truncated" if st.st_size < rec["bytes"] else "overwritten")
        raise ChunkError(f"{what}: {st.st_size} bytes, the manifest recorded {rec['bytes']}")
    try:
        blob = _read_no_follow(path, rec["bytes"] + 1)
    except OSError as exc:
        raise ChunkError(f"cannot be read ({exc.strerror or exc})") from None
    if len(blob) != rec["bytes"]:
        raise ChunkError(f"changed while read: {len(blob)} bytes, the manifest recorded {rec['bytes']}")
    if hashlib.sha256(blob).hexdigest() != rec["sha256"]:
        raise ChunkError("overwritten or corrupt: its SHA-256 is not the one the manifest recorded")
    try:
        pf = pq.ParquetFile(pa.BufferReader(blob))
        schema = pf.schema_arrow
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds for a bad file
        raise ChunkError(f"not a readable Parquet file ({type(exc).__name__}: {str(exc)[:120]})") from None
    raw = (schema.metadata or {}).get(META_KEY)
    try:
        meta = json.loads(raw.decode()) if raw is not None else None
    except (UnicodeDecodeError, json.JSONDecodeError):
        meta = None
    if not isinstance(meta, dict):
        raise ChunkError("no sweep metadata in the file (not a chunk written by modeshift sweep)")
    if meta.get("spec_hash") != manifest["spec_hash"]:
        raise ChunkError(f"from another sweep (spec hash {str(meta.get('spec_hash'))[:12]} in the file, "
                         f"{manifest['spec_hash'][:12]} here)")
    want = _chunk_meta(manifest["spec_hash"], i, first, rows, manifest["chunk_size"])
    for k in ("chunk", "first_row", "rows", "chunk_size"):
        if meta.get(k) != want[k]:
            raise ChunkError(f"the file says {k} {_short(meta.get(k))}, chunk {i} has {want[k]}")
    got = [(f.name, str(f.type)) for f in schema]
    if got != _expected_schema(manifest):
        raise ChunkError(f"columns {_short([n for n, _ in got])} with types {_short([t for _, t in got])}, "
                         "not the manifest's")
    if pf.metadata.num_rows != rows:
        raise ChunkError(f"{pf.metadata.num_rows} rows, chunk {i} has {rows}")
    try:
        row = pf.read(columns=["row"]).column("row").to_numpy()
    except Exception as exc:  # noqa: BLE001
        raise ChunkError(f"its row column does not read ({type(exc).__name__}: {str(exc)[:120]})") from None
    if not np.array_equal(row, np.arange(first, first + rows, dtype=np.int64)):
        raise ChunkError(f"its row column is not exactly rows {first} to {first + rows - 1}")
    try:
        table = pf.read(columns=columns)
    except Exception as exc:  # noqa: BLE001
        raise ChunkError(f"its data does not read ({type(exc).__name__}: {str(exc)[:120]})") from None
    return table.replace_schema_metadata(None)


def stray_files(out: Path, manifest: dict[str, Any] | None) -> list[str]:
    """Names in ``out`` that are neither the sweep's own files nor chunks the manifest lists (sorted).

    Names starting with ``_`` or ``.`` (the manifest, the lock, the report's folder, temporaries) are not
    counted: Parquet dataset readers skip them too.

    Parameters
    ----------
    out : Path
        Sweep directory.
    manifest : dict or None
        Its validated manifest.
    """
    listed = {rec["file"] for rec in (manifest or {}).get("done", {}).values()}
    return sorted(p.name for p in Path(out).iterdir() if p.name[:1] not in ("_", ".") and p.name not in listed)
