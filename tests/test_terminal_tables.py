"""Tables in a terminal: the leaderboard and the sweep report keep every number and name whole at 80 and 120 columns."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import pytest
from rich.console import Console
from typer.testing import CliRunner

from modeshift.cli import app
from modeshift.cli.bench import render_leaderboard
from modeshift.cli.tables import Col, fitted_tables

HERE = Path(__file__).resolve().parent
DEFAULTS = HERE / "data" / "bench-tuned-defaults.toml"
runner = CliRunner()
WIDTHS = (80, 120)

# the leaderboard's numbers and how many decimals the table gives each (a value may also read as x.xe-yy)
FLOATS = {"jerk_median_m_s3": 2, "jerk_worst_m_s3": 2, "wsl_median_J": 3, "wsl_worst_J": 3,
          "torque_hole_median_Nms": 2, "vdv_median_m_s175": 3, "lock_time_median_s": 3}
SHARES = ("share_jerk_under_10", "share_jerk_under_17_64")


def _tokens(text: str) -> set[str]:
    return set(re.split(r"[\s│┃|]+", text))


def _render(doc: dict, width: int) -> str:
    con = Console(width=width, file=io.StringIO(), record=True, color_system=None)
    render_leaderboard(doc, con)
    return con.export_text()


def _assert_leaderboard_whole(doc: dict, text: str, width: int) -> None:
    assert "…" not in text
    tables = text.split("Medians and worst cases")[0]  # the worst cases' command lines are soft-wrapped
    assert max(len(line) for line in tables.splitlines()) <= width
    tokens = _tokens(tables)
    for r in doc["leaderboard"]:
        assert r["name"] in tokens, r["name"]
        assert f"{r['ok']}/{r['cases']}" in tokens
        for k, nd in FLOATS.items():
            v = r[k]
            if v is None:
                continue
            forms = {f"{v:.{nd}f}", f"{v:.1e}"}
            assert forms & tokens, (r["name"], k, v)
        for k in SHARES:
            assert f"{100 * r[k]:.1f}%" in tokens, (r["name"], k)
        viol = "/".join(str(r[k]) for k in ("bound_violations", "rate_violations", "clutch_against_slip",
                                            "envelope_violations"))
        assert viol in tokens and str(r["stalls"]) in tokens


@pytest.fixture(scope="module")
def doc(bench_v1_nominal_realistic):
    d = json.loads(json.dumps(bench_v1_nominal_realistic.to_dict()))
    # wide values as a long run gives them: four-digit friction work, a tiny median, a long entry name
    d["leaderboard"][0]["wsl_worst_J"] = 1185.5648687861858
    d["leaderboard"][0]["bound_violations"] = 30070
    d["leaderboard"][0]["envelope_violations"] = 30070
    d["leaderboard"][1]["wsl_median_J"] = 1.2080000001e-07
    d["leaderboard"][1]["name"] = "paper-mpc-tuned-for-the-compact-car"
    return d


@pytest.mark.parametrize("width", WIDTHS)
def test_leaderboard_keeps_every_number_and_name_whole(doc, width):
    _assert_leaderboard_whole(doc, _render(doc, width), width)


@pytest.mark.parametrize("width", WIDTHS)
def test_bench_command_at_the_terminal_width_keeps_every_number(width):
    args = ["bench", "--suite", "v1", "--tuned", str(DEFAULTS), "--cases", "nominal,grade", "--only",
            "baseline,paper-mpc,mrc"]
    js = runner.invoke(app, [*args, "--format", "json"])
    assert js.exit_code == 0, js.output
    r = runner.invoke(app, args, env={"COLUMNS": str(width)})
    assert r.exit_code == 0, r.output
    table = "Leaderboard," + r.output.split("Leaderboard,", 1)[1]  # after the progress lines on stderr
    _assert_leaderboard_whole(json.loads(js.output), table, width)


def test_fitted_tables_split_columns_and_repeat_the_key():
    cols = [Col("name", numeric=False), *(Col(f"value {i}") for i in range(12))]
    rows = [["a-rather-long-name", *(f"{1000 * i + 0.123456:.6f}" for i in range(12))], ["b", *["1"] * 12]]
    tables = fitted_tables("t", cols, rows, 80)
    assert len(tables) > 1
    con = Console(width=80, file=io.StringIO(), record=True, color_system=None)
    for t in tables:
        con.print(t)
    text = con.export_text()
    assert text.count("a-rather-long-name") == len(tables) and "…" not in text
    for cell in rows[0][1:]:
        assert cell in _tokens(text)


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    from modeshift.sweep import parse_spec, run_sweep

    spec = parse_spec({"scenario": "paper-2014", "controller": "paper-mpc",
                       "grid": {"controller.r_w2": [1.0, 10.0], "supervisor.epsilon_rad_s": [5.0, 25.0]}})
    out = tmp_path_factory.mktemp("sweep") / "runs"
    run_sweep(spec, out)
    return out


@pytest.mark.parametrize("width", WIDTHS)
def test_sweep_report_keeps_names_and_quantiles_whole(sweep_dir, width, tmp_path):
    from modeshift.report.sweep import QUANTILES, UNITS, sweep_report

    con = Console(width=width, file=io.StringIO(), record=True, color_system=None)
    rep = sweep_report(sweep_dir, console=con, png_dir=tmp_path)
    text = con.export_text()
    assert "…" not in text
    table = text.split("worst ")[0]
    assert max(len(line) for line in table.splitlines()) <= width
    tokens = _tokens(table)
    assert rep["quantiles"]
    for q in rep["quantiles"]:
        assert q["metric"] in tokens and UNITS[q["metric"]] in tokens
        for p in QUANTILES:
            v = q[f"q{round(100 * p):02d}"]
            assert f"{v:.4g}" in tokens, (q["metric"], p, v)


def test_sweep_report_command_honours_columns(sweep_dir, tmp_path):
    r = runner.invoke(app, ["sweep-report", str(sweep_dir), "--png-dir", str(tmp_path)], env={"COLUMNS": "80"})
    assert r.exit_code == 0, r.output
    table = r.output.split("worst ")[0]
    assert "…" not in table and max(len(line) for line in table.splitlines()) <= 80
    assert "clutch_friction_work_J" in _tokens(table)


def test_a_long_text_cell_wraps_instead_of_being_cut():
    reason = "no_lockup 12, failed: the QP solver found no feasible point on the last sample 3"
    cols = [Col("entry", numeric=False), Col("not ok", numeric=False), Col("jerk")]
    con = Console(width=80, file=io.StringIO(), record=True, color_system=None)
    for t in fitted_tables("t", cols, [["smc", reason, "1.25"]], 80):
        con.print(t)
    text = con.export_text()
    assert "…" not in text and max(len(line) for line in text.splitlines()) <= 80
    words = [w for w in re.split(r"[\s│┃]+", text) if w]
    for w in reason.split():
        assert w in words, w
    assert "1.25" in words


@pytest.mark.parametrize("width", WIDTHS)
def test_gains_keep_every_number_whole(width):
    from modeshift.cli.gains import render_gains

    js = runner.invoke(app, ["gains", "--format", "json"])
    g = json.loads(js.stdout)
    con = Console(width=width, file=io.StringIO(), record=True, color_system=None)
    render_gains(g, con)
    tables = con.export_text().split("x(k) = ")[0]
    assert "…" not in tables and max(len(line) for line in tables.splitlines()) <= width
    tokens = _tokens(tables)
    for name in ("Kx", "Kr"):
        for row in g[name]:
            for x in row:
                assert f"{x:.6e}" in tokens, (name, x)
