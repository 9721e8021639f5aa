"""Sweep inputs are bounded and refused in one line: far-tail draws, row and chunk limits, the scheduler, sweep files.

Each test gives ``modeshift sweep`` (or the Python API) an input a user could give: a truncated normal far in its
tail (drawn exactly), a sweep too large for memory, a chunk size out of bounds, a scheduler that does not answer,
is not one or has a bad address, bad timeouts, a sweep file with a bad value, an empty or blocked ``--out``.  A
refusal is one line naming the field (exit code 2 on the command line) and writes nothing.  The shared sweep
file and reference runs are ``tests/_sweep_fixtures.py``'s.
"""

from __future__ import annotations

import importlib.util
import math
import socket
import threading
import time
import tomllib
import tracemalloc
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from modeshift.cli import app
from modeshift.errors import InputError
from modeshift.scenario import ScenarioError
from modeshift.sweep import load_spec, parse_spec, read_rows, run_sweep
from modeshift.sweep.runner import connect_scheduler, parse_scheduler_address
from modeshift.sweep.spec import DEFAULT_MAX_ROWS, MAX_SEED, truncnormal_from_uniform

_spec = importlib.util.spec_from_file_location("_sweep_fixtures", Path(__file__).with_name("_sweep_fixtures.py"))
sf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sf)  # the sweep file, its reference runs and the one-line check the modules share
SPEC, CHUNK, spec_of, one_line = sf.SPEC, sf.CHUNK, sf.spec_of, sf.one_line
reference = sf.reference


# --- 3. exact far-tail draws ----------------------------------------------------------------------------------------


def _tail_quantile(u: float, a: float, b: float) -> float:
    """Exact quantile of a standard normal truncated to [a, b], a > 0: root of log(1 - Phi) at the target."""
    from scipy.optimize import brentq
    from scipy.special import log_ndtr

    la, lb = log_ndtr(-a), log_ndtr(-b)
    target = la + math.log1p(-u * -math.expm1(lb - la))
    return brentq(lambda z: log_ndtr(-z) - target, a, b, xtol=1e-300, maxiter=500)


def test_truncnormal_far_tail_example_lies_near_the_lower_bound():
    sp = parse_spec(tomllib.loads('[monte_carlo]\nn = 20000\nseed = 1\n'
                                  '"road.f_r" = { truncnormal = [0.02, 0.0001, 0.5, 0.6] }\n'))
    x = sp.columns(0, sp.size)["road.f_r"]
    a = (0.5 - 0.02) / 0.0001  # 4800 standard deviations out: the offset above 0.5 is about Exp(a) in sd units
    assert x.min() >= 0.5 and x.max() < 0.5 + 0.0001 * 20 / a
    # exact mean of the offset, by quadrature of exp(-a t - t^2/2) over [0, b - a] (t in sd units)
    from scipy.integrate import quad

    w = (0.6 - 0.5) / 0.0001
    z0 = quad(lambda t: math.exp(-a * t - t * t / 2), 0, w, points=[10 / a], epsabs=0, epsrel=1e-13)[0]
    m1 = quad(lambda t: t * math.exp(-a * t - t * t / 2), 0, w, points=[10 / a], epsabs=0, epsrel=1e-13)[0] / z0
    offset = (x - 0.5) / 0.0001
    se = offset.std() / math.sqrt(offset.size)
    assert abs(offset.mean() - m1) < 4 * se
    assert abs(offset.std() - m1) < 0.05 * m1  # nearly exponential: sd equals the mean


@pytest.mark.parametrize(("a", "b"), [(38.0, 40.0), (45.0, 45.5), (100.0, 1e3), (4800.0, 5800.0), (1e4, 1e4 + 1e-3)])
@pytest.mark.parametrize("side", ["upper", "lower"])
def test_truncnormal_far_tail_is_exact_against_the_quantile_function(a, b, side):
    u = np.random.default_rng(3).uniform(0.0, 1.0, 25)
    mean, sd = 0.3, 0.002
    if side == "upper":
        x = truncnormal_from_uniform(u, mean, sd, mean + a * sd, mean + b * sd)
        offset = (x - (mean + a * sd)) / sd
    else:
        x = truncnormal_from_uniform(u, mean, sd, mean - b * sd, mean - a * sd)
        offset = ((mean - a * sd) - x) / sd
    exact = np.array([_tail_quantile(v, a, b) - a for v in u])
    spread = min(1.0 / a, b - a)
    # ~1e-9 of the spread is where a double holds the bound and the offset together
    np.testing.assert_allclose(offset, exact, rtol=0, atol=2e-7 * spread)


