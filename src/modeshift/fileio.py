"""The files the commands read and write: checked before any work, written without following links.

Every output a command names (``--out FOLDER``, ``--write FILE``) is checked before anything runs:
a folder is an existing folder or a new path whose nearest existing parent is a folder; a file is a
new file in a folder, or an existing regular file (of bounded size where the command reads it
first).  Devices, FIFOs, sockets, folders given for files and files given for folders are refused
in one line naming the option and what is allowed (:class:`~modeshift.errors.InputError`, exit
code 2); so is, before any work, an entry the command writes inside its folder that it could not
write (a folder or a FIFO where a file goes, a link or a file where a sub-folder goes:
:func:`check_output_entries`).  Input files are read only if they are regular files of bounded size
(:func:`read_input_bytes`), so that ``/dev/zero`` or a FIFO is refused instead of read forever.

Every file is written by :func:`write_bytes`: the content goes to a temporary file created in the
target's folder with ``O_CREAT | O_EXCL | O_NOFOLLOW`` (it cannot be a link or an existing file),
is flushed, and is renamed over the target (``os.replace``, atomic on POSIX).  A target that is a
symbolic link is replaced by the file, never written through, so no file outside the output folder
is touched; a sub-folder that a command creates inside its output folder must not be a link
(:func:`make_dir`).  A write that fails (a full disk, a file-size limit) raises
:class:`WriteError`, one line naming the file: ``cannot write runs/x.parquet: No space left on
device``.
"""

from __future__ import annotations

import io
import os
import secrets
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import InputError

__all__ = ["MAX_TUNED_BYTES", "MAX_TEXT_INPUT_BYTES", "WriteError", "describe_mode", "check_output_file",
           "check_output_dir", "check_output_entries", "check_input_file", "read_input_bytes", "make_dir",
           "write_bytes", "write_text",
           "read_fd_at_most", "save_figure"]

MAX_TUNED_BYTES = 1 << 20
"""Largest existing file a command reads before it rewrites it (``calibrate --cost ... --write``): 1 MiB."""
MAX_TEXT_INPUT_BYTES = 1 << 20
"""Largest TOML input file (scenario, experiment, targets, suite, tuned file): 1 MiB."""


_write = os.write
"""The system call that writes a file's bytes (one place, so that a full disk can be simulated)."""


class WriteError(InputError):
    """A file could not be written; the message names it: ``cannot write <file>: <reason>``."""


