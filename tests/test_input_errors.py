"""Bad input is one line on stderr and exit code 2, for each class of input that once gave a traceback or was
silently changed: encodings, huge numbers, names, paths and extends chains, run length, capped values, degenerate
physics, and the command line's discoverability (--version, --help)."""

from __future__ import annotations

import dataclasses
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import modeshift
from modeshift.cli import app
from modeshift.control import STRATEGIES
from modeshift.experiments import list_experiments, load_experiment
from modeshift.scenario import ScenarioBatch, ScenarioError, field_specs, list_scenarios, load_scenario, parse_set
from modeshift.scenario.fields import MAX_SAMPLES

ROOT = Path(__file__).resolve().parents[1]
HUGE = "1" + "0" * 400  # above 1.8e308: float() overflows


def cli(*args: str):
    return CliRunner().invoke(app, list(args))


def assert_one_line_exit_2(res, *needles: str) -> str:
    """Exit 2, nothing on stdout, one line on stderr that contains every needle; no traceback."""
    assert res.exit_code == 2, (res.exit_code, res.stdout, res.stderr, res.exception)
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("error: "), err
    assert "Traceback" not in res.stdout + res.stderr
    assert res.stdout == ""
    for n in needles:
        assert n in err, (n, err)
    return err


def one_line(exc_info, *needles: str) -> str:
    msg = str(exc_info.value)
    assert "\n" not in msg, msg
    for n in needles:
        assert n in msg, (n, msg)
    return msg


def write(p: Path, text: str | bytes) -> Path:
    p.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8")
    return p


# ----------------------------------------------------------------------------- encodings and numbers


def test_scenario_file_that_is_not_utf8(tmp_path):
    p = write(tmp_path / "latin1.toml", 'extends = "paper-2014"\nname = "caf\xe9"\n'.encode("latin-1"))
    err = assert_one_line_exit_2(cli("run", "--scenario", str(p)), "latin1.toml", "not UTF-8", "line 2")
    assert "0xe9" in err


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    p = write(tmp_path / "bom.toml", b"\xef\xbb\xbf" + b'extends = "paper-2014"\n[road]\nf_r = 0.03\n')
    assert load_scenario(p).road.f_r == 0.03


def test_experiment_file_that_is_not_utf8(tmp_path):
    p = write(tmp_path / "e.toml", b'name = "e"\ntitle = "\xff"\n')
    with pytest.raises(ScenarioError) as exc:
        load_experiment(p)
    one_line(exc, "e.toml", "not UTF-8")


def test_non_utf8_input_read_elsewhere_is_one_line_at_the_command_line(tmp_path):
    """A reader outside the scenario layer (the sweep file) that meets bad bytes still ends in one line, exit 2."""
    p = write(tmp_path / "s.toml", b'scenario = "paper-2014"\n# \xff\n[grid]\n"road.f_r" = [0.01]\n')
    res = CliRunner().invoke(app, ["sweep", str(p), "--out", str(tmp_path / "o"), "--no-progress"])
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "utf-8" in res.stderr.lower() and "Traceback" not in res.stderr


def test_huge_integer_in_set_and_in_file(tmp_path):
    err = assert_one_line_exit_2(cli("run", "--set", f"vehicle.mass_kg={HUGE}"), "vehicle.mass_kg", "401 digits")
    assert len(err) < 300  # the 401 digits are not echoed
    p = write(tmp_path / "huge.toml", f'extends = "paper-2014"\n[vehicle]\nmass_kg = {HUGE}\n')
    assert_one_line_exit_2(cli("run", "--scenario", str(p)), "vehicle.mass_kg")
    with pytest.raises(ScenarioError):
        load_scenario("paper-2014", {"controller.N_p": 10**400})  # an integer field too


def test_huge_integer_in_experiment_file(tmp_path):
    p = write(tmp_path / "e.toml", f'name = "e"\n[vary]\n"road.f_r" = [{HUGE}]\n')
    with pytest.raises(ScenarioError) as exc:
        load_experiment(p)
    one_line(exc, "vary.road.f_r")


