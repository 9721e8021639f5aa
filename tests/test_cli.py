"""Command-line contracts: run, gains, compare; bad input -> exit code 2 and one line on stderr."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import modeshift
from modeshift.cli import app
from modeshift.metrics import EXTENDED_KEYS, METRIC_KEYS
from modeshift.paper import TABLE1

TRAJECTORY_COLUMNS = (
    "t_s, mode, omega_m_rad_s, omega_e_rad_s, omega_ref_rad_s, T_dem_Nm, T_m_Nm, T_c_Nm, T_e_Nm, "
    "v_m_s, a_m_s2, jerk_m_s3, T_c_cmd_Nm, clutch_phase, t_lock_in_sample_s"
).split(", ")  # the documented trajectory columns, in order

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, list(args), catch_exceptions=False)


def test_run_prints_metrics_table():
    r = invoke("run", "--controller", "paper-mpc")
    assert r.exit_code == 0, r.output
    for k in METRIC_KEYS:
        assert k in r.stdout


@pytest.mark.parametrize("controller", ["baseline", "paper-mpc"])
def test_run_json_has_exactly_the_metric_keys(nominal, controller):
    r = invoke("run", "--controller", controller, "--format", "json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    assert list(data) == ["status", *METRIC_KEYS, *EXTENDED_KEYS]
    assert set(METRIC_KEYS) == {
        "transition_duration_s", "slip_start_s", "lock_time_s", "slip_duration_s", "max_abs_jerk_m_s3",
        "max_abs_jerk_horizon_m_s3", "accel_min_m_s2", "accel_max_m_s2", "clutch_friction_work_J",
    }
    api = nominal[controller].metrics.to_dict()
    for k in METRIC_KEYS:
        assert data[k] == pytest.approx(api[k], rel=1e-12)


def _first_accel(out: Path, *sets: str) -> float:
    r = invoke("run", "--out", str(out), *(x for s in sets for x in ("--set", s)))
    assert r.exit_code == 0, r.output
    with open(out / "trajectory.csv", newline="") as fh:
        row = next(csv.DictReader(fh))
    assert float(row["t_s"]) == 0.0 and int(row["mode"]) in (1, 2)  # the clutch is open: motor side alone
    return float(row["a_m_s2"])


def test_run_set_changes_the_result(tmp_path):
    """Each --set takes effect, both together as a scenario file with the same values, by the size physics says."""
    a = json.loads(invoke("run", "--format", "json").stdout)
    sets = ("controller.r_w2=10", "road.f_r=0.04")
    b = json.loads(invoke("run", "--format", "json", *(x for s in sets for x in ("--set", s))).stdout)
    f = tmp_path / "changed.toml"
    f.write_text('extends = "paper-2014"\n[controller]\nr_w2 = 10.0\n[road]\nf_r = 0.04\n', encoding="utf-8")
    via_file = json.loads(invoke("run", "--scenario", str(f), "--format", "json").stdout)
    assert b == via_file  # the same two values read from a file: the same run, every metric
    assert a["clutch_friction_work_J"] != b["clutch_friction_work_J"]
    only_rw2 = json.loads(invoke("run", "--format", "json", "--set", sets[0]).stdout)
    assert only_rw2["clutch_friction_work_J"] != a["clutch_friction_work_J"]
    # road.f_r: with the clutch open at t = 0 the motor side alone carries the car, so its acceleration drops by
    # the extra rolling resistance reflected to the motor: df_r m g cos(alpha) (R/i)^2 / J'_m (eq. (1)-(4))
    sc = modeshift.load_scenario("paper-2014").to_flat()
    m, g, R, i = sc["vehicle.mass_kg"], sc["road.g_m_s2"], sc["vehicle.wheel_radius_m"], sc["driveline.gear_ratio"]
    J = sc["driveline.J_m_kg_m2"] + sc["driveline.J_c_kg_m2"] + sc["driveline.J_gb_kg_m2"] + m * (R / i) ** 2
    expected = -(0.04 - sc["road.f_r"]) * m * g * math.cos(math.radians(sc["road.grade_deg"])) * (R / i) ** 2 / J
    da = _first_accel(tmp_path / "fr", sets[1]) - _first_accel(tmp_path / "base")
    assert da == pytest.approx(expected, rel=1e-4)  # the CSV keeps 10 digits
    assert expected < -0.1  # a change a reader sees: about -0.19 m/s^2


def test_run_out_writes_trajectory_and_metrics(tmp_path, nominal):
    out = tmp_path / "run1"
    r = invoke("run", "--controller", "baseline", "--out", str(out))
    assert r.exit_code == 0, r.output
    with open(out / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == TRAJECTORY_COLUMNS
    data = np.array([[float(x) if x != "" else np.nan for x in row] for row in rows[1:]])  # NaN is written empty
    traj = nominal["baseline"].trajectory
    assert data.shape == (len(traj), len(TRAJECTORY_COLUMNS))
    np.testing.assert_allclose(data[:, 0], traj["t_s"], rtol=1e-9)
    np.testing.assert_allclose(data[:, 2], traj["omega_m_rad_s"], rtol=1e-9)
    np.testing.assert_allclose(data[:, TRAJECTORY_COLUMNS.index("T_c_Nm")], traj["T_c_Nm"], rtol=1e-9, atol=1e-9)
    jerk = data[:, TRAJECTORY_COLUMNS.index("jerk_m_s3")]
    np.testing.assert_array_equal(np.isnan(jerk), np.isnan(traj["jerk_m_s3"].to_numpy()))
    metrics = json.loads((out / "metrics.json").read_text())
    assert list(metrics)[: 1 + len(METRIC_KEYS)] == ["status", *METRIC_KEYS]
    assert metrics["status"] == "ok"
    assert {k: metrics[k] for k in METRIC_KEYS} == nominal["baseline"].metrics.to_dict()


def test_gains_json():
    r = invoke("gains", "--format", "json")
    assert r.exit_code == 0, r.output
    g = json.loads(r.stdout)
    assert set(g) == {"Kx", "Kr", "A", "B", "F", "Phi", "rows", "columns", "units"}
    assert np.array(g["Kx"]).shape == (3, 4)
    assert np.array(g["Kr"]).shape == (3, 2)
    assert np.array(g["A"]).shape == (4, 4)
    assert np.array(g["B"]).shape == (4, 3)
    assert np.array(g["F"]).shape == (6, 4)
    assert np.array(g["Phi"]).shape == (6, 3)
    g2 = json.loads(invoke("gains", "-f", "json", "--set", "controller.N_p=5", "--set", "controller.N_c=2").stdout)
    assert np.array(g2["F"]).shape == (10, 4) and np.array(g2["Phi"]).shape == (10, 6)
    assert np.array(g2["Kx"]).shape == (3, 4)


def test_gains_table():
    r = invoke("gains")
    assert r.exit_code == 0
    assert "Kx" in r.stdout and "Kr" in r.stdout


def test_compare_shows_table1():
    r = invoke("compare", "--format", "json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    got = {(row["controller"], row["metric"]): row for row in rows}
    for controller, vals in TABLE1.items():
        for k, v in vals.items():
            row = got[(controller, k)]
            assert row["paper"] == v
            assert row["ours"] is not None
            assert row["deviation"] == pytest.approx(row["ours"] - v)
    t = runner.invoke(app, ["compare"], terminal_width=200)
    assert t.exit_code == 0
    for v in ("0.910", "0.320", "56.000", "397.960", "7.470", "1.600", "-0.460"):
        assert v in t.stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "--set", "vehicle.mass_kg=-1"], "vehicle.mass_kg"),
        (["run", "--set", "supervisor.epsilon_rad_s=0"], "supervisor.epsilon_rad_s"),
        (["run", "--set", "sim.sample_time_s=0"], "sim.sample_time_s"),
        (["run", "--set", "road.f_r=nan"], "road.f_r"),
        (["run", "--set", "vehicle.mass_kg=abc"], "vehicle.mass_kg"),
        (["run", "--set", "vehicle.colour=1"], "vehicle.colour"),
        (["run", "--set", "vehicle.mass_kg"], "vehicle.mass_kg"),
        (["run", "--controller", "pid"], "--controller"),
        (["run", "--format", "xml"], "--format"),
        (["gains", "--format", "yaml"], "--format"),
        (["compare", "--format", "csv"], "--format"),
        (["gains", "--set", "controller.N_c=5"], "controller.N_c"),
        (["run", "--scenario", "does-not-exist.toml"], "does-not-exist.toml"),
    ],
)
def test_bad_input_exit_code_2_one_line(args, needle):
    r = runner.invoke(app, args)
    assert r.exit_code == 2, (r.stdout, r.stderr)
    err = r.stderr.strip()
    assert "\n" not in err, err
    assert needle in err
    assert "Traceback" not in r.stdout + r.stderr
    assert r.stdout == ""


def test_bad_input_through_the_console_script():
    """The installed entry point, in a fresh process: no traceback, exit 2."""
    p = subprocess.run([sys.executable, "-m", "modeshift.cli", "run", "--set", "vehicle.mass_kg=-5"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "vehicle.mass_kg" in lines[0]


def test_quickstart_example_runs():
    """docs/quickstart.py, the newcomer's first script, keeps working."""
    script = Path(__file__).resolve().parents[1] / "docs" / "quickstart.py"
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    needles = ("paper-mpc", "baseline", "lock_time_s", "clutch_friction_work_J", "Kx =", "Kr =",
               "rejected: vehicle.mass_kg")
    for needle in needles:
        assert needle in p.stdout, needle