def describe_mode(mode: int) -> str:
    """What a file of mode ``mode`` is, in words (``a regular file``, ``a character device``, ...).

    Parameters
    ----------
    mode : int
        ``st_mode`` of :func:`os.stat` or :func:`os.lstat`.
    """
    for test, what in ((stat.S_ISREG, "a regular file"), (stat.S_ISDIR, "a folder"),
                       (stat.S_ISLNK, "a symbolic link"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return "not a regular file"


def _empty(path: Any, option: str, what: str) -> Path:
    if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
        raise InputError(f"{option}: got {str(path)!r}; allowed: {what}", field=option)
    return Path(path)


def _nearest_parent(p: Path, option: str, allowed: str) -> None:
    """The nearest existing folder above ``p`` must be a folder (a new path is created in it)."""
    for parent in p.absolute().parents:
        try:
            st = os.stat(parent)
        except FileNotFoundError:
            continue
        except NotADirectoryError:
            continue  # a file further up: found below as the nearest existing entry
        except OSError as exc:
            raise InputError(f"{option} {p}: cannot reach {parent} ({exc.strerror or exc}); allowed: {allowed}",
                             field=option) from None
        if not stat.S_ISDIR(st.st_mode):
            raise InputError(f"{option} {p}: its parent {parent} is not a folder (it is {describe_mode(st.st_mode)}); "
                             f"allowed: {allowed}", field=option)
        return


def _stat_if_there(p: Path, option: str, allowed: str,
                   stat_of: Callable[[Path], os.stat_result]) -> os.stat_result | None:
    """``stat_of(p)`` (``os.stat`` or ``os.lstat``), or None where ``p`` does not exist yet; either way a parent
    that is not a folder is refused (one line)."""
    try:
        return stat_of(p)
    except FileNotFoundError:
        _nearest_parent(p, option, allowed)
        return None
    except NotADirectoryError:
        _nearest_parent(p, option, allowed)
        raise InputError(f"{option} {p}: a parent is not a folder; allowed: {allowed}", field=option) from None


def check_output_file(path: Any, option: str, *, max_bytes: int | None = None) -> Path:
    """Check a file that a command will write, before any work; return it as a Path.

    Allowed: a new file (its folder is created if missing, under an existing folder), or an
    existing regular file, of at most ``max_bytes`` when the command reads it before writing.

    Parameters
    ----------
    path : str or Path
        The file.
    option : str
        The option in messages (``--write``).
    max_bytes : int, optional
        Largest existing file allowed (it is read first).

    Raises
    ------
    InputError
        Empty, a folder, a link, a device, a FIFO, a socket, a parent that is not a folder, or too large.
    """
    allowed = "a new file or an existing regular file" + (f" of at most {max_bytes} bytes" if max_bytes else "")
    p = _empty(path, option, allowed)
    st = _stat_if_there(p, option, allowed, os.lstat)
    if st is None:
        return p
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{option} {p}: is {describe_mode(st.st_mode)}; allowed: {allowed}", field=option)
    if max_bytes is not None and st.st_size > max_bytes:
        raise InputError(f"{option} {p}: has {st.st_size} bytes; allowed: {allowed}", field=option)
    return p


def check_output_dir(path: Any, option: str) -> Path:
    """Check a folder that a command will write into, before any work; return it as a Path.

    Allowed: an existing folder, or a new one under an existing folder (created when the command writes).

    Parameters
    ----------
    path : str or Path
        The folder.
    option : str
        The option in messages (``--out``).

    Raises
    ------
    InputError
        Empty, an existing file, device, FIFO or socket, or a parent that is not a folder.
    """
    allowed = "a folder (created if missing)"
    p = _empty(path, option, allowed + "; use . for the current folder")
    st = _stat_if_there(p, option, allowed, os.stat)
    if st is None:
        return p
    if not stat.S_ISDIR(st.st_mode):
        raise InputError(f"{option} {p}: exists and is {describe_mode(st.st_mode)}, not a folder; allowed: "
                         f"{allowed}", field=option)
    return p


def check_output_entries(out: Path, option: str, *, files: tuple[str, ...] = (),
                         folders: tuple[str, ...] = ()) -> None:
    """Check, before any work, the entries a command will write inside its output folder ``out``.

    A file a command writes (:func:`write_bytes`) must be new, a regular file or a symbolic link (which
    is replaced, never followed); a sub-folder it creates (:func:`make_dir`) must be new or a folder,
    not a link.  Anything else would be refused only when the command writes, after all its work.

    Parameters
    ----------
    out : Path
        The output folder (already checked by :func:`check_output_dir`; it may not exist yet).
    option : str
        The option in messages (``--out``).
    files, folders : tuple of str
        Names inside ``out``.

    Raises
    ------
    InputError
        One line naming the entry, what it is and what is allowed.
    """
    for names, is_dir in ((files, False), (folders, True)):
        for name in names:
            p = Path(out) / name
            try:
                st = os.lstat(p)
            except (FileNotFoundError, NotADirectoryError):
                continue
            except OSError as exc:
                raise InputError(f"{option} {out}: cannot reach {p} ({exc.strerror or exc})", field=option) from None
            if is_dir and not stat.S_ISDIR(st.st_mode):
                raise InputError(f"{option} {out}: {p} is {describe_mode(st.st_mode)}; allowed: a folder or nothing "
                                 "there (modeshift writes its files into it and does not write through links)",
                                 field=option)
            if not is_dir and not (stat.S_ISREG(st.st_mode) or stat.S_ISLNK(st.st_mode)):
                raise InputError(f"{option} {out}: {p} is {describe_mode(st.st_mode)}; allowed: a regular file "
                                 "(replaced) or nothing there", field=option)


def check_input_file(path: Any, option: str, *, max_bytes: int, what: str = "a file") -> Path:
    """Check a file that a command reads: an existing regular file of at most ``max_bytes``.

    Parameters
    ----------
    path : str or Path
        The file.
    option : str
        The option or field in messages (``--scenario``, ``--tuned``).
    max_bytes : int
        Largest size allowed.
    what : str
        What the file should be, for the message (``a TOML file``).

    Raises
    ------
    InputError
        Not found, a folder, not a regular file (a device, a FIFO, a socket), or too large.
    """
    allowed = f"{what} (a regular file of at most {max_bytes} bytes)"
    p = _empty(path, option, allowed)
    try:
        st = os.stat(p)
    except (FileNotFoundError, NotADirectoryError):
        raise InputError(f"{option}: {p}: not found; allowed: {allowed}", field=option) from None
    except OSError as exc:
        raise InputError(f"{option}: {p}: cannot be read ({exc.strerror or exc}); allowed: {allowed}",
                         field=option) from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{option}: {p}: is a folder; allowed: {allowed}", field=option)
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{option}: {p}: is not a regular file (it is {describe_mode(st.st_mode)}); allowed: "
                         f"{allowed}", field=option)
    if st.st_size > max_bytes:
        raise InputError(f"{option}: {p}: has {st.st_size} bytes; allowed: {allowed}", field=option)
    return p


def read_fd_at_most(fd: int, n_bytes: int) -> bytes:
    """At most ``n_bytes`` from the open file ``fd``, read in pieces of up to 1 MiB until its end.

    Parameters
    ----------
    fd : int
        A file descriptor open for reading.
    n_bytes : int
        The most bytes read.

    Returns
    -------
    bytes
        What was read (shorter than ``n_bytes`` when the file ends first).

    Raises
    ------
    OSError
        A read failed.
    """
    chunks, left = [], n_bytes
    while left > 0:
        b = os.read(fd, min(left, 1 << 20))
        if not b:
            break
        chunks.append(b)
        left -= len(b)
    return b"".join(chunks)


def read_input_bytes(path: Any, option: str, *, max_bytes: int, what: str = "a file") -> bytes:
    """The bytes of an input file, checked as :func:`check_input_file` (and again on the open file).

    The file is opened without blocking (a FIFO swapped in after the check does not hang) and at
    most ``max_bytes + 1`` bytes are read.

    Parameters
    ----------
    path : str or Path
        The file.
    option : str
        The option or field in messages.
    max_bytes : int
        Largest size allowed.
    what : str
        What the file should be, for the message.
    """
    p = check_input_file(path, option, max_bytes=max_bytes, what=what)
    allowed = f"{what} (a regular file of at most {max_bytes} bytes)"
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise InputError(f"{option}: {p}: cannot be read ({exc.strerror or exc}); allowed: {allowed}",
                         field=option) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{option}: {p}: is not a regular file (it is {describe_mode(st.st_mode)}); allowed: "
                             f"{allowed}", field=option)
        blob = read_fd_at_most(fd, max_bytes + 1)
    except OSError as exc:
        raise InputError(f"{option}: {p}: cannot be read ({exc.strerror or exc}); allowed: {allowed}",
                         field=option) from None
    finally:
        os.close(fd)
    if len(blob) > max_bytes:
        raise InputError(f"{option}: {p}: has more than {max_bytes} bytes; allowed: {allowed}", field=option)
    return blob


