"""Calibration recovers known values from synthetic targets; bad input exits 2."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from modeshift import load_scenario, simulate
from modeshift.calibrate import FreeParameter, Target, calibrate, load_targets, parse_free
from modeshift.cli import app
from modeshift.metrics import METRIC_KEYS
from modeshift.paper import TABLE1
from modeshift.scenario import ScenarioError

TRUE = {"driver.T_dem0_Nm": 56.0, "baseline.T_e0_Nm": 24.0}
MPC_KEYS = ("lock_time_s", "accel_min_m_s2", "accel_max_m_s2", "clutch_friction_work_J")
BASE_KEYS = ("transition_duration_s", "accel_min_m_s2", "clutch_friction_work_J")


def _synthetic_targets() -> list[Target]:
    truth = load_scenario("paper-2014", TRUE)
    m = simulate(truth, "paper-mpc").metrics.to_dict()
    b = simulate(truth, "baseline").metrics.to_dict()
    return [Target("paper-mpc", k, m[k], abs(m[k])) for k in MPC_KEYS] + [
        Target("baseline", k, b[k], abs(b[k])) for k in BASE_KEYS
    ]


def test_calibrate_recovers_known_values_from_a_perturbed_start() -> None:
    base = load_scenario("paper-2014")  # start: T_dem0 = 50, T_e0 = 20, both off the truth
    free = [FreeParameter("driver.T_dem0_Nm", 30.0, 70.0), FreeParameter("baseline.T_e0_Nm", 5.0, 40.0)]
    res = calibrate(base, free, _synthetic_targets())
    assert res.x_start.tolist() == [50.0, 20.0]
    assert res.cost_start > 1e-2
    assert res.x_fit[0] == pytest.approx(TRUE["driver.T_dem0_Nm"], rel=5e-3)
    assert res.x_fit[1] == pytest.approx(TRUE["baseline.T_e0_Nm"], rel=5e-3)
    assert res.cost_fit < 1e-4 * res.cost_start


def test_cli_fits_a_targets_file_and_writes_the_scenario(tmp_path: Path) -> None:
    truth = load_scenario("paper-2014", {"supervisor.mode2_T_e0_Nm": 26.0})
    m = simulate(truth, "paper-mpc").metrics.to_dict()
    tf = tmp_path / "measured.toml"
    tf.write_text(
        "[paper-mpc]\n"
        + "".join(f"{k} = {m[k]!r}\n" for k in ("lock_time_s", "clutch_friction_work_J"))
        + "[scale]\nlock_time_s = 0.05\n"
    )
    out = tmp_path / "fitted.toml"
    r = CliRunner().invoke(
        app, ["calibrate", "--targets", str(tf), "--free", "supervisor.mode2_T_e0_Nm=10:40", "--write", str(out)]
    )
    assert r.exit_code == 0, r.output
    sc = load_scenario(out)
    assert sc.supervisor.mode2_T_e0_Nm == pytest.approx(26.0, rel=5e-3)
    prov = sc.provenance["supervisor.mode2_T_e0_Nm"]
    assert (
        prov.startswith("fitted: to ")
        and "`modeshift calibrate" in prov
        and "--free supervisor.mode2_T_e0_Nm=10:40" in prov
    )
    assert sc.name == "fitted"


def test_table1_targets_leave_out_the_duplicate_lock_time() -> None:
    tg = load_targets("table1")
    assert {(t.controller, t.metric) for t in tg} == {
        (c, k) for c, ref in TABLE1.items() for k in ref if k != "lock_time_s"
    }
    assert all(t.scale > 0 for t in tg)
    assert len(load_targets("table1", ["baseline"], ["baseline.accel_max_m_s2"])) == 6


@pytest.mark.parametrize(
    "item",
    [
        "driver.T_dem9=1:2",
        "driver.T_dem0_Nm=5",
        "driver.T_dem0_Nm=9:3",
        "controller.N_p=1:5",
        "road.f_r=-1:0.5",
        "driver.T_dem0_Nm=a:b",
        "controller.ref_init=0:1",
    ],
)
def test_bad_free_is_one_line_and_exit_2(item: str) -> None:
    with pytest.raises(ScenarioError):
        parse_free([item])
    r = CliRunner().invoke(app, ["calibrate", "--free", item])
    assert r.exit_code == 2
    assert len(r.output.strip().splitlines()) == 1 and r.output.startswith("error: --free")


def test_bad_targets_exit_2(tmp_path: Path) -> None:
    tf = tmp_path / "t.toml"
    tf.write_text("[paper-mpc]\nlock_tim = 0.9\n")
    r = CliRunner().invoke(app, ["calibrate", "--targets", str(tf), "--free", "driver.T_dem0_Nm=30:70"])
    assert r.exit_code == 2 and "lock_tim" in r.output


@pytest.mark.parametrize(("text", "where"), [
    ("[paper-mpc]\nlock_s = 1.0\n", f"paper-mpc.lock_s: unknown metric; allowed: {', '.join(METRIC_KEYS)}"),
    ("[scale]\nlock_s = 1.0\n[paper-mpc]\nlock_time_s = 1.0\n",
     f"scale.lock_s: unknown metric; allowed: {', '.join(METRIC_KEYS)}"),
    ("paper-mpc = 3\n", "paper-mpc: must be a table of metric = value"),
])
def test_a_targets_table_names_the_metric_it_does_not_know(tmp_path: Path, text: str, where: str) -> None:
    p = tmp_path / "t.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError) as ei:
        load_targets(p)
    assert str(ei.value) == f"--targets {p}: {where}"
