"""The studio's server: a local Panel/Bokeh server, one page per browser session, stopped cleanly by a signal.

It binds to 127.0.0.1 unless told otherwise, on a free port unless given one,
serves no folder, and stops on Ctrl-C (SIGINT) or SIGTERM.
"""

from __future__ import annotations

import signal
import socket
import sys
from collections.abc import Callable
from typing import Any

__all__ = ["free_port", "check_port", "serve", "PagePool", "LOCALHOST"]

LOCALHOST = "127.0.0.1"
TITLE = "modeshift studio"


def free_port(host: str = LOCALHOST) -> int:
    """A port that is free on ``host`` now (the system picks it).

    Parameters
    ----------
    host : str
        Address to bind.
    """
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def check_port(port: Any) -> int:
    """Validate ``--port``: an integer from 1 to 65535.

    Parameters
    ----------
    port : int
        The port.

    Raises
    ------
    InputError
        Not an integer in range.
    """
    from ..errors import InputError

    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise InputError(f"--port: got {port!r}; allowed: an integer from 1 to 65535 (or no --port: a free port)",
                         field="--port")
    return port


class PagePool:
    """Pages made ahead of the next browser session, one at a time, in a background thread.

    Making a page (its widgets and figures) takes about a second; a session takes a page
    made beforehand, so that a page loads without waiting for it.  The next one is made
    ``refill_s`` later, not at once: making it holds the interpreter, and the session just
    opened should not wait for it while it is being used.  Each page serves exactly one session.

    Parameters
    ----------
    make : callable
        Makes one page.
    refill_s : float
        Delay before the next page is made after one was taken.
    """

    def __init__(self, make: Callable[[], Any], refill_s: float = 20.0):
        import threading

        self._make = make
        self._refill_s = refill_s
        self._lock = threading.Lock()
        self._ready: list[Any] = []
        self._thread: Any = None
        self._making = False  # a page is being made
        self._waiting: list[Callable[[], None]] = []  # told once the page being made is made (or failed)
        self.fill()

    def fill(self) -> None:
        """Start making the next page unless one is ready or being made."""
        import threading

        with self._lock:
            if self._ready or (self._thread is not None and self._thread.is_alive()):
                return
            self._making = True
            self._thread = threading.Thread(target=self._work, name="studio-page", daemon=True)
            self._thread.start()

    def _work(self) -> None:
        try:
            page = self._make()
            with self._lock:
                self._ready.append(page)
        finally:
            with self._lock:
                self._making = False
                waiting, self._waiting = self._waiting, []
            for tell in waiting:
                tell()

    async def ready(self) -> None:
        """Wait, without holding the event loop, until the page being made (if any) is made.

        The event loop is woken once, when the page is made: no polling, which would make the
        thread making the page hand the interpreter over again and again.
        """
        import asyncio

        loop = asyncio.get_running_loop()
        done = loop.create_future()

        def tell() -> None:
            loop.call_soon_threadsafe(lambda: done.done() or done.set_result(None))

        with self._lock:
            if not self._making:
                return
            self._waiting.append(tell)
        await done

    def take(self) -> Any:
        """A page for a new session (made now if none is ready), and the next one started."""
        t = self._thread
        if t is not None:
            t.join()
        with self._lock:
            page = self._ready.pop() if self._ready else None
        if page is None:
            page = self._make()
        import threading

        timer = threading.Timer(self._refill_s, self.fill)
        timer.daemon = True
        timer.start()
        return page