@pytest.mark.parametrize("params", [(1450, 80, 1300, 1700), (30, 10, 10, 60), (0.02, 0.01, 0.015, 0.05),
                                    (2000, 10, 2100, 2101), (0.0, 1.0, -29.0, -28.0), (0.0, 1.0, 29.0, 30.0)])
def test_truncnormal_draws_of_ordinary_parameters_are_unchanged(params):
    """Within 30 sd the draws are bit for bit those of the plain inversion the sweeps used so far."""
    from scipy.special import ndtr, ndtri

    mean, sd, lo, hi = params
    u = np.random.default_rng(11).uniform(0.0, 1.0, 500)
    a, b = (lo - mean) / sd, (hi - mean) / sd
    flip = a > 0
    if flip:
        a, b = -b, -a
    z = ndtri(ndtr(a) + u * (ndtr(b) - ndtr(a)))
    plain = np.clip(mean + sd * (-z if flip else z), lo, hi)
    assert np.array_equal(truncnormal_from_uniform(u, mean, sd, lo, hi), plain)


def test_truncnormal_beyond_float_range_is_refused():
    with pytest.raises(ScenarioError) as ei:
        parse_spec(tomllib.loads('[monte_carlo]\nn = 2\nseed = 1\n'
                                 '"road.f_r" = { truncnormal = [0.0, 1e-320, 0.01, 0.03] }\n'))
    assert one_line(ei.value) and "monte_carlo.road.f_r: truncnormal" in str(ei.value)


# --- 4. bounded sizes -----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("text", "needle"), [
    ('[monte_carlo]\nn = 1000000000\nseed = 1\n"road.f_r" = { normal = [0.02, 0.001] }\n',
     "monte_carlo.n: got 1000000000"),
    ('[monte_carlo]\nn = 1000000000000000000\nseed = 1\n"road.f_r" = { normal = [0.02, 0.001] }\n', "monte_carlo.n"),
    ('[grid]\n"road.f_r" = { linspace = [0.01, 0.03, 1000000000000] }\n', "linspace: got count 1000000000000"),
    ('[grid]\n"road.f_r" = { linspace = [0.01, 0.03, 3000] }\n"controller.r_w2" = { linspace = [1, 9, 3000] }\n',
     "grid: got 3000 x 3000 = 9000000 points"),
    ('[grid]\n"road.f_r" = [0.01, 0.02]\n[monte_carlo]\nn = 3000000\nseed = 1\n'
     '"vehicle.mass_kg" = { normal = [2300, 100] }\n', "6000000 transitions with the 2 grid points"),
])
def test_sweeps_over_the_row_limit_are_refused_before_anything_is_allocated(text, needle):
    tracemalloc.start()
    try:
        t0 = time.perf_counter()
        with pytest.raises(ScenarioError) as ei:
            parse_spec(tomllib.loads(text))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    msg = str(ei.value)
    assert one_line(msg) and needle in msg and "--max-rows" in msg, msg
    assert peak < 20 * 2**20 and time.perf_counter() - t0 < 5


def test_max_rows_lets_a_larger_sweep_through_and_draw_memory_is_still_bounded():
    text = '[monte_carlo]\nn = 30\nseed = 1\n"road.f_r" = { normal = [0.02, 0.001] }\n'
    with pytest.raises(ScenarioError, match="monte_carlo.n: got 30; allowed: at most 20 transitions"):
        parse_spec(tomllib.loads(text), max_rows=20)
    assert parse_spec(tomllib.loads(text), max_rows=30).size == 30
    assert DEFAULT_MAX_ROWS == 5_000_000
    many = "\n".join(f'"{k}" = {{ normal = [1, 0.1] }}' for k in (
        "vehicle.mass_kg", "road.f_r", "road.grade_deg", "controller.r_w1", "controller.r_w2", "controller.r_w3",
        "driver.demand_rate_Nm_s", "supervisor.epsilon_rad_s", "clutch.F_c_max_N", "driver.T_dem_max_Nm"))
    huge = f"[monte_carlo]\nn = 1000000000\nseed = 1\n{many}\n"  # 10 x 1e9 draws: 75 GiB
    tracemalloc.start()
    try:
        with pytest.raises(ScenarioError) as ei:
            parse_spec(tomllib.loads(huge), max_rows=1_000_000_000)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert "GiB in memory" in str(ei.value) and peak < 20 * 2**20
    for bad in (0, -1, 10**10, 2.5, True):
        with pytest.raises(ScenarioError, match="max_rows: got"):
            parse_spec(tomllib.loads(text), max_rows=bad)


