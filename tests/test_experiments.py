"""Experiments as data: the shipped studies, a user's own file, bad files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from modeshift.cli import app
from modeshift.experiments import PAPER_EXPERIMENTS, list_experiments, load_experiment, run_experiment
from modeshift.metrics import METRIC_KEYS
from modeshift.paper import TABLE1
from modeshift.scenario import ScenarioError

VARIED = {
    "sensitivity_rw2": ("controller.r_w2", [1.0, 4.0, 10.0]),
    "adaptiveness_fr": ("road.f_r", [0.01, 0.02, 0.04]),
    "adaptiveness_driver": ("driver.demand_rate_Nm_s", [30.0, 50.0, 70.0]),
}


def test_shipped_experiments_are_the_papers_studies() -> None:
    assert list_experiments()[: len(PAPER_EXPERIMENTS)] == list(PAPER_EXPERIMENTS)


@pytest.mark.parametrize("name", sorted(VARIED))
def test_sweeps_have_one_row_per_value_with_every_metric(name: str) -> None:
    key, values = VARIED[name]
    res = run_experiment(load_experiment(name))
    assert [r[key] for r in res.rows] == values
    for r in res.rows:
        assert set(METRIC_KEYS) <= set(r)
        assert r["status"] == "ok"
    # each variant really ran with its own value: the batch column holds it
    br = res.runs["paper-mpc"]
    assert br.size == len(values)
    assert len({round(r["clutch_friction_work_J"], 9) for r in res.rows}) == len(values)


def test_epsilon_sweep_brackets_nominal_and_moves_the_slip_start() -> None:
    exp = load_experiment("sensitivity_epsilon")
    eps = exp.vary["supervisor.epsilon_rad_s"]
    assert len(eps) >= 5 and min(eps) < exp.scenario.supervisor.epsilon_rad_s < max(eps)
    res = run_experiment(exp)
    starts = [r["slip_start_s"] for r in res.rows]
    # a larger trigger enters mode 3 earlier (the speed gap closes over time)
    assert starts == sorted(starts, reverse=True) and starts[0] > starts[-1]


def test_table1_rows_hold_the_paper_beside_ours() -> None:
    res = run_experiment(load_experiment("table1"))
    by = {r["controller"]: r for r in res.rows}
    assert set(by) == {"paper-mpc", "baseline"}
    for c, ref in TABLE1.items():
        for k, v in ref.items():
            assert by[c][f"paper_{k}"] == v
            assert by[c][k] is not None
    # a same-scenario baseline and MPC share the demand, hence the first acceleration sample
    a_m = res.runs["paper-mpc"].a_m_s2[0, 0]
    a_b = res.runs["baseline"].a_m_s2[0, 0]
    assert a_m == pytest.approx(a_b, rel=1e-12)


def _write(tmp_path: Path, text: str, name: str = "mine.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_user_experiment_file_runs_through_the_same_runner(tmp_path: Path) -> None:
    sc = _write(tmp_path, 'extends = "paper-2014"\n[vehicle]\nmass_kg = 1800.0\n', "car.toml")
    exp_file = _write(
        tmp_path,
        f"""
name = "grade_sweep"
scenario = "{sc.name}"
controllers = ["paper-mpc", "baseline"]
[set]
"road.f_r" = 0.015
[vary]
"road.grade_deg" = [0.0, 2.0]
[paper.paper-mpc]
lock_time_s = [0.9, 0.95]
""",
    )
    exp = load_experiment(exp_file)
    assert exp.scenario.vehicle.mass_kg == 1800.0 and exp.scenario.road.f_r == 0.015
    res = run_experiment(exp)
    assert len(res.rows) == 4
    assert [r["road.grade_deg"] for r in res.rows] == [0.0, 2.0, 0.0, 2.0]
    assert [r.get("paper_lock_time_s") for r in res.rows] == [0.9, 0.95, None, None]
    # uphill: less acceleration for the same demand
    mpc = [r for r in res.rows if r["controller"] == "paper-mpc"]
    assert mpc[1]["accel_min_m_s2"] < mpc[0]["accel_min_m_s2"]


def test_reproduce_runs_a_user_experiment(tmp_path: Path) -> None:
    exp_file = _write(tmp_path, '[vary]\n"vehicle.mass_kg" = [2000.0, 2600.0]\n', "mass.toml")
    out = tmp_path / "rep"
    r = CliRunner().invoke(app, ["reproduce", "--out", str(out), "--experiment", str(exp_file), "--format", "json"])
    assert r.exit_code == 0, r.output
    data = json.loads((out / "results.json").read_text())
    assert list(data) == ["mass"]
    assert [row["vehicle.mass_kg"] for row in data["mass"]] == [2000.0, 2600.0]
    assert (out / "mass.csv").is_file() and (out / "figures" / "fig01_jerk.png").is_file()


BAD = [
    ('[vary]\n"controller.r_w9" = [1.0]\n', "vary: unknown value"),
    ('[vary]\n"controller.r_w2" = [1.0, -4.0]\n', "controller.r_w2"),
    ('[vary]\n"controller.r_w2" = [1.0, 2.0]\n"road.f_r" = [0.01]\n', "has 1 values"),
    ('[vary]\n"controller.N_p" = [3, 5]\n', "structural"),
    ('controllers = ["nope"]\n', "controllers: got 'nope'"),
    ('colour = "red"\n', "unknown key 'colour'"),
    ('[[figure]]\nkind = "pie"\n', "figure[0].kind"),
    ('[vary]\n"road.f_r" = "a lot"\n', "non-empty list of numbers"),
    ('scenario = "no-such-scenario"\n', "no-such-scenario"),
    ("name = [\n", "not valid TOML"),
    ('[paper]\npaper-mpc = 3\n', "paper.paper-mpc: must be a table of metric = value"),
    ('[paper.paper-mpc]\nlock_s = 1.0\n', "paper.paper-mpc.lock_s: unknown metric; allowed: " + ", ".join(METRIC_KEYS)),
]


@pytest.mark.parametrize(("text", "needle"), BAD)
def test_bad_experiment_file_is_one_line_error_and_exit_2(tmp_path: Path, text: str, needle: str) -> None:
    p = _write(tmp_path, text, "bad.toml")
    with pytest.raises(ScenarioError, match=None) as ei:
        load_experiment(p)
    msg = str(ei.value)
    assert needle in msg and "\n" not in msg and "bad.toml" in msg
    r = CliRunner().invoke(app, ["reproduce", "--out", str(tmp_path / "o"), "--experiment", str(p)])
    assert r.exit_code == 2
    assert len(r.output.strip().splitlines()) == 1 and r.output.startswith("error:")
