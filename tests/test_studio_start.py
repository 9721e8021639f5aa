"""What makes ``modeshift studio``'s first page quick: its page answered before its session, few imports first.

* the page's request is answered at once with a page naming a new session (the same scripts and
  style sheets as Panel's own page), and the session is made after it, from the page made ahead;
* ``import modeshift`` loads no simulation code, and its public names keep what they were
  (``modeshift.simulate`` the function even once its sub-package is imported);
* ``modeshift studio`` runs without importing the other commands, with the same help and errors.
"""

from __future__ import annotations

import asyncio
import os
import re
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

SRC = Path(__file__).resolve().parents[1] / "src"
ENV = {**os.environ, "COLUMNS": "100", "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _python(code: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args, "-c", code], capture_output=True, text=True, env=ENV, timeout=600)


# ---------------------------------------------------------------------------------------------- the page first

def _assets(page: str) -> list[str]:
    """The page's scripts and style sheets (their addresses) and its title."""
    return re.findall(r'<(?:script[^>]* src|link[^>]* href)="([^"]*)"', page) + re.findall(r"<title>(.*)</title>", page)


def _studio_app(app: object, port: int) -> object:
    """The Bokeh application the studio serves ``app`` with (Panel's, as ``pn.serve`` makes it)."""
    from modeshift.studio.firstload import panel_application
    from modeshift.studio.server import LOCALHOST

    return panel_application({"/": app}, "t-studio", [f"{LOCALHOST}:{port}"], f"http://{LOCALHOST}:{port}/")


def test_the_page_is_answered_before_its_session_is_made():
    import panel as pn
    from bokeh.server.server import BaseServer
    from bokeh.util.token import get_session_id
    from tornado.httpclient import AsyncHTTPClient
    from tornado.httpserver import HTTPServer
    from tornado.ioloop import IOLoop
    from tornado.netutil import bind_sockets

    from modeshift.studio.firstload import answer_at_once
    from modeshift.studio.server import LOCALHOST, free_port

    made: list[int] = []

    def app() -> object:
        made.append(1)
        return pn.Row(pn.pane.HTML("<p id='ms-x'>the page</p>"))  # a layout at the root, as the studio's page

    sockets, port_panel = bind_sockets(0, LOCALHOST), free_port()
    port = sockets[0].getsockname()[1]
    bokeh_app = _studio_app(app, port)  # Bokeh's parts coordinated explicitly, as the studio does
    http = HTTPServer(bokeh_app)
    http.add_sockets(sockets)
    ours = BaseServer(IOLoop.current(), bokeh_app, http)
    theirs = pn.serve({"/": app}, port=port_panel, address=LOCALHOST, show=False, start=False, verbose=False,
                      title="t-studio", websocket_origin=[f"{LOCALHOST}:{port_panel}"])
    allowed = asyncio.Event()

    async def before_session() -> None:
        await allowed.wait()

    assert answer_at_once(bokeh_app, "t-studio", before_session)
    ours.start()
    theirs.start()

    async def check() -> None:
        client = AsyncHTTPClient()
        page = (await client.fetch(f"http://{LOCALHOST}:{port}/", request_timeout=120)).body.decode()
        assert made == [] and ours.get_sessions("/") == []  # answered, and no session made yet
        token = re.search(r'"token":"([^"]+)"', page).group(1)
        panel_page = (await client.fetch(f"http://{LOCALHOST}:{port_panel}/", request_timeout=120)).body.decode()
        assert made == [1]  # Panel's own handler makes the session before it answers
        assert _assets(page) == _assets(panel_page) and "t-studio" in _assets(page)
        allowed.set()
        for _ in range(2000):
            if ours.get_sessions("/"):
                break
            await asyncio.sleep(0.005)
        sessions = ours.get_sessions("/")
        assert made == [1, 1] and [s.id for s in sessions] == [get_session_id(token)]  # the session the page names
        assert len(sessions[0].document.roots) >= 1

    try:
        ours.io_loop.run_sync(check, timeout=300)
    finally:
        ours.stop()
        theirs.stop()


def test_the_page_pool_is_awaited_without_holding_the_loop():
    import threading

    from modeshift.studio.server import PagePool

    release = threading.Event()
    pool = PagePool(lambda: release.wait(60) and "page", refill_s=3600)
    ticks: list[int] = []

    async def main() -> None:
        waiting = asyncio.ensure_future(pool.ready())
        for i in range(5):  # the loop runs other callbacks while the page is being made
            await asyncio.sleep(0.01)
            ticks.append(i)
        assert not waiting.done()
        release.set()
        await asyncio.wait_for(waiting, 60)

    asyncio.run(main())
    assert ticks == [0, 1, 2, 3, 4] and pool.take() == "page"


# ---------------------------------------------------------------------------------------------- imports

def test_import_modeshift_loads_only_the_laws_specs_and_keeps_its_names():
    code = (
        "import sys, types\n"
        "import modeshift\n"
        "print(sorted(m for m in ('numba', 'pandas', 'scipy', 'modeshift.simulate', 'modeshift.scenario', "
        "'modeshift.control') if m in sys.modules))\n"
        "from modeshift.simulate import BatchResult\n"
        "import modeshift.simulate.results\n"
        "assert isinstance(modeshift.simulate, types.FunctionType), modeshift.simulate\n"
        "from modeshift import simulate, gains, load_scenario, InputError\n"
        "assert simulate is modeshift.simulate and BatchResult is modeshift.BatchResult\n"
        "assert modeshift.simulate(load_scenario('paper-2014'), 'baseline').status == 'ok'\n"
        "assert isinstance(modeshift.control, types.ModuleType) and callable(gains)\n"
        "assert set(modeshift.__all__) <= set(dir(modeshift))\n"
        "try:\n    modeshift.no_such_name\nexcept AttributeError as exc:\n    print('AttributeError', exc)\n"
    )
    res = _python(code)
    assert res.returncode == 0, res.stderr[-2000:]
    first, last = res.stdout.strip().splitlines()
    assert first == "['modeshift.control', 'modeshift.scenario']"  # the laws' specs, which enter the scenario
    assert last == "AttributeError module 'modeshift' has no attribute 'no_such_name'"


def test_studio_runs_without_the_other_commands_with_the_same_help_and_errors():
    from concurrent.futures import ThreadPoolExecutor

    from modeshift.cli import app

    bad_args = ((["--port", "0"], "--port"), (["-c", "nope"], "--controller"),
                (["--scenario", "no/such.toml"], "scenario"))
    with ThreadPoolExecutor(max_workers=2) as pool:  # independent processes, two at a time
        traced = pool.submit(_python, "import runpy, sys; sys.argv = ['modeshift', 'studio', '--help']; "
                             "runpy.run_module('modeshift', run_name='__main__')", "-X", "importtime")
        helped = pool.submit(_python, "import sys; sys.argv = ['modeshift', 'studio', '--help']; "
                             "from modeshift.cli import main; main()")
        refused = [pool.submit(_python, f"import sys; sys.argv = ['modeshift', 'studio', '--no-browser', *{args!r}]; "
                               "from modeshift.cli import main; main()") for args, _ in bad_args]
    res = traced.result()
    assert res.returncode == 0, res.stderr[-2000:]
    imported = set(re.findall(r"\|\s*([\w.]+)\s*$", res.stderr, flags=re.M))
    assert "modeshift.cli.studio" in imported and "typer" in imported
    assert not imported & {"modeshift.cli.app", "modeshift.cli.sweep", "modeshift.cli.report", "matplotlib",
                           "dask", "panel"}
    full = CliRunner().invoke(app, ["studio", "--help"], prog_name="modeshift", env={"COLUMNS": "100"})
    alone = helped.result()
    assert full.exit_code == 0 and alone.returncode == 0
    assert full.stdout.split() == alone.stdout.split()  # the same words (the terminal's width aside)
    for (args, field), done in zip(bad_args, refused, strict=True):
        bad = done.result()
        assert bad.returncode == 2 and bad.stdout == "", (args, bad.stderr)
        assert bad.stderr.startswith(f"error: {field}") and len(bad.stderr.strip().splitlines()) == 1


# ---------------------------------------------------------------------------------------------- the address first

def test_the_address_serves_the_head_and_its_scripts_before_panel_then_hands_over():
    import panel as pn
    from bokeh.server.server import BaseServer
    from bokeh.util.token import get_session_id
    from tornado.httpclient import AsyncHTTPClient

    from modeshift.studio.firstload import answer_at_once
    from modeshift.studio.listen import EarlyServer, script_files
    from modeshift.studio.server import LOCALHOST, free_port

    made: list[int] = []

    def app() -> object:
        made.append(1)
        return pn.Row(pn.pane.HTML("<p id='ms-x'>the page</p>"))

    async def main() -> None:
        early = EarlyServer(LOCALHOST, None, "t-studio")
        port, port_panel = early.port, free_port()
        client = AsyncHTTPClient()
        chunks: list[bytes] = []
        page_f = asyncio.ensure_future(client.fetch(f"http://{LOCALHOST}:{port}/", request_timeout=120,
                                                    streaming_callback=chunks.append))
        for _ in range(4000):  # the head comes while nothing of Panel's server exists
            if chunks:
                break
            await asyncio.sleep(0.005)
        head = b"".join(chunks).decode()
        assert head.startswith("<!DOCTYPE html>") and "static/js/bokeh.min.js" in head and "</head>" not in head
        assert not page_f.done()
        js = await client.fetch(f"http://{LOCALHOST}:{port}/static/js/bokeh.min.js", request_timeout=120)
        assert js.body == (script_files()["static/js/"] / "bokeh.min.js").read_bytes()
        bokeh_app = _studio_app(app, port)
        ours = BaseServer(early.io_loop, bokeh_app, early.http_server)  # served through the early socket
        theirs = pn.serve({"/": app}, port=port_panel, address=LOCALHOST, show=False, start=False, verbose=False,
                          title="t-studio", websocket_origin=[f"{LOCALHOST}:{port_panel}"])
        try:
            assert ours.port == port  # the one address, bound before Panel was imported
            assert answer_at_once(bokeh_app, "t-studio")
            early.hand_over(bokeh_app)
            ours.start()
            theirs.start()
            page = "".join(c.decode() for c in chunks) if (await page_f) else ""
            panel_page = (await client.fetch(f"http://{LOCALHOST}:{port_panel}/", request_timeout=120)).body.decode()
            strip = [re.sub(r"\?v=[^\"]*", "", a) for a in _assets(panel_page)]
            scripts = [a for a in _assets(page) if a.endswith(".js")]
            assert scripts == [a for a in strip if a.endswith(".js")] and len(scripts) >= 5  # in Panel's order
            assert sorted(_assets(page)) == sorted(strip) and "t-studio" in _assets(page)  # the same page
            assert page.count("<script") == panel_page.count("<script") and page.count("<meta charset") == 1
            token = re.search(r'"token":"([^"]+)"', page).group(1)
            for _ in range(2000):
                if ours.get_sessions("/"):
                    break
                await asyncio.sleep(0.005)
            assert [s.id for s in ours.get_sessions("/")] == [get_session_id(token)]  # the session the page names
            again = (await client.fetch(f"http://{LOCALHOST}:{port}/", request_timeout=120)).body.decode()
            assert _assets(again) == _assets(panel_page)  # from now on Panel's page, as the server writes it
        finally:
            early.stop()
            ours.stop()
            theirs.stop()

    asyncio.run(main())


def test_the_views_curves_are_the_trajectorys_without_pandas():
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from modeshift.scenario import load_scenario\n"
        "from modeshift.studio.page import make_page\n"
        "from modeshift.studio.session import Setup\n"
        "page = make_page(Setup('paper-2014', ('paper-mpc', 'baseline')), complete=False)\n"
        "print('pandas' in sys.modules)\n"
        "run = page.runs[0]\n"
        "import modeshift\n"
        "tr = modeshift.simulate(load_scenario('paper-2014'), 'paper-mpc').trajectory  # the DataFrame\n"
        "pairs = [('t_s', 't_s'), ('omega_m', 'omega_m_rad_s'), ('T_c', 'T_c_Nm'), ('jerk', 'jerk_m_s3'), "
        "('mode', 'mode')]\n"
        "same = all(np.array_equal(run.columns[a], tr[b].to_numpy(float), equal_nan=True) for a, b in pairs)\n"
        "slip = (tr['omega_e_rad_s'] - tr['omega_m_rad_s']).to_numpy(float)\n"
        "print(same and np.array_equal(run.columns['slip'], slip, equal_nan=True) and len(slip) > 100)\n"
    )
    res = _python(code)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split() == ["False", "True"]  # no pandas for the page; the same values as the DataFrame's