def test_cli_row_limit_and_chunk_bounds(tmp_path):
    spec_file = tmp_path / "s.toml"
    spec_file.write_text('[monte_carlo]\nn = 30\nseed = 1\n"road.f_r" = { normal = [0.02, 0.001] }\n')
    r = CliRunner()
    for extra, needle in ((["--max-rows", "20"], "monte_carlo.n"), (["--max-rows", "0"], "--max-rows"),
                          (["--chunk", "0"], "--chunk: got 0"), (["--chunk", "100001"], "--chunk: got 100001"),
                          (["--chunk", "-3"], "--chunk")):
        res = r.invoke(app, ["sweep", str(spec_file), "--out", str(tmp_path / "o"), "--no-progress", *extra])
        assert res.exit_code == 2 and one_line(res.stderr) and needle in res.stderr, (extra, res.output)
        assert not (tmp_path / "o").exists()
    res = r.invoke(app, ["sweep", str(spec_file), "--out", str(tmp_path / "o"), "--no-progress", "--max-rows", "30",
                         "--chunk", "7"])
    assert res.exit_code == 0, res.output
    assert len(read_rows(tmp_path / "o")) == 30


def test_too_many_chunks_are_refused():
    sp = parse_spec(tomllib.loads('[monte_carlo]\nn = 20001\nseed = 1\n"road.f_r" = { normal = [0.02, 0.001] }\n'))
    with pytest.raises(InputError) as ei:
        run_sweep(sp, "/nonexistent/never-created", chunk=2)
    assert one_line(ei.value) and "--chunk: got 2, 10001 chunks" in str(ei.value) and "at least 3" in str(ei.value)
    assert not Path("/nonexistent").exists()


# --- 4. the scheduler: address, timeouts, nothing written on failure ------------------------------------------------


class SilentServer:
    """A loopback TCP server that accepts connections and never answers (or answers ``reply`` once)."""

    def __init__(self, reply: bytes | None = None):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.reply = reply
        self.conns: list[socket.socket] = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.reply is not None:
                try:
                    c.sendall(self.reply)
                    c.close()
                except OSError:
                    pass

    def close(self) -> None:
        try:
            self.sock.shutdown(socket.SHUT_RDWR)  # wakes the blocked accept (close alone does not)
        except OSError:
            pass
        self.sock.close()
        for c in self.conns:
            c.close()
        self.thread.join(timeout=10)


def _refused_address() -> str:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    return f"tcp://127.0.0.1:{port}"


def test_scheduler_that_accepts_and_never_answers_fails_within_the_timeout(tmp_path):
    server = SilentServer()
    try:
        out = tmp_path / "out"
        t0 = time.perf_counter()
        with pytest.raises(InputError) as ei:
            run_sweep(spec_of(7), out, scheduler=server.address, answer_timeout_s=0.5)
        elapsed = time.perf_counter() - t0
        assert server.conns, "the server saw no connection"
    finally:
        server.close()
    msg = str(ei.value)
    assert one_line(msg) and msg.startswith(f"--scheduler: {server.address}: connected, but no answer within 0.5 s")
    assert ei.value.field == "--scheduler"
    assert elapsed < 5.0, elapsed
    assert not out.exists()


def test_peer_that_answers_but_is_not_a_scheduler_is_refused(tmp_path):
    server = SilentServer(reply=b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
    try:
        with pytest.raises(InputError) as ei:
            connect_scheduler(server.address, answer_timeout_s=2)
    finally:
        server.close()
    assert one_line(ei.value) and str(ei.value).startswith(f"--scheduler: {server.address}: connected, but")


def test_refused_scheduler_port_fails_at_once_and_leaves_nothing_so_a_retry_works(reference, tmp_path):
    addr = _refused_address()
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(SPEC.format(seed=7))
    out = tmp_path / "out"
    t0 = time.perf_counter()
    res = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", str(out), "--scheduler", addr, "--no-progress"])
    elapsed = time.perf_counter() - t0
    assert res.exit_code == 2, res.output
    err = res.stderr.strip().splitlines()
    assert err[-1] == f"error: --scheduler: {addr}: connection refused (nothing listens there); allowed: the address " \
                      "of a running Dask scheduler"
    assert elapsed < 10.0 and not out.exists()
    # the plain retry (here in this process) is not refused
    res = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", str(out), "--chunk", str(CHUNK),
                                   "--no-progress"])
    assert res.exit_code == 0, res.output
    pd.testing.assert_frame_equal(read_rows(out), reference["rows7"], check_exact=True)


