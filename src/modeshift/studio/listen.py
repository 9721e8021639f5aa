"""The studio's address before Panel is imported: the page's scripts load in the browser while it is.

Importing Panel and Bokeh takes a second or more, on one core; the browser, on the other,
has nothing to do until it has the page.  :class:`EarlyServer` binds the studio's address
and serves from the start, with tornado alone:

* the page's request is answered at once with the head of the page: Bokeh's and Panel's
  scripts (:data:`EARLY_SCRIPTS`), which the browser loads and runs meanwhile; once the
  studio's server is made, the rest of the page follows, in the same answer: the page Panel
  writes (:func:`.firstload.new_session_page`, naming a new session) without the scripts
  already sent, and the session is made after it (:func:`.firstload.make_session`);
* the scripts' files are served from Bokeh's and Panel's folders, which the server serves them from;
* once the server is made (:meth:`EarlyServer.hand_over`), every new request goes to its
  application: the studio listens on one address, first with this server's application, then
  with Bokeh's.

Nothing else is answered before the hand-over (a request for another address waits for it).
"""

from __future__ import annotations

import importlib.util
import re
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

__all__ = ["EARLY_SCRIPTS", "SHIM_OPTIONS", "EarlyServer", "early_head", "early_scripts", "rest_of_page",
           "script_files"]

EARLY_SCRIPTS = ("static/extensions/panel/bundled/reactiveesm/es-module-shims@*/dist/es-module-shims.min.js",
                 "static/js/bokeh.min.js", "static/js/bokeh-gl.min.js", "static/js/bokeh-widgets.min.js",
                 "static/js/bokeh-tables.min.js", "static/extensions/panel/panel.min.js")
"""The scripts sent with the head of the page, in the order of Panel's page (a test checks it); ``*`` stands
for the version in the folder's name (the one folder found)."""

SHIM_OPTIONS = '<script type="esms-options">{"shimMode": true}</script>'
"""The options of the module shim (the first script), written before it as Panel's page does."""

_BOKEH_JS, _PANEL_DIST = "static/js/", "static/extensions/panel/"


def _package_dir(name: str) -> Path | None:
    spec = importlib.util.find_spec(name)  # the package's folder, without importing it
    return Path(next(iter(spec.submodule_search_locations))) if spec and spec.submodule_search_locations else None


def script_files() -> dict[str, Path]:
    """The folders the early scripts are served from: address prefix to folder (Bokeh's static ``js``, Panel's dist).

    Returns
    -------
    dict of str to Path
        Only the folders found.
    """
    out = {}
    bokeh, panel = _package_dir("bokeh"), _package_dir("panel")
    if bokeh is not None:
        out[_BOKEH_JS] = bokeh / "server" / "static" / "js"
    if panel is not None:
        out[_PANEL_DIST] = panel / "dist"
    return out


def early_scripts(folders: dict[str, Path]) -> list[str]:
    """The addresses of :data:`EARLY_SCRIPTS` whose files are found (each ``*`` matched by one folder only).

    Parameters
    ----------
    folders : dict of str to Path
        From :func:`script_files`.
    """
    out = []
    for script in EARLY_SCRIPTS:
        for prefix, folder in folders.items():
            if script.startswith(prefix):
                found = sorted(folder.glob(script[len(prefix):]))
                if len(found) == 1 and found[0].is_file():
                    out.append(prefix + found[0].relative_to(folder).as_posix())
    return out


def early_head(scripts: list[str]) -> str:
    """The start of the page sent at once: up to its head's scripts (the head is left open).

    Parameters
    ----------
    scripts : list of str
        The scripts' addresses, relative to the page.
    """
    tags = "".join(f'<script type="text/javascript" src="{s}"></script>\n' for s in scripts)
    options = SHIM_OPTIONS + "\n" if scripts and "es-module-shims" in scripts[0] else ""
    return f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n{options}{tags}'


_SCRIPT_TAG = re.compile(r'<script type="text/javascript" src="([^"?]*)(\?[^"]*)?"></script>\n?')