def test_set_value_with_a_line_break_is_not_read_as_more_toml():
    out = parse_set(["vehicle.mass_kg=1500\nroad.f_r = 0.9"])
    assert isinstance(out["vehicle.mass_kg"], str)  # a bare string, which the numeric field refuses
    with pytest.raises(ScenarioError):
        load_scenario("paper-2014", out)


# ----------------------------------------------------------------------------- names


@pytest.mark.parametrize("bad", ["5", "true", '"a/b"', '"../up"', '""', '" lead"', '"trail "', '"x*/y"',
                                 '"caf\\u00e9"', '"tab\\there"', '"' + "n" * 65 + '"', "[1]"])
def test_scenario_name_must_be_a_name(tmp_path, bad):
    p = write(tmp_path / "n.toml", f'extends = "paper-2014"\nname = {bad}\n')
    err = assert_one_line_exit_2(cli("run", "--scenario", str(p)), "name", "n.toml")
    assert "64" in err and "letters" in err


@pytest.mark.parametrize("good", ["compact-car", "Car 2.0_v1", "x" * 64])
def test_scenario_name_accepts_names(tmp_path, good):
    p = write(tmp_path / "n.toml", f'extends = "paper-2014"\nname = "{good}"\n')
    assert load_scenario(p).name == good


def test_default_name_from_an_odd_file_name_is_a_valid_name(tmp_path):
    p = write(tmp_path / "my car (v2)+ü.toml", 'extends = "paper-2014"\n')
    sc = load_scenario(p)
    assert sc.name == "my car _v2___"
    assert load_scenario(write(tmp_path / "again.toml", sc.to_toml())).name == sc.name


def test_experiment_name_length(tmp_path):
    p = write(tmp_path / "e.toml", f'name = "{"e" * 65}"\n')
    with pytest.raises(ScenarioError) as exc:
        load_experiment(p)
    one_line(exc, "name", "64")


# ----------------------------------------------------------------------------- names are names, paths are paths


def test_a_name_with_a_folder_is_a_path_not_a_shipped_file(tmp_path, monkeypatch):
    """``../experiments/table1`` exists next to the shipped scenarios, but is not reached through the package."""
    pkg = resources.files("modeshift")
    assert (pkg / "experiments" / "table1.toml").is_file()
    monkeypatch.chdir(tmp_path)
    err = assert_one_line_exit_2(cli("run", "--scenario", "../experiments/table1"), "not found", "paper-2014")
    assert "title" not in err  # the experiment file was not read as a scenario


@pytest.mark.parametrize("bad", ["..", ".", "no-such-car", "paper-2014/../realistic", "sub\\x"])
def test_neither_a_file_nor_a_shipped_name(tmp_path, monkeypatch, bad):
    monkeypatch.chdir(tmp_path)
    err = assert_one_line_exit_2(cli("run", "--scenario", bad), "scenario")
    for name in list_scenarios():
        assert name in err


def test_paths_and_plain_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write(tmp_path / "mycar", 'extends = "paper-2014"\n[vehicle]\nmass_kg = 1800.0\n')  # no extension
    assert load_scenario("mycar").vehicle.mass_kg == 1800.0
    write(tmp_path / "realistic", 'extends = "paper-2014"\n')  # a shipped name wins over a file of that name
    assert load_scenario("realistic").actuators.limits is True
    assert load_scenario("./realistic").actuators.limits is False  # ... unless written as a path