@pytest.mark.parametrize("address", ["http://127.0.0.1:8786", "evil", "", "tcp://127.0.0.1", "tcp://127.0.0.1:0",
                                     "tcp://127.0.0.1:70000", "tcp://:8786", "tcp://h:87 86", "inproc://x",
                                     "tcp://127.0.0.1:8786/path"])
def test_bad_scheduler_addresses_are_refused_with_one_line(address, tmp_path):
    with pytest.raises(InputError) as ei:
        parse_scheduler_address(address)
    assert one_line(ei.value) and str(ei.value).startswith("--scheduler: got")
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(SPEC.format(seed=7))
    res = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", str(tmp_path / "o"), "--scheduler", address])
    assert res.exit_code == 2 and one_line(res.stderr) and "--scheduler" in res.stderr, res.output
    assert not (tmp_path / "o").exists()


def test_good_addresses_parse():
    assert parse_scheduler_address("tcp://127.0.0.1:8786") == ("tcp", "127.0.0.1", 8786)
    assert parse_scheduler_address("tls://scheduler.example:8786") == ("tls", "scheduler.example", 8786)
    assert parse_scheduler_address("tcp://[::1]:1") == ("tcp", "::1", 1)


@pytest.mark.parametrize(("option", "value"), [("--connect-timeout", "0"), ("--answer-timeout", "-1"),
                                               ("--connect-timeout", "inf"), ("--answer-timeout", "1e9")])
def test_bad_timeouts_are_refused(option, value, tmp_path):
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(SPEC.format(seed=7))
    res = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", str(tmp_path / "o"), option, value])
    assert res.exit_code == 2 and one_line(res.stderr) and option in res.stderr, res.output


def test_cli_defaults_are_the_documented_constants():
    import inspect

    from modeshift.cli.sweep import sweep_command
    from modeshift.sweep import DEFAULT_ANSWER_TIMEOUT_S, DEFAULT_CONNECT_TIMEOUT_S

    params = inspect.signature(sweep_command).parameters
    assert params["max_rows"].default == DEFAULT_MAX_ROWS
    assert params["connect_timeout"].default == DEFAULT_CONNECT_TIMEOUT_S == 10.0
    assert params["answer_timeout"].default == DEFAULT_ANSWER_TIMEOUT_S == 10.0


# --- 5. sweep files: one line naming the field, never a traceback ---------------------------------------------------

G = '[grid]\n"controller.r_w2" = [1, 4]\n'
MC = '"road.f_r" = { normal = [0.02, 0.001] }\n'
BIG = "1" + "0" * 400  # an integer above 1e308


