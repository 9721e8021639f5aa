"""The object cache of the C builds (modeshift.export.objcache): an identical compile is copied, anything that
decides the object is in its key, a failed compile is never kept, and without the variable nothing is written."""

import ctypes
import subprocess

import pytest

from modeshift.export.cbuild import find_compiler
from modeshift.export.objcache import CACHE_ENV, compile_object

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler (cc/gcc) on this machine")

FLAGS = ["-std=c99", "-O2", "-fPIC"]


def _write(folder, gain="2.0"):
    (folder / "inc").mkdir(parents=True)
    (folder / "inc" / "gain.h").write_text(f"#define GAIN {gain}\n")
    (folder / "scale.c").write_text('#include "gain.h"\ndouble scale(double x) { return GAIN * x; }\n')
    return folder / "scale.c"


def _compile(folder, obj_name="scale.o", flags=FLAGS):
    return compile_object(find_compiler(), list(flags), [str(folder / "inc")], folder / "scale.c", folder / obj_name,
                          root=folder)


def _scale(folder, obj):
    lib = folder / "libscale.so"
    subprocess.run([find_compiler(), "-shared", "-o", str(lib), str(obj)], check=True)
    f = ctypes.CDLL(str(lib)).scale
    f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double]
    return f(3.0)


def test_the_same_files_in_another_folder_are_copied_and_give_the_same_object(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    _write(tmp_path / "a")
    _write(tmp_path / "b")
    first, second = _compile(tmp_path / "a"), _compile(tmp_path / "b")
    assert first.returncode == 0 and not first.cached
    assert second.returncode == 0 and second.cached
    assert (tmp_path / "a" / "scale.o").read_bytes() == (tmp_path / "b" / "scale.o").read_bytes()
    assert _scale(tmp_path / "b", tmp_path / "b" / "scale.o") == 6.0
    # the compiler runs in the build's folder with relative paths: an uncached compile elsewhere gives the same bytes
    monkeypatch.delenv(CACHE_ENV)
    _write(tmp_path / "c")
    assert not _compile(tmp_path / "c").cached
    assert (tmp_path / "c" / "scale.o").read_bytes() == (tmp_path / "a" / "scale.o").read_bytes()


def test_an_included_header_and_the_flags_are_in_the_key(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    _write(tmp_path / "a")
    _write(tmp_path / "b", gain="5.0")  # only the header differs
    assert not _compile(tmp_path / "a").cached
    assert not _compile(tmp_path / "b").cached
    assert _scale(tmp_path / "b", tmp_path / "b" / "scale.o") == 15.0
    assert not _compile(tmp_path / "a", "scale_O0.o", ["-std=c99", "-O0", "-fPIC"]).cached
    assert _compile(tmp_path / "a", "again.o").cached


def test_a_failed_compile_says_why_and_is_not_kept(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    _write(tmp_path / "a")
    (tmp_path / "a" / "scale.c").write_text("double scale(double x) { return x * ; }\n")
    for _ in range(2):
        res = _compile(tmp_path / "a")
        assert res.returncode != 0 and not res.cached and "scale.c" in res.stderr
    assert not list((tmp_path / "cache").rglob("*.o"))


def test_without_the_variable_nothing_is_written_but_the_object(tmp_path, monkeypatch):
    monkeypatch.delenv(CACHE_ENV, raising=False)
    _write(tmp_path / "a")
    before = {p for p in tmp_path.rglob("*")}
    assert not _compile(tmp_path / "a").cached
    assert {p for p in tmp_path.rglob("*")} - before == {tmp_path / "a" / "scale.o"}
