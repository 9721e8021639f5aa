"""Shared fixtures: the paper's nominal scenario and closed-loop runs recorded once per session."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import modeshift
from modeshift.control import Command, Measurement, make_strategy
from modeshift.scenario import Scenario, ScenarioBatch
from modeshift.simulate import BatchResult

SRC = Path(__file__).resolve().parents[1] / "src"

if os.environ.get("PYTEST_XDIST_WORKER") and os.environ.get("COLUMNS") == "80":
    # a test process of pytest-xdist (make test) finds COLUMNS=80 in its environment, which a run in one process
    # does not: the command line's tables would be 80 columns wide there and 160 here (cli.common.make_console)
    os.environ.pop("COLUMNS")


# --- the command line, built once per process ----------------------------------------------------------------------

def _command_built_once():
    """``typer.testing.CliRunner.invoke`` builds the click command of the app again on every call (a few tens of
    ms: every command's signature read anew); the program builds it once per process, and so do the tests:
    each invocation still parses its arguments, makes its context and runs the command."""
    import typer.main
    import typer.testing

    built: dict[int, tuple[object, object]] = {}

    def get_command(typer_instance):
        hit = built.get(id(typer_instance))
        if hit is None or hit[0] is not typer_instance:
            hit = (typer_instance, typer.main.get_command(typer_instance))
            built[id(typer_instance)] = hit
        return hit[1]

    typer.testing._get_command = get_command


_command_built_once()


# --- one object cache for the whole run ----------------------------------------------------------------------------

@pytest.fixture(scope="session", autouse=True)
def object_cache(tmp_path_factory):
    """The tests build a generated controller or an FMU about 200 times, most holding OSQP's generated solver (15
    files that take 1.5 s to compile): every build of the run, in either test process and in the command lines they
    start, shares one object cache (:mod:`modeshift.export.objcache`) in the run's temporary folder, so that a file
    is compiled once per distinct preprocessed text.  A run started with ``MODESHIFT_OBJECT_CACHE`` set keeps it."""
    from modeshift.export.objcache import CACHE_ENV

    if os.environ.get(CACHE_ENV):
        yield Path(os.environ[CACHE_ENV])
        return
    base = tmp_path_factory.getbasetemp()
    folder = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "object-cache"
    os.environ[CACHE_ENV] = str(folder)
    yield folder
    os.environ.pop(CACHE_ENV, None)


# --- make test's two processes (pytest -n 2 --dist loadscope) -------------------------------------------------------

LONGEST_FIRST = (
    "test_robust_tuning.py", "test_newcomer.py", "test_fuzz.py", "test_studio.py", "test_bench_v2_lockup.py",
    "test_shipped_sources.py", "test_pages_layout.py", "test_new_law.py", "test_sweep_integrity.py",
    "test_sweep_dask.py", "test_report.py", "test_tuning.py", "test_sweep_worker_death.py",
    "test_bench_step_cost.py", "test_bench.py", "test_codegen.py",
)
"""The modules that take longest in a whole run (``--durations``), longest first: handed out first, so that
the last modules to run are short ones and neither process waits long for the other at the end."""

SHARED_SCOPES = {"test_golden.py": "test_report.py", "test_studio_latency.py": "test_studio.py",
                 "test_terminal_tables.py": "test_pages_layout.py"}
"""Modules that run in the process of another module, after it: they use its session fixture (the
``reproduce`` report, the studio in the browser, a benchmark run), which each process makes once."""


def _module_name(nodeid: str) -> str:
    return nodeid.split("::", 1)[0].rsplit("/", 1)[-1]


def pytest_collection_modifyitems(config, items):
    """The longest modules first (:data:`LONGEST_FIRST`), a module that shares another's scope right after it
    (:data:`SHARED_SCOPES`), the others in their order; each module's tests keep theirs."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    first = {}
    for i, item in enumerate(items):
        first.setdefault(_module_name(item.nodeid), i)

    def key(pair):
        i, item = pair
        name = _module_name(item.nodeid)
        host = SHARED_SCOPES.get(name, name)
        return (rank.get(host, len(rank)), first.get(host, first[name]), host != name, i)

    items[:] = [item for _, item in sorted(enumerate(items), key=key)]


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config, log):
    """``--dist loadscope`` with the modules handed out in collection order (the order above, not by their
    number of tests) and the modules of :data:`SHARED_SCOPES` in one scope."""
    if config.getvalue("dist") != "loadscope":
        return None
    from xdist.scheduler import LoadScopeScheduling

    class Scheduling(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            scope = super()._split_scope(nodeid)
            path, _, name = scope.rpartition("/")
            host = SHARED_SCOPES.get(name)
            return scope if host is None else f"{path}/{host}" if path else host

    config.option.loadscopereorder = False
    return Scheduling(config, log)


class RecordingStrategy:
    """Wraps a strategy behind a plain Python object, so that the closed loop steps it through object
    mode, and keeps every command it issues (held and armed) and the speeds it is given."""

    def __init__(self, inner):
        self.inner = inner
        self.name = inner.name
        self.commands: list[Command] = []
        self.speeds: list[np.ndarray] = []

    def reset(self, seed: int | None = None) -> None:
        self.inner.reset(seed)
        self.commands = []
        self.speeds = []

    def step(self, meas: Measurement) -> Command:
        cmd = self.inner.step(meas)
        self.commands.append(cmd)
        self.speeds.append(np.stack([meas.omega_m_rad_s, meas.omega_e_rad_s], axis=1))  # a copy
        return cmd

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Commands ``(n, B, 3)`` as ``[T_m, T_c, T_e]`` N m, measured speeds ``(n, B, 2)`` as
        ``[omega_m, omega_e]`` rad/s, and modes ``(n, B)``, one row per step."""
        u = np.array([np.stack([c.T_m_Nm, c.T_c_Nm, c.T_e_Nm], axis=1) for c in self.commands])
        return u, np.array(self.speeds), np.array([np.asarray(c.mode).copy() for c in self.commands])


@dataclass
class Recorded:
    """A closed-loop run of a batch of one and the held commands that produced it."""

    result: BatchResult
    T_m: np.ndarray
    T_c: np.ndarray
    T_e: np.ndarray
    engine_on: np.ndarray
    lockup: np.ndarray
    """(N, 3) armed lock-up triples, NaN where none."""


def record(batch: ScenarioBatch, controller: str) -> Recorded:
    """Run the closed loop on a batch of one and record the held commands."""
    rec = RecordingStrategy(make_strategy(controller, batch))
    res = modeshift.simulate_batch(batch, strategy=rec, energies=True)
    cmds = rec.commands
    lk = np.array(
        [[np.nan] * 3 if c.lockup is None else [float(a[0]) for a in c.lockup] for c in cmds], dtype=float
    )
    return Recorded(
        result=res,
        T_m=np.array([c.T_m_Nm[0] for c in cmds]),
        T_c=np.array([c.T_c_Nm[0] for c in cmds]),
        T_e=np.array([c.T_e_Nm[0] for c in cmds]),
        engine_on=np.array([bool(c.engine_on[0]) for c in cmds]),
        lockup=lk,
    )


@pytest.fixture(scope="session")
def paper() -> Scenario:
    """The shipped nominal scenario ``paper-2014``."""
    return modeshift.load_scenario("paper-2014")


@pytest.fixture(scope="session")
def paper_batch(paper: Scenario) -> ScenarioBatch:
    """``paper-2014`` as a batch of one."""
    return ScenarioBatch.from_scenarios([paper])


@pytest.fixture(scope="session")
def recorded(paper_batch: ScenarioBatch) -> dict[str, Recorded]:
    """Nominal closed-loop runs of both controllers with their held commands."""
    return {name: record(paper_batch, name) for name in ("baseline", "paper-mpc")}


@pytest.fixture(scope="session")
def nominal(paper: Scenario) -> dict[str, modeshift.Result]:
    """``modeshift.simulate`` on the nominal scenario for both controllers."""
    return {name: modeshift.simulate(paper, name) for name in ("baseline", "paper-mpc")}


@pytest.fixture(scope="session")
def recording_strategy() -> type[RecordingStrategy]:
    """:class:`RecordingStrategy`, for tests that step a strategy from Python."""
    return RecordingStrategy


@pytest.fixture(scope="session")
def recorder():
    """The :func:`record` helper, for tests that record runs of their own scenarios."""
    return record


def energy_balance_of(sc: Scenario, br: BatchResult, j: int = 0) -> tuple[float, float]:
    """``(work, stored_and_lost)`` of scenario ``j`` of a run with ``energies=True``, J: the work of motor, engine
    and ISG (positive when the machine drives the driveline), and the change of kinetic energy (the motor side with
    the vehicle's reflected inertia, the engine side) plus the viscous, road and clutch-friction losses (positive);
    equal when the balance closes."""
    wm, we = br.omega_m_rad_s[:, j], br.omega_e_rad_s[:, j]
    ke = 0.5 * sc.derived["J_m_eq_kg_m2"] * wm**2 + 0.5 * sc.engine.J_e_kg_m2 * we**2
    work = br.E_motor_J[:, j].sum() + br.E_engine_J[:, j].sum() + br.E_isg_J[:, j].sum()
    losses = br.E_viscous_J[:, j].sum() + br.E_road_J[:, j].sum() + br.W_fric_J[:, j].sum()
    return float(work), float(ke[-1] - ke[0] + losses)


@pytest.fixture(scope="session")
def energy_balance():
    """The :func:`energy_balance_of` helper, for the strategies' energy-balance tests."""
    return energy_balance_of


@pytest.fixture(scope="session")
def reproduced(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """``modeshift reproduce --out DIR --format json`` run once: ``(DIR, stdout)`` (tests/test_report.py checks the
    files, tests/test_golden.py the numbers)."""
    from typer.testing import CliRunner

    from modeshift.cli import app

    out = tmp_path_factory.mktemp("rep") / "report"
    r = CliRunner().invoke(app, ["reproduce", "--out", str(out), "--format", "json"])
    assert r.exit_code == 0, r.output
    return out, r.stdout


@pytest.fixture(scope="session")
def bench_v1_nominal_realistic():
    """``run_bench`` of every entry of ``tests/data/bench-tuned-defaults.toml`` on suite-v1's ``nominal`` and
    ``realistic`` families, run once (tests/test_pages_layout.py lays out its page, tests/test_terminal_tables.py
    its table); a test changes none of it."""
    from modeshift.bench import load_suite, load_tuned, run_bench

    defaults = Path(__file__).resolve().parent / "data" / "bench-tuned-defaults.toml"
    suite = load_suite("v1")
    return run_bench(suite, load_tuned(path=defaults), families=suite.select(["nominal", "realistic"]),
                     tuned_source=str(defaults))


def _chromium_executable() -> str | None:
    import shutil

    for name in ("/usr/bin/chromium", "chromium", "chromium-browser"):
        p = shutil.which(name)
        if p:
            return p
    return None


@pytest.fixture
def render_dom(tmp_path):
    """``render_dom(page)``: the DOM headless Chromium makes of an HTML file after its scripts ran (skips without it).

    The page is loaded from its own folder, so its relative links resolve as a reader's would.
    """
    import subprocess

    exe = _chromium_executable()
    if exe is None:
        pytest.skip("headless Chromium not installed (Debian package 'chromium'; .ci/run installs it)")

    def render(page) -> tuple[str, str, int]:
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=10000", "--dump-dom",
               page.as_uri()]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except subprocess.TimeoutExpired:
            pytest.fail("chromium did not finish within 120 s")
        return proc.stdout, proc.stderr, proc.returncode

    return render


def _start_studio(args: list[str], timeout_s: float = 900.0) -> tuple[subprocess.Popen, str]:
    env = {**os.environ, "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-m", "modeshift", "studio", "--no-browser", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    t0 = time.monotonic()
    line = ""
    while time.monotonic() - t0 < timeout_s:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            break
        m = re.search(r"(http://\S+/)", line)
        if m:
            return proc, m.group(1)
    proc.kill()
    raise AssertionError(f"the studio did not start: {line!r} {proc.stderr.read()[-800:]}")


@pytest.fixture
def start_studio():
    """``modeshift studio --no-browser ARGS`` in a subprocess: ``(proc, url)`` once it prints its address."""
    return _start_studio


STUDIO_IN_BROWSER_ARGS = ["-c", "paper-mpc", "-c", "baseline"]
"""The strategies of the studio the browser tests share (:func:`studio_in_browser`)."""


@pytest.fixture(scope="session")
def studio_in_browser():
    """The URL of one ``modeshift studio --no-browser -c paper-mpc -c baseline`` for every browser test.

    Started on first use, stopped (SIGTERM) when the session ends.  Each test opens its own page,
    i.e. its own session with its own values, runs and Monte Carlo: the tests do not see each other.
    """
    import signal

    proc, url = _start_studio(STUDIO_IN_BROWSER_ARGS)
    try:
        yield url
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
