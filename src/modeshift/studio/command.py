"""``modeshift studio``: the command (registered in :mod:`modeshift.cli.app`)."""

from __future__ import annotations

import typer

__all__ = ["studio_command", "STUDIO_HELP"]

STUDIO_HELP = ("Tune a transition live in the browser: up to three strategies side by side, a Monte Carlo on demand, "
               "and the run line, scenario, sweep file, C or FMU of what you see. See docs/studio.md.")


def studio_command(
    scenario: str = typer.Option(
        "paper-2014", "--scenario", "-s",
        help="Shipped scenario name (paper-2014, realistic, realistic-compliant) or the path of a TOML file."),
    controller: list[str] = typer.Option(
        None, "--controller", "-c",
        help="Strategy drawn (repeatable, up to 3; default paper-mpc and baseline): one of {strategies}."),
    port: int | None = typer.Option(None, "--port", help="Port to listen on (default: a free port)."),
    host: str | None = typer.Option(
        None, "--host", help="Address to bind (default 127.0.0.1). Another address makes the studio reachable "
        "from other machines, without any login."),
    no_browser: bool = typer.Option(False, "--no-browser", help="Do not open the page in a browser."),
) -> None:
    """Tune a transition live in the browser: a local web app; Ctrl-C stops it.

    Parameters
    ----------
    scenario : str
        Base scenario (the page never names a file).
    controller : list of str
        Strategies drawn side by side (1 to 3).
    port : int, optional
        Port; a free one by default.
    host : str, optional
        Address to bind; 127.0.0.1 by default.
    no_browser : bool
        Do not open a browser.
    """
    from ..cli.common import err_console
    from ..scenario import load_scenario
    from .server import LOCALHOST, check_port, serve
    from .session import Setup, check_strategies

    controllers = check_strategies(controller or ["paper-mpc", "baseline"])
    if port is not None:
        check_port(port)
    load_scenario(scenario)  # a bad scenario fails here, one line
    if host is not None and host != LOCALHOST:
        err_console.print(f"warning: --host {host}: the studio is reachable from other machines on this address; "
                          "it has no login, and anyone who reaches it can run simulations and build files on this "
                          "machine", markup=False, highlight=False)
    serve(Setup(scenario, controllers), host=host or LOCALHOST, port=port, open_browser=not no_browser,
          echo=typer.echo)
