"""Sweep folders never lose or mix a row: one writer, verified resume and reading, hand-edited manifests refused.

Each test breaks a sweep folder the way a user, a crash or a second run would, and checks that the damage is
refused or repaired: a refusal is one line naming the field (exit code 2 on the command line), a repair ends with
exactly the rows of an uninterrupted run (DataFrames compared exactly).  The inputs of a sweep are checked in
``tests/test_sweep_integrity_inputs.py``, the report's labels in ``tests/test_sweep_integrity_report.py``; what
the three share is ``tests/_sweep_fixtures.py``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import math
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from modeshift.cli import app
from modeshift.errors import InputError
from modeshift.report.sweep import sweep_report
from modeshift.sweep import read_rows, run_sweep, store

_spec = importlib.util.spec_from_file_location("_sweep_fixtures", Path(__file__).with_name("_sweep_fixtures.py"))
sf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sf)  # the sweep file, its reference runs and the one-line check the modules share
SPEC, CHUNK, TOTAL, spec_of, one_line, _quiet = sf.SPEC, sf.CHUNK, sf.TOTAL, sf.spec_of, sf.one_line, sf.quiet_console
reference = sf.reference


class Notices(list):
    """Collects the one-line notices of a run."""

    def __call__(self, line: str) -> None:
        assert one_line(line), line
        self.append(line)


def copy_of(reference, tmp_path, name="s7") -> Path:
    out = tmp_path / "out"
    shutil.copytree(reference[name], out)
    return out


def manifest_of(out: Path) -> dict:
    return json.loads((out / store.MANIFEST).read_text())


def save_manifest(out: Path, m) -> None:
    (out / store.MANIFEST).write_text(json.dumps(m))


def relist(out: Path, i: int) -> None:
    """Make the manifest's record of chunk ``i`` agree with the file now there (size, SHA-256)."""
    m = manifest_of(out)
    blob = (out / store.chunk_name(i)).read_bytes()
    m["done"][str(i)].update(bytes=len(blob), sha256=hashlib.sha256(blob).hexdigest())
    save_manifest(out, m)


def snapshot(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}


# --- 1. one writer --------------------------------------------------------------------------------------------------


def test_two_writers_racing_on_one_fresh_folder_one_is_refused_every_time(reference, tmp_path):
    """20 races of two sweeps with different seeds on one new folder: one writes, the other is refused, and the
    folder holds exactly the winner's rows and manifest (before the lock: both exited 0 and mixed their rows)."""
    specs = {7: spec_of(7), 8: spec_of(8)}
    rows = {7: reference["rows7"], 8: reference["rows8"]}
    lock_refusals = 0
    for k in range(20):
        out = tmp_path / f"race{k}"
        barrier = threading.Barrier(2)
        result: dict[int, object] = {}

        def go(seed: int, out=out, barrier=barrier, result=result) -> None:
            barrier.wait()
            try:
                result[seed] = run_sweep(specs[seed], out, chunk=CHUNK, notice=Notices())
            except InputError as exc:
                result[seed] = exc

        threads = [threading.Thread(target=go, args=(s,)) for s in (7, 8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
        won = [s for s, r in result.items() if not isinstance(r, Exception)]
        lost = [r for r in result.values() if isinstance(r, Exception)]
        assert len(won) == 1 and len(lost) == 1, result
        msg = str(lost[0])
        assert one_line(msg) and msg.startswith(f"--out {out}:"), msg
        assert "another modeshift sweep is writing to it" in msg or "holds a sweep already" in msg, msg
        lock_refusals += "another modeshift sweep is writing to it" in msg
        m = manifest_of(out)
        assert m["spec"]["monte_carlo"]["seed"] == won[0] and m["complete"]
        pd.testing.assert_frame_equal(read_rows(out), rows[won[0]], check_exact=True)
        assert not (out / store.LOCK).exists()
    assert lock_refusals >= 1, "no race overlapped: the lock was never exercised"


def test_second_process_refused_while_the_first_holds_the_lock_then_lock_of_a_killed_run_taken_over(
        tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys; from pathlib import Path; from modeshift.sweep.store import OutputLock; "
         f"OutputLock(Path({str(out)!r})).acquire(); print('locked', flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        spec_file = tmp_path / "s.toml"
        spec_file.write_text(SPEC.format(seed=7))
        res = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", str(out), "--no-progress"])
        assert res.exit_code == 2, res.output
        err = res.stderr.strip()
        assert one_line(err) and "another modeshift sweep is writing to it" in err
        assert f"pid {holder.pid}" in err
        assert sorted(p.name for p in out.iterdir()) == [store.LOCK]  # nothing else written
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=30)
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait(timeout=30)
        holder.stdout.close()
        holder.stdin.close()
    res = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", str(out), "--chunk", str(CHUNK),
                                   "--no-progress"])
    assert res.exit_code == 0, res.output
    notices = [ln for ln in res.stderr.splitlines() if ln.startswith("notice:")]
    assert len(notices) == 1 and f"pid {holder.pid}" in notices[0] and "is gone" in notices[0], res.stderr
    assert len(read_rows(out)) == TOTAL and not (out / store.LOCK).exists()