@pytest.mark.parametrize(("text", "needle"), [
    ('controller = ["paper-mpc"]\n' + G, "controller: got ['paper-mpc']"),
    ("controller = 3\n" + G, "controller: got 3"),
    ('scenario = ["paper-2014"]\n' + G, "scenario: got"),
    ('scenario = " "\n' + G, "scenario: got"),
    ("[monte_carlo]\nn = 3\nseed = 1e32\n" + MC, "monte_carlo.seed: got 1e+32"),
    ("[monte_carlo]\nn = 3\nseed = 100000000000000000000000000000000\n" + MC, "monte_carlo.seed: got 1000"),
    (f"[monte_carlo]\nn = 3\nseed = {MAX_SEED + 1}\n" + MC, "monte_carlo.seed"),
    ("[monte_carlo]\nn = 3\nseed = -1\n" + MC, "monte_carlo.seed: got -1"),
    ("[monte_carlo]\nn = 3\nseed = 1.5\n" + MC, "monte_carlo.seed: got 1.5"),
    ("[monte_carlo]\nn = 3.0\nseed = 1\n" + MC, "monte_carlo.n: got 3.0"),
    ("[monte_carlo]\nn = -3\nseed = 1\n" + MC, "monte_carlo.n: got -3"),
    ("[monte_carlo]\nn = true\nseed = 1\n" + MC, "monte_carlo.n: got True"),
    ("[monte_carlo]\nn = 1e18\nseed = 1\n" + MC, "monte_carlo.n: got 1e+18"),
    ('[monte_carlo]\nn = "10"\nseed = 1\n' + MC, "monte_carlo.n: got '10'"),
    (f'[grid]\n"controller.r_w2" = [1, {BIG}]\n', "grid.controller.r_w2: got [1, 1000"),
    (f'[grid]\n"controller.r_w2" = {{ linspace = [0, {BIG}, 3] }}\n', "grid.controller.r_w2: linspace"),
    (f'[set]\n"sim.duration_s" = {BIG}\n' + G, "set.sim.duration_s: got 1000"),
    (f'[monte_carlo]\nn = 3\nseed = 1\n"road.f_r" = {{ normal = [{BIG}, 1] }}\n', "monte_carlo.road.f_r: normal"),
    ('[grid]\n"controller.r_w2" = []\n', "grid.controller.r_w2: got []"),
    ('[grid]\n"controller.r_w2" = ["a", "b"]\n', "grid.controller.r_w2: got ['a', 'b']"),
    ('[grid]\n"controller.r_w2" = [true, false]\n', "grid.controller.r_w2: got [True, False]"),
    ('[grid]\n"controller.r_w2" = [[1], [2]]\n', "grid.controller.r_w2"),
    ('[grid]\n"controller.r_w2" = { linspace = [1, 2, 2.5] }\n', "grid.controller.r_w2: linspace"),
    ('[grid]\n"controller.r_w2" = 4\n', "grid.controller.r_w2: got 4"),
    ("grid = 3\n", "grid: got 3"),
    ("monte_carlo = [1]\n" + G, "monte_carlo: got [1]"),
    ('seed = 3\n' + G, "seed: unknown key of a sweep file"),
    ('[sweep]\nn = 3\n', "sweep: unknown key of a sweep file"),
    ('description = 3\n' + G, "description: got 3"),
    ('set = 3\n' + G, "set: got 3"),
    ('[monte_carlo]\nn = 3\nseed = 1\n"road.f_r" = { uniform = [-1e308, 1e308] }\n', "monte_carlo.road.f_r: uniform"),
])
def test_bad_sweep_files_give_one_line_naming_the_field(text, needle, tmp_path):
    with pytest.raises(ScenarioError) as ei:
        parse_spec(tomllib.loads(text), text=text)
    assert one_line(ei.value) and needle in str(ei.value) and "allowed" in str(ei.value), str(ei.value)
    f = tmp_path / "bad.toml"
    f.write_text(text)
    res = CliRunner().invoke(app, ["sweep", str(f), "--out", str(tmp_path / "o"), "--no-progress"])
    assert res.exit_code == 2, res.output
    assert one_line(res.stderr) and needle in res.stderr and "Traceback" not in res.output
    assert not (tmp_path / "o").exists()


def test_base_scenario_with_an_integer_too_large_for_a_float(tmp_path):
    (tmp_path / "huge.toml").write_text(f'extends = "paper-2014"\n[vehicle]\nmass_kg = {BIG}\n')
    f = tmp_path / "s.toml"
    f.write_text('scenario = "huge.toml"\n' + G)
    with pytest.raises(ScenarioError) as ei:
        load_spec(f)
    msg = str(ei.value)
    # named by the scenario layer (the field and the number of digits) or by the sweep (the file)
    assert one_line(ei.value) and (("vehicle.mass_kg" in msg and "digits" in msg)
                                   or (msg.startswith("scenario: ") and "too large for a float" in msg))


def test_sweep_file_that_is_not_utf8_too_big_or_a_folder(tmp_path):
    f = tmp_path / "latin.toml"
    f.write_bytes(b'description = "caf\xe9"\n' + G.encode())
    with pytest.raises(ScenarioError, match=r"not UTF-8 text \(byte 0xe9 at offset 18\)"):
        load_spec(f)
    big = tmp_path / "big.toml"
    big.write_text(G + "# " + "x" * (1 << 20) + "\n")
    with pytest.raises(ScenarioError, match="at most 1048576"):
        load_spec(big)
    with pytest.raises(ScenarioError, match="is not a file"):
        load_spec(tmp_path)
    for p in (f, big, tmp_path):
        res = CliRunner().invoke(app, ["sweep", str(p), "--out", str(tmp_path / "o")])
        assert res.exit_code == 2 and one_line(res.stderr) and "sweep spec" in res.stderr, res.output


def test_empty_out_is_refused_and_nothing_lands_in_the_current_directory(tmp_path, monkeypatch):
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(SPEC.format(seed=7))
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    for out in ("", "  "):
        res = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", out, "--no-progress"])
        assert res.exit_code == 2 and one_line(res.stderr) and "--out: empty" in res.stderr, res.output
        with pytest.raises(InputError, match="--out: empty"):
            run_sweep(spec_of(7), out)
    assert not list(cwd.iterdir())
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    res = CliRunner().invoke(app, ["sweep", str(spec_file), "--out", str(blocker), "--no-progress"])
    assert res.exit_code == 2 and one_line(res.stderr) and "is a file" in res.stderr