def test_benchmark_script_runs():
    """benchmarks/bench_core.py keeps working (its figures are not asserted: no timed tests)."""
    script = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_core.py"
    p = subprocess.run([sys.executable, str(script), "--only", "one", "--repeats", "1", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert set(out["now"]) == {"one_ms", "simulate_ms"} and out["before"] == {}
    assert all(v > 0 for v in out["now"].values())


@pytest.mark.parametrize("command", [["run"], ["codegen"]])
def test_unwritable_output_path_is_one_line_and_exit_2(tmp_path, command):
    blocker = tmp_path / "afile"
    blocker.write_text("not a folder")
    res = CliRunner().invoke(app, [*command, "--out", str(blocker)])
    assert res.exit_code == 2
    assert "Traceback" not in res.output
    assert str(blocker) in res.output


def test_gains_json_names_rows_columns_and_units():
    g = json.loads(invoke("gains", "-f", "json", "--set", "controller.N_p=5", "--set", "controller.N_c=2").stdout)
    for name in ("Kx", "Kr", "A", "B", "F", "Phi"):
        m = np.array(g[name])
        assert len(g["rows"][name]) == m.shape[0] and len(g["columns"][name]) == m.shape[1], name
        assert g["units"][name]
    assert g["rows"]["Kx"] == ["dT_m_Nm", "dT_c_Nm", "dT_e_Nm"]
    assert g["columns"]["Kx"] == ["domega_m_rad_s", "domega_e_rad_s", "omega_m_rad_s", "omega_e_rad_s"]
    assert g["columns"]["Kr"] == ["omega_m_ref_rad_s", "omega_e_ref_rad_s"]  # the set-points of eq. (27)-(30)
    for name in ("Kx", "Kr"):
        assert len(set(g["columns"][name])) == len(g["columns"][name]), name
    assert g["units"]["Kx"] == g["units"]["Kr"] == "N m/(rad/s)"
    assert g["rows"]["F"][-1] == "omega_e_rad_s(k+5)" and g["columns"]["Phi"][-1] == "dT_e_Nm(k+1)"


def test_gains_table_labels_rows_columns_law_and_units():
    r = runner.invoke(app, ["gains"], terminal_width=200)
    assert r.exit_code == 0
    out = r.stdout
    assert "Δu(k) = −Kx x(k) + Kr r(k)" in out and "N m per rad/s" in out
    for label in ("ΔT_m [N m]", "ΔT_c [N m]", "ΔT_e [N m]", "Δω_m [rad/s]", "Δω_e [rad/s]", "ω_m [rad/s]",
                  "ω_e [rad/s]", "set-point of ω_m [rad/s]", "set-point of ω_e [rad/s]"):
        assert label in out, label


def test_compare_explains_the_baselines_maximum_acceleration_under_the_table():
    r = runner.invoke(app, ["compare"], terminal_width=200)
    assert r.exit_code == 0
    lines = r.stdout.splitlines()
    row = next(line for line in lines if "baseline" in line and "accel_max_m_s2" in line)
    assert row.rstrip(" │").endswith("*")
    end = max(i for i, line in enumerate(lines) if line.startswith("└"))
    note = " ".join(lines[end + 1 :])
    assert note.startswith("* baseline accel_max_m_s2") and "same acceleration at t = 0" in note
    assert "docs/reproduction.md" in note and (Path(__file__).resolve().parents[1] / "docs/reproduction.md").is_file()


def _all_help_texts():
    import typer

    group = typer.main.get_command(app)
    texts = {"modeshift": runner.invoke(app, ["--help"], terminal_width=200).stdout}
    for name in group.commands:
        texts[name] = runner.invoke(app, [name, "--help"], terminal_width=200).stdout
    return texts


def test_help_texts_speak_of_the_vehicle_not_of_how_modeshift_was_made():
    texts = _all_help_texts()
    assert len(texts) >= 9
    for name, text in texts.items():
        assert "Usage" in text, name
        low = text.lower()
        for word in ("issue", "foundation", "withheld", "our copy", "review", "ticket", "helper"):
            assert word not in low, (name, word)
        assert "2014" not in text.replace("paper-2014", ""), name


def test_run_reports_an_incomplete_transition_and_exits_3(tmp_path):
    """The paper MPC under the real actuators' limits never locks up: status in table, JSON, metrics.json."""
    r = invoke("run", "--set", "actuators.limits=true", "--out", str(tmp_path))
    assert r.exit_code == 3
    assert "no_lockup" in r.stdout and "did not lock up" in r.stdout
    assert json.loads((tmp_path / "metrics.json").read_text())["status"] == "no_lockup"
    r = invoke("run", "--set", "actuators.limits=true", "--format", "json", "--allow-incomplete")
    assert r.exit_code == 0 and json.loads(r.stdout)["status"] == "no_lockup"