# --- 2. resume verifies every listed chunk --------------------------------------------------------------------------


def _truncate(out, i):
    p = out / store.chunk_name(i)
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def _empty(out, i):
    (out / store.chunk_name(i)).write_bytes(b"")


def _garbage_same_size(out, i):
    p = out / store.chunk_name(i)
    p.write_bytes(np.random.default_rng(1).bytes(p.stat().st_size))


def _garbage_listed(out, i):  # garbage whose size and SHA-256 the manifest was made to agree with
    (out / store.chunk_name(i)).write_bytes(b"not parquet at all " * 50)
    relist(out, i)


def _flip_one_byte(out, i):
    p = out / store.chunk_name(i)
    b = bytearray(p.read_bytes())
    b[len(b) // 2] ^= 0xFF
    p.write_bytes(bytes(b))


def _missing(out, i):
    (out / store.chunk_name(i)).unlink()


def _foreign(out, i, other):  # the same chunk of a sweep with another seed, listed as if it were ours
    shutil.copyfile(other / store.chunk_name(i), out / store.chunk_name(i))
    relist(out, i)


def _duplicated(out, i):  # chunk i-1's file copied over chunk i, listed as if it were chunk i
    shutil.copyfile(out / store.chunk_name(i - 1), out / store.chunk_name(i))
    relist(out, i)


def _rows_shifted(out, i):  # right metadata, wrong row numbers
    import pyarrow as pa
    import pyarrow.parquet as pq

    m = manifest_of(out)
    t = pq.read_table(out / store.chunk_name(i))
    t = t.set_column(0, "row", pa.array(t.column("row").to_numpy() + 1))
    blob = store.encode_chunk(t.replace_schema_metadata(None), spec_hash=m["spec_hash"], i=i, first_row=i * CHUNK,
                              chunk_size=CHUNK)
    (out / store.chunk_name(i)).write_bytes(blob)
    relist(out, i)


def _no_metadata(out, i):  # a plain Parquet file with the right rows, as an earlier modeshift wrote
    import pyarrow.parquet as pq

    t = pq.read_table(out / store.chunk_name(i)).replace_schema_metadata(None)
    pq.write_table(t, out / store.chunk_name(i))
    relist(out, i)


CORRUPTIONS = {
    "truncated": (_truncate, "truncated"),
    "empty": (_empty, "empty"),
    "garbage": (_garbage_same_size, "SHA-256"),
    "garbage listed": (_garbage_listed, "not a readable Parquet file"),
    "one byte flipped": (_flip_one_byte, "SHA-256"),
    "missing": (_missing, "missing"),
    "foreign": (None, "from another sweep"),
    "duplicated": (_duplicated, "the file says chunk 1, chunk 2 has 2"),
    "rows shifted": (_rows_shifted, "row column is not exactly rows 8 to 11"),
    "no metadata": (_no_metadata, "no sweep metadata"),
}


@pytest.mark.parametrize("kind", list(CORRUPTIONS))
def test_resume_verifies_listed_chunks_and_computes_failing_ones_again(kind, reference, tmp_path):
    out = copy_of(reference, tmp_path)
    corrupt, reason = CORRUPTIONS[kind]
    if corrupt is None:
        _foreign(out, 2, reference["s8"])
    else:
        corrupt(out, 2)
    # reading before the repair: the chunk is left out with a notice, the other rows are exact
    seen = Notices()
    partial = read_rows(out, notice=seen)
    assert len(seen) == 1 and "chunk 2" in seen[0] and reason in seen[0], seen
    expected = reference["rows7"][reference["rows7"]["row"] // CHUNK != 2].reset_index(drop=True)
    pd.testing.assert_frame_equal(partial, expected, check_exact=True)
    # the repair
    notes = Notices()
    s = run_sweep(spec_of(7), out, resume=True, notice=notes)
    assert list(s.rejected) == [2] and reason in s.rejected[2], s.rejected
    assert any("chunk 2 (part-000002.parquet) failed verification" in n and reason in n for n in notes), notes
    assert s.complete and s.ran_chunks == 1 and s.ran_rows == CHUNK
    pd.testing.assert_frame_equal(read_rows(out, notice=Notices()), reference["rows7"], check_exact=True)
    assert manifest_of(out) == manifest_of(reference["s7"])
    assert (out / store.chunk_name(2)).read_bytes() == (reference["s7"] / store.chunk_name(2)).read_bytes()


def test_resume_of_a_sound_folder_verifies_and_runs_nothing(reference, tmp_path):
    out = copy_of(reference, tmp_path)
    before = snapshot(out)
    notes = Notices()
    s = run_sweep(spec_of(7), out, resume=True, notice=notes)
    assert s.complete and s.ran_chunks == 0 and not s.rejected and not notes
    assert snapshot(out) == before


def test_status_counts_edited_in_the_manifest_are_caught_and_the_chunk_recomputed(reference, tmp_path):
    out = copy_of(reference, tmp_path)
    m = manifest_of(out)
    assert m["done"]["1"]["status"] == {"ok": CHUNK}
    m["done"]["1"]["status"] = {"ok": CHUNK - 1, "failed": 1}
    save_manifest(out, m)
    s = run_sweep(spec_of(7), out, resume=True, notice=Notices())
    assert list(s.rejected) == [1] and "status counts" in s.rejected[1]
    assert s.status_counts == {"ok": TOTAL}
    pd.testing.assert_frame_equal(read_rows(out), reference["rows7"], check_exact=True)


def test_unlisted_files_are_never_read_as_rows(reference, tmp_path):
    out = copy_of(reference, tmp_path)
    shutil.copyfile(out / store.chunk_name(1), out / "part-000001 (copy).parquet")  # duplicated chunk
    shutil.copyfile(reference["s8"] / store.chunk_name(0), out / "part-000099.parquet")  # foreign chunk
    (out / "notes.txt").write_text("stray")
    seen = Notices()
    pd.testing.assert_frame_equal(read_rows(out, notice=seen), reference["rows7"], check_exact=True)
    assert len(seen) == 1 and "3 files not listed in the manifest and not read" in seen[0], seen
    for name in ("part-000001 (copy).parquet", "part-000099.parquet", "notes.txt"):
        assert name in seen[0]
    notes = Notices()
    s = run_sweep(spec_of(7), out, resume=True, notice=notes)
    assert s.ran_chunks == 0 and len(notes) == 1 and "left alone and never read as rows" in notes[0]
    assert (out / "notes.txt").exists()  # a user's file is never removed
    # the report reads the verified rows only and names the stray files
    lines: list[str] = []
    rep = sweep_report(out, top=1, png_dir=tmp_path / "png", console=_quiet(tmp_path), notice=lines.append)
    assert sum(rep["status"].values()) == TOTAL and len(lines) == 1 and "notes.txt" in lines[0]


def test_a_chunk_written_but_not_listed_is_computed_again_and_replaced(reference, tmp_path):
    out = copy_of(reference, tmp_path)
    m = manifest_of(out)
    del m["done"]["4"]  # as after a kill between writing chunk 4 and listing it
    m["complete"] = False
    save_manifest(out, m)
    (out / store.chunk_name(4)).write_bytes(b"half-written by someone else")
    notes = Notices()
    s = run_sweep(spec_of(7), out, resume=True, notice=notes)
    assert s.ran_chunks == 1 and not s.rejected
    assert len(notes) == 1
    assert "1 chunk file not listed in the manifest, computed again and replaced: part-000004.parquet" in notes[0]
    pd.testing.assert_frame_equal(read_rows(out), reference["rows7"], check_exact=True)


def test_sweep_report_on_a_corrupt_chunk_warns_and_says_incomplete(reference, tmp_path):
    out = copy_of(reference, tmp_path)
    _garbage_same_size(out, 3)
    res = CliRunner().invoke(app, ["sweep-report", str(out), "--png-dir", str(tmp_path / "png")])
    assert res.exit_code == 0, res.output
    assert "Traceback" not in res.output
    warnings_ = [ln for ln in res.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warnings_) == 1 and "chunk 3" in warnings_[0] and "--resume" in warnings_[0]
    assert f"{TOTAL - CHUNK} of {TOTAL} transitions (incomplete" in res.stdout


# --- 2c. hand-edited manifests are refused, never guessed -----------------------------------------------------------


def _chunk_size_halved(m):  # chunk_size edited by hand and one chunk deleted
    m["chunk_size"] = CHUNK // 2
    del m["done"]["4"]


def _chunk_size_and_n_chunks(m):  # consistent totals, but the listed chunks hold more rows than such chunks
    m["chunk_size"] = CHUNK // 2
    m["n_chunks"] = math.ceil(TOTAL / (CHUNK // 2))


def _drop(key):
    def f(m):
        del m[key]
    return f


def _set(key, value):
    def f(m):
        m[key] = value
    return f


def _set_done(i, key, value):
    def f(m):
        m["done"][str(i)][key] = value
    return f


MANIFEST_EDITS = {
    "chunk_size halved, a chunk deleted": (_chunk_size_halved, "chunk_size: got 2"),
    "chunk_size and n_chunks changed": (_chunk_size_and_n_chunks, "done.0.rows: got 4"),
    "missing spec_hash": (_drop("spec_hash"), "spec_hash: missing"),
    "missing done": (_drop("done"), "done: missing"),
    "total_rows a string": (_set("total_rows", "20"), "total_rows: got '20'"),
    "chunk_size a float": (_set("chunk_size", 4.0), "chunk_size: got 4.0"),
    "total_rows changed": (_set("total_rows", 19), "total_rows: got 19"),
    "done a list": (_set("done", [1, 2]), "done: got [1, 2]"),
    "done key not an index": (lambda m: m["done"].update({"x": m["done"]["0"]}), "done: got chunk 'x'"),
    "done chunk beyond n_chunks": (lambda m: m["done"].update({"5": m["done"]["0"]}), "done: got chunk '5'"),
    "file name changed": (_set_done(1, "file", "../../elsewhere.parquet"), "done.1.file"),
    "sha256 not hex": (_set_done(1, "sha256", "zz"), "done.1.sha256"),
    "rows changed": (_set_done(1, "rows", 5), "done.1.rows: got 5"),
    "unknown key": (_set("extra", 1), "extra: unknown key"),
    "older format": (_set("format", "modeshift-sweep/1"), "written by an earlier modeshift"),
    "not a sweep": (_set("format", "something"), "format: got 'something'"),
    "varied changed": (_set("varied", ["controller.r_w2"]), "varied: got"),
}


@pytest.mark.parametrize("kind", list(MANIFEST_EDITS))
def test_hand_edited_manifest_is_refused_with_one_line_and_nothing_changes(kind, reference, tmp_path):
    out = copy_of(reference, tmp_path)
    m = manifest_of(out)
    edit, needle = MANIFEST_EDITS[kind]
    edit(m)
    save_manifest(out, m)
    before = snapshot(out)
    where = f"{out / store.MANIFEST}: "
    for call in (lambda: run_sweep(spec_of(7), out, resume=True), lambda: read_rows(out)):
        with pytest.raises(InputError) as ei:
            call()
        msg = str(ei.value)
        assert one_line(msg) and msg.startswith(where) and needle in msg, msg
    assert snapshot(out) == before


@pytest.mark.parametrize("content", ["[1, 2, 3]", '"a string"', "{not json", "", "\xff\xfe"])
def test_manifest_that_is_not_an_object_is_refused(content, reference, tmp_path):
    out = copy_of(reference, tmp_path)
    (out / store.MANIFEST).write_bytes(content.encode("latin-1"))
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(SPEC.format(seed=7))
    for argv in (["sweep", str(spec_file), "--out", str(out), "--resume", "--no-progress"],
                 ["sweep-report", str(out)]):
        res = CliRunner().invoke(app, argv)
        assert res.exit_code == 2, res.output
        assert one_line(res.stderr) and str(out / store.MANIFEST) in res.stderr and "Traceback" not in res.output
