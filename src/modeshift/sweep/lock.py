"""The lock of a sweep folder: one writer at a time, never a file that is not a lock.

``DIR/_lock`` is opened without following links (``O_NOFOLLOW``, and ``O_CREAT | O_EXCL`` when it is
new) and must be a regular file with one link, owned by this user; an existing one must be empty or
hold exactly what a run writes into it (its pid, host and start time, as JSON).  A symbolic link
(dangling or not), a hard link to another file, a FIFO, a folder or a file with other content is
refused in one line naming ``_lock``, and nothing is written to it.
"""

from __future__ import annotations

import errno
import json
import os
import socket
import stat
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..fileio import describe_mode

__all__ = ["LOCK", "OutputLock"]

LOCK = "_lock"
"""The lock file's name in a sweep folder."""
_LOCK_MAX_BYTES = 4096



def _alive(pid: int) -> bool | None:
    """Whether process ``pid`` exists on this host (None: cannot tell)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OverflowError, ValueError, OSError):
        return None
    return True


def _describe(info: dict[str, Any]) -> str:
    pid, host, start = info.get("pid", "?"), info.get("host", "?"), info.get("started", "?")
    return f"pid {pid} on {host}, started {start}"


class OutputLock:
    """The lock of a sweep directory: one writer at a time, held for the whole run.

    ``acquire`` opens (or creates) ``DIR/_lock`` and takes an exclusive,
    non-blocking ``fcntl.flock`` on it, then writes this process's pid, host
    and start time into it.  A second writer fails to take the lock and gets
    :class:`InputError` naming the holder.  The kernel drops the lock when its
    process ends, however it ends (``kill -9`` included); a run that finds the
    pid, host and start time of a run that ended without releasing reports,
    through ``notice``, that it takes the lock over.  ``release`` removes the
    file while still holding the lock.

    Parameters
    ----------
    out : Path
        Sweep directory (must exist).
    notice : callable, optional
        ``notice(line)`` for the one-line notice of a lock taken over.
    """

    def __init__(self, out: Path, notice: Callable[[str], None] | None = None):
        self.out = Path(out)
        self.path = self.out / LOCK
        self.notice = notice
        self._fd: int | None = None

    @staticmethod
    def _read(fd: int) -> dict[str, Any]:
        """What the lock file says about its holder ({} if empty)."""
        try:
            os.lseek(fd, 0, os.SEEK_SET)
            blob = os.read(fd, 4096)
        except OSError:
            return {}
        if not blob.strip():
            return {}
        try:
            info = json.loads(blob.decode())
        except (UnicodeDecodeError, json.JSONDecodeError):
            info = None
        return info if isinstance(info, dict) else {"pid": "?", "host": "?", "started": "?"}

    def _refuse(self, what: str) -> InputError:
        return InputError(f"--out {self.out}: {LOCK} {what}; allowed: a lock file that modeshift sweep created "
                          f"(a regular file holding its pid, host and start time; remove {self.path} if it is not "
                          "one)", field="--out")

    def _open(self) -> tuple[int, bool]:
        """Open the lock file without following links: a new file, or an existing regular lock file."""
        flags = os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC
        try:
            return os.open(self.path, flags | os.O_CREAT | os.O_EXCL, 0o644), True
        except FileExistsError:
            pass  # a lock left by a run that died, one held by a running run, or something else: checked below
        except OSError as exc:
            raise InputError(f"--out {self.out}: cannot create its lock {self.path} ({exc.strerror or exc}); "
                             "allowed: a writable directory", field="--out") from None
        try:
            st = os.lstat(self.path)
        except FileNotFoundError:
            return self._open()  # released and removed meanwhile: create it
        except OSError as exc:
            raise self._refuse(f"cannot be examined ({exc.strerror or exc})") from None
        if not stat.S_ISREG(st.st_mode):
            raise self._refuse(f"is {describe_mode(st.st_mode)}")
        try:
            return os.open(self.path, flags | os.O_NONBLOCK), False
        except FileNotFoundError:
            return self._open()
        except OSError as exc:
            raise self._refuse(f"cannot be opened without following links ({exc.strerror or exc})") from None

    def _check_open(self, fd: int, created: bool) -> None:
        """The open file must be a regular file with one link, owned by this user (else close it and refuse)."""
        st = os.fstat(fd)
        problem = None
        if not stat.S_ISREG(st.st_mode):
            problem = f"is {describe_mode(st.st_mode)}"
        elif st.st_nlink != 1:
            problem = f"has {st.st_nlink} hard links (another file's name)"
        elif hasattr(os, "getuid") and st.st_uid != os.getuid():
            problem = f"belongs to another user (uid {st.st_uid})"
        elif not created and st.st_size > _LOCK_MAX_BYTES:
            problem = f"has {st.st_size} bytes"
        if problem is not None:
            os.close(fd)
            raise self._refuse(problem)

    def _check_content(self, fd: int) -> None:
        """An existing lock file must be empty or hold exactly what :meth:`acquire` writes (else refuse)."""
        os.lseek(fd, 0, os.SEEK_SET)
        blob = os.read(fd, _LOCK_MAX_BYTES + 1)
        if not blob:
            return  # a run that died between creating and writing it
        try:
            info = json.loads(blob.decode())
        except (UnicodeDecodeError, json.JSONDecodeError):
            info = None
        ok = (isinstance(info, dict) and sorted(info) == ["host", "pid", "started"]
              and isinstance(info["pid"], int) and not isinstance(info["pid"], bool)
              and isinstance(info["host"], str) and isinstance(info["started"], str))
        if not ok:
            os.close(fd)
            raise self._refuse("holds something else than a lock modeshift sweep wrote")

    def acquire(self) -> OutputLock:
        """Take the lock or raise :class:`InputError` (``--out``: another run writes here, or ``_lock`` is not one).

        The lock file is opened without following links (``O_NOFOLLOW``; ``O_CREAT | O_EXCL`` when it is new)
        and must be a regular file with one link, owned by this user; an existing one must be empty or hold
        a lock's pid, host and start time.  Anything else is refused without being written.
        """
        import fcntl

        while True:
            fd, created = self._open()
            self._check_open(fd, created)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = self._read(fd)
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    who = _describe(holder) if holder else "a process that is starting"
                    raise InputError(f"--out {self.out}: another modeshift sweep is writing to it ({who}); "
                                     "allowed: one run per directory (wait for it, or use another --out)",
                                     field="--out") from None
                raise InputError(f"--out {self.out}: cannot lock {self.path} ({exc.strerror or exc}); allowed: a "
                                 "directory on a file system with file locks", field="--out") from None
            try:  # the file may have been released and removed between our open and our lock: start again
                same = os.stat(self.path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        if not created:
            self._check_content(fd)
        self._fd = fd
        old = self._read(fd)
        if old and self.notice is not None:
            state = ""
            if old.get("host") == socket.gethostname() and isinstance(old.get("pid"), int):
                state = {False: " and is gone", True: " (its pid is in use again)", None: ""}[_alive(old["pid"])]
            self.notice(f"--out {self.out}: taking over the lock of a run that ended without releasing it "
                        f"({_describe(old)}){state}")
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, (json.dumps(info) + "\n").encode())
        os.fsync(fd)
        return self

    def release(self) -> None:
        """Remove the lock file and drop the lock (idempotent)."""
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        finally:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()
