"""The checks of a sweep's arguments: the output directory, the chunk size, the timeouts, the scheduler address.

Each is checked before the lock or the manifest is written; a bad value raises
:class:`~modeshift.errors.InputError`, one line naming the option and what is allowed.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..fileio import check_output_dir, describe_mode
from . import store

__all__ = ["DEFAULT_CONNECT_TIMEOUT_S", "DEFAULT_ANSWER_TIMEOUT_S", "MAX_TIMEOUT_S", "check_chunk", "check_out",
           "check_timeout", "parse_scheduler_address"]

DEFAULT_CONNECT_TIMEOUT_S = 10.0
"""Seconds to wait for a connection to the Dask scheduler (``--connect-timeout``)."""

DEFAULT_ANSWER_TIMEOUT_S = 10.0
"""Seconds to wait, once connected, for the scheduler's Dask handshake and first answer (``--answer-timeout``)."""

MAX_TIMEOUT_S = 3600.0
"""Largest timeout accepted."""

def check_out(out: str | Path) -> Path:
    """Validate the output directory argument; return it as a Path.

    Parameters
    ----------
    out : str or Path
        A directory path: not empty (an empty ``--out`` would put the chunks in
        the current directory), not an existing file.
    """
    if isinstance(out, str) and not out.strip():
        raise InputError("--out: empty; allowed: a directory path (use --out . for the current directory)",
                         field="--out")
    if not isinstance(out, (str, Path)):
        raise InputError(f"--out: got {out!r}; allowed: a directory path", field="--out")
    p = Path(out)
    if p.exists() and not p.is_dir():
        what = "a file" if p.is_file() else describe_mode(p.stat().st_mode)
        raise InputError(f"--out {p}: is {what}; allowed: a directory (new or written by modeshift sweep)",
                         field="--out")
    return check_output_dir(p, "--out")


def check_chunk(chunk: Any, total_rows: int) -> int:
    """Validate ``--chunk`` for a sweep of ``total_rows``; return it.

    Parameters
    ----------
    chunk : int
        Transitions per chunk: 1 to :data:`~modeshift.sweep.store.MAX_CHUNK`, and at most
        :data:`~modeshift.sweep.store.MAX_CHUNKS` chunks in all.
    total_rows : int
        Transitions of the sweep.
    """
    if not (isinstance(chunk, int) and not isinstance(chunk, bool) and 1 <= chunk <= store.MAX_CHUNK):
        raise InputError(f"--chunk: got {chunk!r}; allowed: an integer from 1 to {store.MAX_CHUNK}", field="--chunk")
    n = math.ceil(total_rows / chunk)
    if n > store.MAX_CHUNKS:
        need = math.ceil(total_rows / store.MAX_CHUNKS)
        raise InputError(f"--chunk: got {chunk}, {n} chunks of the {total_rows} transitions; allowed: at least {need} "
                         f"(at most {store.MAX_CHUNKS} chunks)", field="--chunk")
    return chunk


def check_timeout(value: Any, option: str) -> float:
    """Validate a timeout in seconds: a finite number > 0 and <= :data:`MAX_TIMEOUT_S`; return it as float.

    Parameters
    ----------
    value : float
        The timeout [s].
    option : str
        The option's name, for the message.
    """
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not (ok and 0 < value <= MAX_TIMEOUT_S):
        raise InputError(f"{option}: got {value!r}; allowed: a number of seconds > 0 and <= {MAX_TIMEOUT_S:g}",
                         field=option)
    return float(value)


_ADDRESS = re.compile(r"(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?):([0-9]{1,5})")


def parse_scheduler_address(address: Any) -> tuple[str, str, int]:
    """Split a scheduler address ``tcp://host:port`` or ``tls://host:port``; raise :class:`InputError` otherwise.

    Parameters
    ----------
    address : str
        The address (``host`` a name, an IPv4 address or ``[IPv6]``; ``port`` 1 to 65535).

    Returns
    -------
    tuple
        ``(scheme, host, port)``.
    """
    m = _ADDRESS.fullmatch(address) if isinstance(address, str) else None
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        shown = address if isinstance(address, str) and len(address) <= 80 else f"{str(address)[:77]}..."
        raise InputError(f"--scheduler: got {shown!r}; allowed: a Dask scheduler address tcp://host:port or "
                         "tls://host:port (port 1 to 65535)", field="--scheduler")
    return m.group(1), m.group(2).strip("[]"), int(m.group(3))