def test_extends_is_read_from_the_extending_file_only(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write(tmp_path / "base.toml", 'extends = "paper-2014"\n[vehicle]\nmass_kg = 1111.0\n')
    write(tmp_path / "sub" / "child.toml", 'extends = "base.toml"\n')
    err = assert_one_line_exit_2(cli("run", "--scenario", "sub/child.toml"), "sub/child.toml", "'base.toml'",
                                 "not found")
    assert "folder of sub/child.toml" in err
    write(tmp_path / "sub" / "base.toml", 'extends = "paper-2014"\n[vehicle]\nmass_kg = 2222.0\n')
    assert load_scenario("sub/child.toml").vehicle.mass_kg == 2222.0
    write(tmp_path / "sub" / "up.toml", 'extends = "../base.toml"\n')
    assert load_scenario("sub/up.toml").vehicle.mass_kg == 1111.0
    write(tmp_path / "sub" / "shipped.toml", 'extends = "realistic"\n')
    assert load_scenario("sub/shipped.toml").actuators.limits is True


@pytest.mark.parametrize(
    ("files", "start", "chain"),
    [
        ({"a.toml": "b.toml", "b.toml": "a.toml"}, "a.toml", "a.toml -> b.toml -> a.toml"),
        ({"self.toml": "self.toml"}, "self.toml", "self.toml -> self.toml"),
        ({"a.toml": "sub/b.toml", "sub/b.toml": "../a.toml"}, "a.toml", "a.toml -> sub/b.toml -> sub/../a.toml"),
    ],
)
def test_extends_cycle_is_reported_with_the_chain(tmp_path, monkeypatch, files, start, chain):
    monkeypatch.chdir(tmp_path)
    for name, parent in files.items():
        write(tmp_path / name, f'extends = "{parent}"\n')
    assert_one_line_exit_2(cli("run", "--scenario", start), "extends", "cycle", chain)


def test_long_extends_chain(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for i in range(30):
        write(tmp_path / f"c{i}.toml", f'extends = "c{i + 1}.toml"\n' if i < 29 else 'extends = "paper-2014"\n')
    with pytest.raises(ScenarioError) as exc:
        load_scenario("c0.toml")
    one_line(exc, "extends", "longer than")
    assert load_scenario("c20.toml").name == "c20"  # 9 files and the shipped one


def test_experiment_scenario_is_relative_to_the_experiment_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write(tmp_path / "car.toml", 'extends = "paper-2014"\n[vehicle]\nmass_kg = 1111.0\n')
    write(tmp_path / "exps" / "e.toml", 'name = "e"\nscenario = "car.toml"\n')
    with pytest.raises(ScenarioError) as exc:
        load_experiment("exps/e.toml")
    one_line(exc, "exps/e.toml", "car.toml", "not found")
    write(tmp_path / "exps" / "car.toml", 'extends = "paper-2014"\n[vehicle]\nmass_kg = 2222.0\n')
    assert load_experiment("exps/e.toml").scenario.vehicle.mass_kg == 2222.0
    with pytest.raises(ScenarioError) as exc:
        load_experiment("../experiments/table1x")
    one_line(exc, "experiment", "not found")


@pytest.mark.parametrize("template", ["{value.__class__}", "{value:>999999999}", "{0}", "{value!r}", "{x}"])
def test_experiment_label_template_is_only_value_and_key(tmp_path, template):
    p = write(tmp_path / "e.toml", f'name = "e"\nlabel = "{template}"\n[vary]\n"road.f_r" = [0.01, 0.02]\n')
    with pytest.raises(ScenarioError) as exc:
        load_experiment(p)
    one_line(exc, "label")


# ----------------------------------------------------------------------------- provenance follows the values


def test_provenance_of_a_changed_value_is_not_inherited(tmp_path):
    p = write(tmp_path / "c.toml", 'extends = "paper-2014"\n[vehicle]\nmass_kg = 1500.0\nwheel_radius_m = 0.3\n'
                                   '[provenance]\n"vehicle.wheel_radius_m" = "assumed: measured tyre"\n')
    sc = load_scenario(p)
    assert "vehicle.mass_kg" not in sc.provenance  # paper-2014's "paper: section 4" no longer applies
    assert sc.provenance["vehicle.wheel_radius_m"] == "assumed: measured tyre"
    assert sc.provenance["road.f_r"] == load_scenario("paper-2014").provenance["road.f_r"]


def test_unknown_provenance_key_is_refused(tmp_path):
    p = write(tmp_path / "c.toml", 'extends = "paper-2014"\n[provenance]\n"vehicle.mas_kg" = "assumed: typo"\n')
    assert_one_line_exit_2(cli("run", "--scenario", str(p)), "provenance.vehicle.mas_kg")
    q = write(tmp_path / "d.toml", 'extends = "paper-2014"\n[provenance]\n"vehicle.mass_kg" = 5\n')
    assert_one_line_exit_2(cli("run", "--scenario", str(q)), "provenance.vehicle.mass_kg", "string")


# ----------------------------------------------------------------------------- bounded runs


def test_sample_time_lower_bound():
    assert_one_line_exit_2(cli("run", "--set", "sim.sample_time_s=1e-9"), "sim.sample_time_s", ">= 0.0001")


def test_samples_per_run_are_bounded():
    err = assert_one_line_exit_2(cli("run", "--set", "sim.sample_time_s=0.0001", "--set", "sim.duration_s=3600"),
                                 "sim.duration_s", f"{MAX_SAMPLES:,}")
    assert "36,000,000" in err
    sc = load_scenario("paper-2014", {"sim.sample_time_s": 0.001, "sim.duration_s": MAX_SAMPLES * 0.001})
    assert round(sc.sim.duration_s / sc.sim.sample_time_s) == MAX_SAMPLES  # the limit itself is allowed


# ----------------------------------------------------------------------------- no silent caps


@pytest.mark.parametrize(
    ("sets", "field", "other"),
    [
        (["driver.T_dem0_Nm=500"], "driver.T_dem0_Nm", "driver.T_dem_max_Nm"),
        (["supervisor.lock_tol_rad_s=25"], "supervisor.lock_tol_rad_s", "supervisor.epsilon_rad_s"),
        (["actuators.stall_rpm=900"], "actuators.stall_rpm", "engine.idle_rpm"),
        (["clutch.mu_l=0.2"], "clutch.mu_l", "clutch.mu_s"),
    ],
)
def test_cross_field_rules_are_one_line(sets, field, other):
    args = [a for s in sets for a in ("--set", s)]
    err = assert_one_line_exit_2(cli("run", *args), field, other)
    assert err.index(field) < err.index(other)


def test_cross_field_rules_hold_row_by_row_in_a_batch():
    base = load_scenario("paper-2014")
    batch, errors = ScenarioBatch.broadcast(base, {"driver.T_dem0_Nm": np.array([40.0, 500.0, 80.0])})
    assert errors[0] is None and errors[2] is None
    assert errors[1] is not None and "driver.T_dem_max_Nm" in errors[1] and "\n" not in errors[1]
    assert batch["driver.T_dem0_Nm"][1] == base.driver.T_dem0_Nm  # the invalid row keeps a runnable value


def test_a_start_demand_equal_to_the_cap_is_allowed():
    assert load_scenario("paper-2014", {"driver.T_dem0_Nm": 80.0}).driver.T_dem0_Nm == 80.0


# ----------------------------------------------------------------------------- degenerate physics


@pytest.mark.parametrize(
    ("sets", "field"),
    [
        (["engine.J_e_kg_m2=1e-6"], "engine.J_e_kg_m2"),
        (["controller.r_w1=1e-300", "controller.r_w2=1e-300", "controller.r_w3=1e-300"], "controller.r_w1"),
        (["driveline.gear_ratio=1e-9"], "driveline.gear_ratio"),
        (["vehicle.wheel_radius_m=1e-9"], "vehicle.wheel_radius_m"),
        (["clutch.R_c_m=0"], "clutch.R_c_m"),
        (["controller.observer_r_rad_s=1e-12"], "controller.observer_r_rad_s"),
    ],
)
@pytest.mark.parametrize("command", ["run", "gains", "codegen"])
def test_degenerate_physics_is_refused_at_the_input(tmp_path, sets, field, command):
    args = [a for s in sets for a in ("--set", s)]
    if command == "codegen":
        args += ["--out", str(tmp_path / "c")]
    assert_one_line_exit_2(cli(command, *args), field, "allowed")


def test_every_numeric_field_has_a_bounded_documented_range():
    for key, spec in field_specs().items():
        assert spec.doc.strip(), key
        if spec.numeric:
            assert spec.lo is not None and spec.hi is not None, key
            assert spec.why.strip(), key
            assert spec.check(spec.lo if not spec.lo_open else np.nextafter(spec.lo, np.inf)) is not None


def _flat_toml(data: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in data.items():
        if isinstance(v, dict):
            out.update(_flat_toml(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_shipped_scenarios_examples_and_experiments_are_valid():
    """Every shipped file loads as what it is and carries the values it states."""
    import math
    import tomllib

    from modeshift.calibrate import load_targets
    from modeshift.sweep import load_spec

    names = list_scenarios()
    assert {"paper-2014", "realistic", "realistic-compliant", "cycle-car"} <= set(names)
    for name in names:
        sc = load_scenario(name)
        assert sc.name == name
        raw = _flat_toml(tomllib.loads(resources.files("modeshift").joinpath(f"scenarios/{name}.toml").read_text()))
        flat = sc.to_flat()
        stated = {k: v for k, v in raw.items() if k in flat}
        assert stated, name
        for k, v in stated.items():
            assert flat[k] == v, (name, k)
    kinds = {}
    for p in sorted((ROOT / "docs" / "examples").glob("*.toml")):
        data = tomllib.loads(p.read_text(encoding="utf-8"))
        if "extends" in data:
            sc = load_scenario(p)
            flat = sc.to_flat()
            stated = {k: v for k, v in _flat_toml(data).items() if k in flat}
            assert stated and all(flat[k] == v for k, v in stated.items()), p.name
            kinds[p.name] = "scenario"
        elif "grid" in data or "monte_carlo" in data:
            spec = load_spec(p)
            grid = math.prod(len(v) if isinstance(v, list) else v["linspace"][2] for v in data.get("grid", {}).values())
            assert spec.size == grid * data.get("monte_carlo", {}).get("n", 1), p.name
            kinds[p.name] = "sweep"
        else:
            targets = load_targets(str(p))
            assert targets and all(t.controller in STRATEGIES for t in targets), p.name
            kinds[p.name] = "targets"
    assert kinds.get("compact-car.toml") == "scenario" and kinds.get("compact-car-measured.toml") == "targets"
    for name in list_experiments():
        exp = load_experiment(name)
        assert exp.name == name and exp.controllers and all(c in STRATEGIES for c in exp.controllers)
        assert exp.n_variants >= 1
    goldens = sorted((ROOT / "tests" / "golden").glob("sweep_*.toml"))
    assert goldens
    for p in goldens:
        spec = load_spec(p)
        assert spec.size >= 1 and spec.controller in STRATEGIES, p.name


def test_paper_values_within_the_new_ranges_are_unchanged():
    """The ranges refuse only what was degenerate: the paper's case is the same scenario as before."""
    sc = load_scenario("paper-2014")
    ranges = field_specs()
    for key, value in sc.to_flat().items():
        assert ranges[key].check(value) == value


# ----------------------------------------------------------------------------- missing values


def test_missing_values_say_how_to_fix_the_file(tmp_path):
    p = write(tmp_path / "part.toml", '[vehicle]\nmass_kg = 1500.0\n')
    err = assert_one_line_exit_2(cli("run", "--scenario", str(p)), "vehicle.wheel_radius_m: missing",
                                 'extends = "paper-2014"', "more missing", "modeshift params")
    n_required = sum(1 for f in field_specs() if f not in modeshift.scenario.fields.DEFAULTS)
    assert f"{n_required - 2} more missing" in err


# ----------------------------------------------------------------------------- discoverability


def test_version():
    res = cli("--version")
    assert res.exit_code == 0
    assert res.stdout.strip() == f"modeshift {modeshift.__version__}"


def test_run_help_lists_strategies_and_points_at_params():
    res = CliRunner().invoke(app, ["run", "--help"], terminal_width=300)
    assert res.exit_code == 0
    assert "modeshift params" in res.stdout
    for name in STRATEGIES:
        assert name in res.stdout
    assert "{strategies}" not in res.stdout
    res = CliRunner().invoke(app, ["calibrate", "--help"], terminal_width=300)
    assert all(name in res.stdout for name in STRATEGIES) and "{strategies}" not in res.stdout


def test_unknown_set_name_points_at_params():
    assert_one_line_exit_2(cli("run", "--set", "vehicle.colour=1"), "vehicle.colour", "modeshift params")


def test_your_vehicle_doc_names_the_real_listing():
    text = (ROOT / "docs" / "your-vehicle.md").read_text(encoding="utf-8")
    assert "modeshift params" in text
    assert "`modeshift run --help` and the docstrings" not in text


def test_scenario_dataclass_fields_and_specs_agree():
    """Every dataclass field of every section is a spec (a field added without metadata would be unvalidated)."""
    from modeshift.scenario import SECTIONS

    n = sum(len(dataclasses.fields(cls)) for cls in SECTIONS.values())
    assert n == len(field_specs())