def serve(setup: Any, host: str = LOCALHOST, port: int | None = None, open_browser: bool = True,
          echo: Callable[[str], None] = print, on_ready: Callable[[str], None] | None = None) -> None:
    """Serve the studio until Ctrl-C or SIGTERM.

    The address is bound and printed first, before Panel is imported (:class:`.listen.EarlyServer`:
    the browser loads the page's scripts meanwhile); Panel is imported in a thread, and the
    studio's Panel/Bokeh server is then made on the event loop and takes over the address.

    Parameters
    ----------
    setup : Setup
        The base scenario and the strategies first drawn.
    host : str
        Address to bind (127.0.0.1 by default).
    port : int, optional
        Port; a free one if None.
    open_browser : bool
        Open the page in the default browser.
    echo : callable
        Where the URL and the stop line are printed.
    on_ready : callable, optional
        Called with the URL once the server listens.
    """
    import threading

    from .listen import EarlyServer

    early = EarlyServer(host, port, TITLE)
    port = early.port
    shown = f"[{host}]" if ":" in host else host
    origin = [f"{shown}:{port}"] + ([f"localhost:{port}"] if host == LOCALHOST else [])
    url = f"http://{shown}:{port}/"
    loop = early.io_loop
    made: dict[str, Any] = {}  # the server, once made; an error met while making it
    stopping = {"done": False}

    def make_server() -> None:  # on the event loop, once Panel is imported
        try:
            made["server"] = _studio_server(setup, early, url, origin)
        except BaseException as exc:  # pragma: no cover - Panel or Bokeh failing to start
            made["error"] = exc
            _shutdown()

    def imports() -> None:  # in a thread: the event loop answers the page and sends its scripts meanwhile
        try:
            import panel  # noqa: F401

            from . import firstload, page  # noqa: F401
        except BaseException as exc:  # pragma: no cover - a broken installation
            made["error"] = exc
            loop.add_callback(_shutdown)
            return
        loop.add_callback(make_server)

    def stop(*_: Any) -> None:
        if stopping["done"]:
            return
        stopping["done"] = True
        loop.asyncio_loop.call_soon_threadsafe(_shutdown)  # safe from a signal handler (the loop's self-pipe)

    def _shutdown() -> None:
        stopping["done"] = True
        if "server" in made:
            made.pop("server").stop()
        early.stop()
        loop.stop()

    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        echo(f"modeshift studio: {url} (Ctrl-C stops it)")
        sys.stdout.flush()
        if on_ready is not None:
            on_ready(url)
        threading.Thread(target=imports, name="studio-imports", daemon=True).start()
        if open_browser:
            loop.add_callback(_open, url)
        loop.start()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if not stopping["done"]:
            _shutdown()
    if "error" in made:
        raise made["error"]
    echo("modeshift studio: stopped")


def _studio_server(setup: Any, early: Any, url: str, origin: list[str]) -> Any:
    """The studio's Panel/Bokeh server, served through ``early``'s socket (made on the event loop).

    Bokeh's ``bokeh.server.server.BaseServer(io_loop, tornado_app, http_server)`` (Bokeh 3.9's API for
    a server whose parts are made by the caller): the Bokeh application Panel's ``pn.serve`` would make
    (:func:`.firstload.panel_application`) and the HTTP server over the address already bound.
    """
    import panel as pn
    from bokeh.server.server import BaseServer

    from .firstload import answer_at_once, panel_application
    from .page import make_page

    pool = PagePool(lambda: make_page(setup, complete=False))  # the first page, made in a thread from now

    def session() -> Any:
        from .browser import speed_up_redraws

        page = pool.take()
        speed_up_redraws(pn.state.curdoc)
        doc = pn.state.curdoc
        # the tooltips and the parts under the plots once the first screen is drawn; on the next tick, where
        # the session counts as loaded and the changes go out as one message (not one per change)
        pn.state.onload(lambda: doc.add_next_tick_callback(lambda: page.complete(doc)))
        return page.view

    app = panel_application({"/": session}, TITLE, origin, url)
    answer_at_once(app, TITLE, pool.ready)  # a page asked for from now on: answered before its session
    server = BaseServer(early.io_loop, app, early.http_server)
    early.hand_over(app, pool.ready)  # a page being answered: its rest, then its session
    server.start()
    return server


def _open(url: str) -> None:
    import webbrowser

    try:
        webbrowser.open(url)
    except webbrowser.Error:  # pragma: no cover - no browser on this machine
        pass
