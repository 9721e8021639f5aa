"""Connecting to a Dask scheduler, checked: a TCP connection, the Dask handshake, then the client.

The connection must be made within ``connect_timeout_s``
(:data:`~modeshift.sweep.checks.DEFAULT_CONNECT_TIMEOUT_S`, ``--connect-timeout``) and the scheduler must answer
the Dask handshake and a first request within ``answer_timeout_s``
(:data:`~modeshift.sweep.checks.DEFAULT_ANSWER_TIMEOUT_S`, ``--answer-timeout``); otherwise one line names
``--scheduler`` and nothing is written, so a plain retry works.
"""

from __future__ import annotations

import socket
from collections.abc import Callable
from typing import Any

from ..errors import InputError
from .checks import DEFAULT_ANSWER_TIMEOUT_S, DEFAULT_CONNECT_TIMEOUT_S, check_timeout, parse_scheduler_address

__all__ = ["connect_scheduler"]


def _ask_scheduler(address: str, timeout_s: float) -> Any:
    """The Dask handshake and an ``identity`` request, within ``timeout_s`` in all (in a loop of its own)."""
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    async def ask() -> Any:
        from distributed.comm import connect
        from distributed.security import Security

        async def talk() -> Any:
            comm = await connect(address, timeout=timeout_s, **Security().get_connection_args("client"))
            try:
                await comm.write({"op": "identity", "n_workers": 0})
                return await comm.read()
            finally:
                comm.abort()

        return await asyncio.wait_for(talk(), timeout_s)

    with ThreadPoolExecutor(1, thread_name_prefix="modeshift-scheduler-probe") as pool:
        return pool.submit(asyncio.run, ask()).result()


def connect_scheduler(address: str, *, connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
                      answer_timeout_s: float = DEFAULT_ANSWER_TIMEOUT_S,
                      notice: Callable[[str], None] | None = None) -> Any:
    """Connect to a Dask scheduler, checked; raise :class:`InputError` naming ``--scheduler`` if it fails.

    First a plain TCP connection within ``connect_timeout_s`` (a refused port fails at once), then the
    Dask handshake and an ``identity`` request, answered within ``answer_timeout_s``, then the
    :class:`distributed.Client`.  Something that accepts connections but never answers fails after
    ``answer_timeout_s``; something that answers but is not a Dask scheduler fails too.

    Parameters
    ----------
    address : str
        ``tcp://host:port`` or ``tls://host:port`` (TLS settings from the Dask configuration).
    connect_timeout_s : float
        Seconds for the connection.
    answer_timeout_s : float
        Seconds for the scheduler's answer once connected.
    notice : callable, optional
        ``notice(line)``: the scheduler has no worker yet.

    Returns
    -------
    distributed.Client
    """
    _, host, port = parse_scheduler_address(address)
    connect_timeout_s = check_timeout(connect_timeout_s, "--connect-timeout")
    answer_timeout_s = check_timeout(answer_timeout_s, "--answer-timeout")
    allowed = "allowed: the address of a running Dask scheduler"

    def fail(msg: str) -> InputError:
        return InputError(f"--scheduler: {address}: {msg}; {allowed}", field="--scheduler")

    try:
        with socket.create_connection((host, port), timeout=connect_timeout_s):
            pass
    except socket.gaierror as exc:
        raise fail(f"host {host!r} not found ({exc.strerror or exc})") from None
    except ConnectionRefusedError:
        raise fail("connection refused (nothing listens there)") from None
    except TimeoutError:
        raise fail(f"no connection within {connect_timeout_s:g} s (--connect-timeout)") from None
    except OSError as exc:
        raise fail(f"cannot connect ({exc.strerror or exc})") from None
    try:
        reply = _ask_scheduler(address, answer_timeout_s)
    except TimeoutError:
        raise fail(f"connected, but no answer within {answer_timeout_s:g} s (--answer-timeout)") from None
    except Exception as exc:  # noqa: BLE001 - whatever a peer that is not a scheduler makes the handshake raise
        why = " ".join(f"{type(exc).__name__}: {exc}".split())[:160]
        raise fail(f"connected, but the Dask handshake failed ({why})") from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise fail(f"connected, but it is not a Dask scheduler (it answered {str(reply)[:80]!r})")
    from distributed import Client

    try:
        client = Client(address, timeout=connect_timeout_s + answer_timeout_s, set_as_default=False)
    except Exception as exc:  # noqa: BLE001
        why = " ".join(f"{type(exc).__name__}: {exc}".split())[:160]
        raise fail(f"the Dask client could not start ({why})") from None
    if reply.get("n_workers") == 0 and notice is not None:
        notice(f"--scheduler: {address} has no worker yet; the chunks wait until one joins")
    return client
