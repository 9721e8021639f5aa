"""The page's HTML at once: the browser loads its scripts while the server makes the session's page.

Bokeh's server makes a session's document (the page's widgets and plots, the first view
simulated) before it answers the page's request, and the browser only then starts to load
BokehJS and Panel's scripts (about 4 MB) and, after them, pulls the document over the
websocket.  :func:`answer_at_once` changes the studio's page handler so that the request is
answered at once, with a page that names a new session, and the session is made right after:
the browser loads and compiles the scripts while the server makes the page, and the websocket
then finds the session made (or waits for it).  The page is the one Panel's handler writes
(the same template, scripts and style sheets; its roots are drawn into the page's body) for a
page whose roots are layouts, as the studio's are (Panel adds MathJax's script only when a root
itself is a text pane).
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import Any

__all__ = ["answer_at_once", "early_page_handler", "new_session_page", "make_session", "panel_application"]


def panel_application(views: dict[str, Callable[[], Any]], title: str, websocket_origins: list[str],
                      absolute_url: str) -> Any:
    """The Bokeh application serving Panel ``views``, configured as ``pn.serve`` configures its server's.

    It has no socket: it is given to ``bokeh.server.server.BaseServer`` with an HTTP server made
    over sockets already bound (Bokeh's API for coordinating its server's parts explicitly).  Made
    from public parts of the installed versions (Bokeh 3.9, Panel 1.9):
    ``panel.io.application.build_applications`` (Panel's applications, as ``pn.serve`` builds them),
    ``panel.io.server.get_static_routes`` (Panel's extra routes: its components' resources) and
    ``bokeh.server.tornado.BokehTornado``, with Panel's page index, icon and cookie settings.

    Parameters
    ----------
    views : dict of str to callable
        URL path to the function making a session's view.
    title : str
        The pages' title.
    websocket_origins : list of str
        The hosts (``host:port``) allowed to open a session's websocket.
    absolute_url : str
        The server's address (``http://host:port/``).

    Returns
    -------
    bokeh.server.tornado.BokehTornado
        Not initialised: ``BaseServer`` does it on its event loop.
    """
    from bokeh.core.validation import silence
    from bokeh.core.validation.warnings import EMPTY_LAYOUT
    from bokeh.server.tornado import BokehTornado
    from panel.config import config
    from panel.io.application import build_applications
    from panel.io.resources import DIST_DIR
    from panel.io.server import INDEX_HTML, get_static_routes

    silence(EMPTY_LAYOUT, True)  # as pn.serve does: Panel's layouts may be empty until filled
    return BokehTornado(build_applications(views, title=title), extra_websocket_origins=websocket_origins,
                        absolute_url=absolute_url, extra_patterns=get_static_routes({}), index=INDEX_HTML,
                        ico_path=str(DIST_DIR / "images" / "favicon.ico"), cookie_path=config.cookie_path,
                        cookie_secret=config.cookie_secret)


def new_session_page(app: Any, app_context: Any, request: Any, title: str) -> tuple[str, str, str]:
    """The page Panel's handler writes for ``request``, naming a new session that is not made yet.

    Parameters
    ----------
    app : bokeh.server.tornado.BokehTornado
        The server's application.
    app_context : bokeh.server.contexts.ApplicationContext
        The application at ``/``.
    request : tornado.httputil.HTTPServerRequest
        The page's request (its headers and cookies go into the session's token, as Panel's handler puts them).
    title : str
        The page's title.

    Returns
    -------
    tuple of str
        ``(page, session_id, token)``.
    """
    from bokeh.embed.util import RenderItem
    from bokeh.util.token import generate_jwt_token, generate_session_id
    from panel.config import config
    from panel.io.resources import BASE_TEMPLATE, LOCAL_DIST, Resources, bundle_resources
    from panel.io.server import _request_token_payload, html_page_for_render_items, register_issued_token

    payload = _request_token_payload(app, request)  # what Panel's handler puts in the token
    payload.update(app_context.application.process_request(request))
    session_id = generate_session_id(secret_key=app.secret_key, signed=app.sign_sessions)
    token = generate_jwt_token(session_id, secret_key=app.secret_key, signed=app.sign_sessions,
                               expiration=app.session_token_expiration, extra_payload=payload)
    if not app.sign_sessions:
        register_issued_token(token, app.session_token_expiration)
    resources = Resources.from_bokeh(app.resources())
    item = RenderItem(token=token, roots=[], use_for_title=False)
    variables = {"theme_name": config.theme, "dist_url": LOCAL_DIST}
    page = html_page_for_render_items(bundle_resources([], resources), {}, [item], title,
                                      template=BASE_TEMPLATE, template_variables=variables)
    return page, session_id, token


async def make_session(app_context: Any, session_id: str, request: Any, token: str,
                       before_session: Callable[[], Awaitable[None]] | None = None) -> None:
    """Make the session a page names (after the page is sent), unless its websocket made it first.

    Parameters
    ----------
    app_context : bokeh.server.contexts.ApplicationContext
        The application at ``/``.
    session_id, token : str
        The session the page names, and its token.
    request : tornado.httputil.HTTPServerRequest
        The page's request.
    before_session : coroutine function, optional
        Awaited first (the studio: until the page made ahead in a thread is ready, so that the
        event loop keeps serving the scripts meanwhile).
    """
    from panel.io.resources import LOCAL_DIST, patch_model_css
    from panel.io.state import set_curdoc

    if before_session is not None:
        await before_session()
    session = await app_context.create_session_if_needed(session_id, request, token)
    doc = session.document
    with set_curdoc(doc):
        for root in doc.roots:  # the style sheets' addresses, as Panel's handler sets them
            patch_model_css(root, dist_url=LOCAL_DIST)


def early_page_handler(title: str, before_session: Callable[[], Awaitable[None]] | None = None) -> type:
    """The page handler that answers before the session is made (a subclass of Panel's).

    Parameters
    ----------
    title : str
        The page's title.
    before_session : coroutine function, optional
        Awaited after the page is sent and before the session is made (the studio: until the
        page made ahead in a thread is ready, so that the event loop keeps sending the scripts).

    Returns
    -------
    type
        A tornado request handler class for the application's page.
    """
    from panel.config import config
    from panel.io.server import DocHandler

    class EarlyPageHandler(DocHandler):
        """Panel's page handler, answering with the page first and making the session after it."""

        async def get(self, *args: Any, **kwargs: Any) -> None:
            if config.authorize_callback or self.application.prefix:  # not the studio's set-up: Panel's own way
                await super().get(*args, **kwargs)
                return
            self.set_header("Cache-Control", "no-store")  # the page names a short-lived session
            page, session_id, token = new_session_page(self.application, self.application_context, self.request,
                                                       title)
            self.set_header("Content-Type", "text/html")
            self.write(page)
            await self.finish()
            # now the session, while the browser loads the scripts; the websocket waits for it if it comes first
            await make_session(self.application_context, session_id, self.request, token, before_session)

    return EarlyPageHandler


def answer_at_once(app: Any, title: str, before_session: Callable[[], Awaitable[None]] | None = None) -> bool:
    """Make ``app``'s page handler (the application at ``/``) the one of :func:`early_page_handler`.

    Parameters
    ----------
    app : bokeh.server.tornado.BokehTornado
        The studio's Bokeh application (:func:`panel_application`), its server not started yet.
    title : str
        The page's title.
    before_session : coroutine function, optional
        See :func:`early_page_handler`.

    Returns
    -------
    bool
        Whether the handler was found and changed (False: the page is made as Panel makes it).
    """
    from panel.io.server import DocHandler

    handler = early_page_handler(title, before_session)
    changed = False
    for rule in app.wildcard_router.rules:
        if rule.target is DocHandler:
            rule.target = handler
            changed = True
    return changed