def rest_of_page(page: str, sent: list[str]) -> str:
    """What follows :func:`early_head` of Panel's ``page``: the page from inside its head, without what was sent.

    Parameters
    ----------
    page : str
        The page Panel writes.
    sent : list of str
        The scripts already sent (and the shim's options, with the shim).
    """
    start = page.find("<head>")
    rest = page[start + len("<head>"):] if start >= 0 else page
    rest = rest.replace('<meta charset="utf-8">', "", 1)  # in the head sent
    if sent and "es-module-shims" in sent[0]:
        rest = rest.replace(SHIM_OPTIONS, "", 1)
    return _SCRIPT_TAG.sub(lambda m: "" if m.group(1) in sent else m.group(0), rest)


class EarlyServer:
    """The studio's listening socket and its first application (tornado only; see the module).

    Parameters
    ----------
    host : str
        Address to bind.
    port : int, optional
        Port; a free one (the system's pick) if None.
    title : str
        The page's title.
    """

    def __init__(self, host: str, port: int | None, title: str):
        import asyncio

        import tornado.web
        from tornado.httpserver import HTTPServer
        from tornado.httputil import HTTPServerConnectionDelegate
        from tornado.ioloop import IOLoop
        from tornado.netutil import bind_sockets

        self.title = title
        self.io_loop = IOLoop.current()
        self._bokeh: Any = None  # the studio's Bokeh application, once made
        self._before_session: Callable[[], Awaitable[None]] | None = None
        self._ready = asyncio.Event()
        folders = script_files()
        self.scripts = early_scripts(folders)
        early = self

        class PageHandler(tornado.web.RequestHandler):
            async def get(self) -> None:
                await early._page(self)

        class WaitHandler(tornado.web.RequestHandler):
            async def get(self, *args: Any) -> None:  # pragma: no cover - nothing asks before the page
                await early._ready.wait()
                self.redirect(self.request.uri)  # asked again, now of the studio's server

        routes: list[Any] = [(r"/", PageHandler)]
        routes += [(f"/{re.escape(prefix)}(.*)", tornado.web.StaticFileHandler, {"path": str(folder)})
                   for prefix, folder in folders.items()]
        routes.append((r"/(.*)", WaitHandler))
        self._app: Any = tornado.web.Application(routes)

        class Switch(HTTPServerConnectionDelegate):
            """Each request to the application of the moment: this one's, then the Bokeh server's."""

            def start_request(self, server_conn: Any, request_conn: Any) -> Any:
                return early._app.start_request(server_conn, request_conn)

        self._sockets = bind_sockets(port or 0, host)
        self.port = int(self._sockets[0].getsockname()[1])
        self._http = HTTPServer(Switch())
        self._http.add_sockets(self._sockets)

    @property
    def http_server(self) -> Any:
        """The HTTP server over the studio's socket, for ``bokeh.server.server.BaseServer``.

        Bokeh's ``BaseServer(io_loop, tornado_app, http_server)`` wants an HTTP server that directs
        requests to ``tornado_app``: this one does from :meth:`hand_over` on (and stops with it).

        Returns
        -------
        tornado.httpserver.HTTPServer
        """
        return self._http

    def hand_over(self, app: Any, before_session: Callable[[], Awaitable[None]] | None = None) -> None:
        """Every new request to ``app``; the pages being answered are finished.

        Parameters
        ----------
        app : bokeh.server.tornado.BokehTornado
            The studio's Bokeh application, served through :attr:`http_server` (``BaseServer``).
        before_session : coroutine function, optional
            Awaited before the session a page names is made (:func:`.firstload.make_session`).
        """
        self._bokeh, self._before_session = app, before_session
        self._app = app
        self._ready.set()

    async def _page(self, handler: Any) -> None:
        from tornado.iostream import StreamClosedError

        from .firstload import make_session, new_session_page  # they import Panel: called once it is imported

        handler.set_header("Cache-Control", "no-store")  # the page names a short-lived session
        handler.set_header("Content-Type", "text/html; charset=UTF-8")
        try:
            handler.write(early_head(self.scripts))
            await handler.flush()  # the browser loads the scripts now
            await self._ready.wait()
            app = self._bokeh
            context = app.applications["/"]
            page, session_id, token = new_session_page(app, context, handler.request, self.title)
            handler.write(rest_of_page(page, self.scripts))
            await handler.finish()
        except StreamClosedError:  # the browser left before the page's end: no session for it
            return
        await make_session(context, session_id, handler.request, token, self._before_session)

    def stop(self) -> None:
        """Stop listening."""
        self._http.stop()
