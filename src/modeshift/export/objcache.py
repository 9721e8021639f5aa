"""Compile one C file to an object file, reusing an earlier identical compile where the user keeps a cache.

Building a generated controller or an FMU compiles the same third-party files (OSQP's generated solver) again for
every controller that holds a QP. With the environment variable ``MODESHIFT_OBJECT_CACHE`` set to a folder,
:func:`compile_object` keeps each object file it compiles there, under a key of everything that decides the
object's bytes, and copies it back instead of compiling when the key comes again:

- the compiler: its resolved path and what ``cc --version`` prints;
- every flag but the include folders and the output file;
- the preprocessed source (``cc -E`` with the same flags and include folders), with the build's folder replaced
  by a placeholder, so that the same files written to two folders share an entry.

This is the rule of ccache's preprocessor mode. Only a compile that succeeded is kept; an entry is written to a
temporary name and renamed into place, so two processes sharing the folder never read half an object. Without
the variable nothing outside the build folder is written.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

__all__ = ["CACHE_ENV", "CompileResult", "compile_object", "object_cache_dir"]

CACHE_ENV = "MODESHIFT_OBJECT_CACHE"
"""The environment variable naming the object cache's folder (unset or empty: no cache)."""


@dataclass(frozen=True)
class CompileResult:
    """What one compile gave.

    Attributes
    ----------
    returncode : int
        The compiler's exit status (0 for an object taken from the cache).
    stderr : str
        Its messages.
    cached : bool
        True where the object was copied from the cache.
    """

    returncode: int
    stderr: str
    cached: bool = False


def object_cache_dir() -> Path | None:
    """The object cache's folder from ``MODESHIFT_OBJECT_CACHE``, or None where it is unset or empty."""
    value = os.environ.get(CACHE_ENV, "")
    return Path(value) if value else None


@functools.lru_cache(maxsize=8)
def _compiler_identity(cc: str) -> str:
    path = shutil.which(cc) or cc
    res = subprocess.run([path, "--version"], capture_output=True, text=True)
    return f"{os.path.realpath(path)}\n{res.stdout}"


def _inside(path: Path | str, root: Path) -> str:
    """path relative to root where it lies inside it, else as given."""
    try:
        return Path(path).resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return str(path)


def _key(cc: str, flags: list[str], includes: list[str], src: str, root: Path) -> str | None:
    """The cache key of compiling src (run in root), or None where the preprocessor fails (the compile then says
    why)."""
    pre = subprocess.run([cc, *flags, *(f"-I{d}" for d in includes), "-E", src], capture_output=True, cwd=root)
    if pre.returncode != 0:
        return None
    text = pre.stdout
    for form in sorted({str(root), str(root.resolve())}, key=len, reverse=True):
        text = text.replace(os.fsencode(form), b"<build>")
    h = hashlib.sha256()
    for part in (_compiler_identity(cc).encode(), "\0".join(flags).encode(), text):
        h.update(len(part).to_bytes(8, "little"))
        h.update(part)
    return h.hexdigest()


def compile_object(cc: str, flags: list[str], includes: list[str], src: Path, obj: Path,
                   root: Path | None = None) -> CompileResult:
    """``cc flags -I<includes> -c src -o obj`` run in ``root``, or the cached object of an identical compile.

    The compiler runs in the build's folder with the paths inside it relative, so that the object (its file
    symbol) is the same whichever folder the build is written to; the cache is described in the module docstring.

    Parameters
    ----------
    cc : str
        The C compiler.
    flags : list of str
        Its flags, without include folders, ``-c`` and ``-o``.
    includes : list of str
        Include folders.
    src : Path
        The C file.
    obj : Path
        The object file to write.
    root : Path, optional
        The build's folder, where the compiler runs; default the folder of ``src``.

    Returns
    -------
    CompileResult

    Raises
    ------
    OSError
        The compiler could not be started.
    """
    cc = shutil.which(cc) or cc
    if os.sep in cc:
        cc = os.path.abspath(cc)  # the compiler runs in root
    root = Path(root) if root is not None else Path(src).parent
    src_rel, inc_rel = _inside(src, root), [_inside(d, root) for d in includes]
    obj = Path(obj).resolve()
    cache = object_cache_dir()
    key = _key(cc, flags, inc_rel, src_rel, root) if cache is not None else None
    entry = cache / key[:2] / (key + ".o") if cache is not None and key is not None else None
    if entry is not None and entry.is_file():
        shutil.copyfile(entry, obj)
        return CompileResult(0, "", cached=True)
    res = subprocess.run([cc, *flags, *(f"-I{d}" for d in inc_rel), "-c", src_rel, "-o", str(obj)],
                         capture_output=True, text=True, cwd=root)
    if res.returncode == 0 and entry is not None:
        entry.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=entry.parent, suffix=".tmp")
        os.close(fd)
        shutil.copyfile(obj, tmp)
        os.replace(tmp, entry)
    return CompileResult(res.returncode, res.stderr)