def make_dir(path: str | Path, *, named_by_user: bool = False) -> Path:
    """Create a folder (and its missing parents); an existing one must be a folder, not a link to one.

    Parameters
    ----------
    path : str or Path
        The folder, e.g. ``OUT/figures``.
    named_by_user : bool
        The folder the user named (``--out``): a link to a folder is then the user's choice and allowed.
        A sub-folder a command names inside its output folder must not be a link.

    Raises
    ------
    WriteError
        It exists and is a symbolic link or not a folder, or it cannot be created.
    """
    p = Path(path)
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise WriteError(f"cannot create the folder {p}: {exc.strerror or exc}", field=str(p)) from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode) or (named_by_user and stat.S_ISLNK(st.st_mode) and p.is_dir()):
            return p
        raise WriteError(f"cannot write into {p}: it is {describe_mode(st.st_mode)}, not a folder; allowed: a "
                         "folder (modeshift does not write through links)", field=str(p))
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(f"cannot create the folder {p}: {exc.strerror or exc}", field=str(p)) from None
    return p


def write_bytes(path: str | Path, data: bytes, *, durable: bool = True) -> Path:
    """Write ``data`` to ``path`` through a new temporary file in its folder, then rename it over ``path``.

    The temporary file is created with ``O_CREAT | O_EXCL | O_NOFOLLOW`` (never an existing file or a
    link); ``os.replace`` then replaces ``path`` itself, so a symbolic link at ``path`` is replaced,
    not followed.

    Parameters
    ----------
    path : str or Path
        The file to write (its folder must exist).
    data : bytes
        The content.
    durable : bool
        Flush the file to disk before the rename (``fsync``).

    Raises
    ------
    WriteError
        ``path`` is a folder, a device, a FIFO or a socket, or writing failed (one line naming ``path``).
    """
    p = Path(path)

    def fail(reason: str) -> WriteError:
        return WriteError(f"cannot write {p}: {reason}", field=str(p))

    try:
        st = os.lstat(p)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        raise fail(f"its parent {p.parent} is not a folder") from None
    except OSError as exc:
        raise fail(exc.strerror or str(exc)) from None
    if st is not None and not (stat.S_ISREG(st.st_mode) or stat.S_ISLNK(st.st_mode)):
        raise fail(f"it is {describe_mode(st.st_mode)}; allowed: a regular file or a new one")
    tmp = p.with_name(f".{p.name[:180]}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    except NotADirectoryError:
        raise fail(f"its parent {p.parent} is not a folder") from None
    except OSError as exc:
        raise fail(exc.strerror or str(exc)) from None
    try:
        try:
            view = memoryview(data)
            while view:
                n = _write(fd, view)
                view = view[n:]
            if durable:
                os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, p)
    except OSError as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise fail(exc.strerror or str(exc)) from None
    return p


def write_text(path: str | Path, text: str, *, durable: bool = False) -> Path:
    """Write UTF-8 text as :func:`write_bytes` does.

    Parameters
    ----------
    path : str or Path
        The file.
    text : str
        The content.
    durable : bool
        Flush to disk before the rename.
    """
    return write_bytes(path, text.encode("utf-8"), durable=durable)


def save_figure(fig: Any, path: str | Path, **kwargs: Any) -> Path:
    """Save a matplotlib figure as :func:`write_bytes` does (the format from the file's suffix).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or Path
        The file (``.png``, ``.svg``, ...).
    **kwargs
        Passed to ``Figure.savefig``.
    """
    p = Path(path)
    buf = io.BytesIO()
    kwargs.setdefault("format", p.suffix.lstrip(".") or "png")
    fig.savefig(buf, **kwargs)
    return write_bytes(p, buf.getvalue(), durable=False)
