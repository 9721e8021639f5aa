"""Scenario validation: bad inputs give one-line ScenarioErrors naming the field; extends, --set, TOML round-trip."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from importlib import resources

import numpy as np
import pytest

import modeshift
from modeshift.scenario import SECTIONS, ScenarioBatch, ScenarioError, field_specs, load_scenario, parse_set

REQUIRED_SET_NAMES = [
    "controller.r_w2",
    "supervisor.epsilon_rad_s",
    "road.f_r",
    "road.grade_deg",
    "vehicle.mass_kg",
    "driver.demand_rate_Nm_s",
]


def _one_line_error(exc_info, field_name):
    msg = str(exc_info.value)
    assert "\n" not in msg, msg
    assert field_name in msg, msg
    return msg


# ----------------------------------------------------------------------------- bad values


@pytest.mark.parametrize(
    ("overrides", "field_name", "hint"),
    [
        ({"vehicle.mass_kg": -1.0}, "vehicle.mass_kg", ">= 100"),
        ({"vehicle.mass_kg": 0.0}, "vehicle.mass_kg", ">= 100"),
        ({"supervisor.epsilon_rad_s": 0.0}, "supervisor.epsilon_rad_s", ">= 0.1"),
        ({"supervisor.epsilon_rad_s": -5.0}, "supervisor.epsilon_rad_s", ">= 0.1"),
        ({"sim.sample_time_s": 0.0}, "sim.sample_time_s", ">= 0.0001"),
        ({"sim.sample_time_s": -0.01}, "sim.sample_time_s", ">= 0.0001"),
        ({"road.f_r": math.nan}, "road.f_r", "finite"),
        ({"vehicle.mass_kg": math.inf}, "vehicle.mass_kg", "finite"),
        ({"vehicle.mass_kg": "heavy"}, "vehicle.mass_kg", "number"),
        ({"vehicle.mass_kg": True}, "vehicle.mass_kg", "number"),
        ({"controller.N_p": 2.5}, "controller.N_p", "integer"),
        ({"controller.N_c": 4}, "controller.N_c", "controller.N_p"),
        ({"clutch.mu_l": 0.2}, "clutch.mu_l", "clutch.mu_s"),
        ({"controller.ref_init": "sometime"}, "controller.ref_init", "mode3_entry"),
        ({"sim.engine_idle_at_start": 1}, "sim.engine_idle_at_start", "true or false"),
        ({"vehicle.colour": 1.0}, "vehicle.colour", "vehicle.mass_kg"),
        ({"cargo.mass_kg": 1.0}, "cargo.mass_kg", "sections"),
    ],
)
def test_bad_values_raise_one_line_scenario_error(overrides, field_name, hint):
    with pytest.raises(ScenarioError) as exc:
        load_scenario("paper-2014", overrides)
    msg = _one_line_error(exc, field_name)
    assert hint in msg
    # the same through Scenario.replace
    sc = load_scenario("paper-2014")
    with pytest.raises(ScenarioError) as exc2:
        sc.replace(overrides)
    _one_line_error(exc2, field_name)


def test_scenario_error_is_a_value_error():
    assert issubclass(ScenarioError, ValueError)


def test_valid_edge_values_accepted():
    sc = load_scenario("paper-2014", {"clutch.mu_l": 0.3, "controller.N_c": 3, "road.grade_deg": -3.0})
    assert sc.clutch.mu_l == sc.clutch.mu_s
    assert sc.controller.N_c == sc.controller.N_p
    assert sc.controller.N_c == 3 and isinstance(sc.controller.N_c, int)


# ----------------------------------------------------------------------------- files


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_bad_toml(tmp_path):
    p = _write(tmp_path, "bad.toml", 'extends = "paper-2014"\n[vehicle\nmass_kg = 1\n')
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert "\n" not in msg and "TOML" in msg and "bad.toml" in msg


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(tmp_path / "nope.toml")
    msg = _one_line_error(exc, "nope.toml")
    assert "not found" in msg


def test_unknown_shipped_name():
    with pytest.raises(ScenarioError) as exc:
        load_scenario("paper-2015")
    msg = _one_line_error(exc, "paper-2015")
    assert "paper-2014" in msg  # lists the shipped ones


def test_unknown_section_in_file(tmp_path):
    p = _write(tmp_path, "s.toml", 'extends = "paper-2014"\n[cargo]\nmass_kg = 100.0\n')
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    msg = _one_line_error(exc, "cargo")
    assert "unknown section" in msg


def test_unknown_key_in_file(tmp_path):
    p = _write(tmp_path, "s.toml", 'extends = "paper-2014"\n[vehicle]\ncolour = "red"\n')
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    _one_line_error(exc, "vehicle.colour")


def test_bad_value_in_file(tmp_path):
    p = _write(tmp_path, "s.toml", 'extends = "paper-2014"\n[sim]\nsample_time_s = -0.01\n')
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    _one_line_error(exc, "sim.sample_time_s")


def test_missing_value_in_file_without_extends(tmp_path):
    sc = load_scenario("paper-2014")
    nested = sc.to_nested()
    del nested["vehicle"]["mass_kg"]
    lines = []
    for sec, vals in nested.items():
        lines.append(f"[{sec}]")
        lines += [f"{k} = {_toml(v)}" for k, v in vals.items()]
    p = _write(tmp_path, "full.toml", "\n".join(lines) + "\n")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    msg = _one_line_error(exc, "vehicle.mass_kg")
    assert "missing" in msg


def _toml(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    return repr(v)


def test_extends_takes_parent_values_and_overrides(tmp_path):
    p = _write(tmp_path, "snow.toml", 'name = "snow"\nextends = "paper-2014"\n[road]\nf_r = 0.04\n'
                                     '[provenance]\n"road.f_r" = "paper: snow road, section 4.3.1"\n')
    sc = load_scenario(p)
    base = load_scenario("paper-2014")
    assert sc.name == "snow"
    assert sc.road.f_r == 0.04
    flat, bflat = sc.to_flat(), base.to_flat()
    assert {k for k in flat if flat[k] != bflat[k]} == {"road.f_r"}
    assert sc.provenance["road.f_r"].startswith("paper: snow")
    assert sc.provenance["vehicle.mass_kg"] == base.provenance["vehicle.mass_kg"]
    # a chain: a file extending a file, by relative path
    q = _write(tmp_path, "snow_heavy.toml", 'extends = "snow.toml"\n[vehicle]\nmass_kg = 2600.0\n')
    sc2 = load_scenario(q, {"controller.r_w2": 10})
    assert (sc2.road.f_r, sc2.vehicle.mass_kg, sc2.controller.r_w2) == (0.04, 2600.0, 10.0)


def test_extends_cycle_is_reported(tmp_path):
    _write(tmp_path, "a.toml", 'extends = "b.toml"\n')
    _write(tmp_path, "b.toml", 'extends = "a.toml"\n')
    with pytest.raises(ScenarioError) as exc:
        load_scenario(tmp_path / "a.toml")
    _one_line_error(exc, "extends")


def test_to_toml_round_trip(tmp_path):
    sc = load_scenario("paper-2014", {"controller.r_w2": 10.0, "road.grade_deg": 2.5, "controller.ref_init":
                                      "transition_start", "sim.engine_idle_at_start": False})
    text = sc.to_toml()
    tomllib.loads(text)  # valid TOML
    p = _write(tmp_path, "rt.toml", text)
    back = load_scenario(p)
    assert back == sc
    assert back.to_flat() == sc.to_flat()
    assert dict(back.provenance) == dict(sc.provenance)


# ----------------------------------------------------------------------------- --set


def test_parse_set_reads_toml_values():
    out = parse_set(["controller.r_w2=10", "road.f_r = 0.04", "sim.engine_idle_at_start=false",
                     'controller.ref_init="transition_start"', "controller.ref_init=mode3_entry"])
    assert out == {"controller.r_w2": 10, "road.f_r": 0.04, "sim.engine_idle_at_start": False,
                   "controller.ref_init": "mode3_entry"}


@pytest.mark.parametrize(
    ("item", "field_name"),
    [("vehicle.mass_kg", "vehicle.mass_kg"), ("vehicle.mass=1", "vehicle.mass"), ("nosection=1", "nosection")],
)
def test_parse_set_rejects_bad_items(item, field_name):
    with pytest.raises(ScenarioError) as exc:
        parse_set([item])
    _one_line_error(exc, field_name)


def test_set_value_of_wrong_type_is_rejected_on_load():
    with pytest.raises(ScenarioError) as exc:
        load_scenario("paper-2014", parse_set(["vehicle.mass_kg=abc"]))
    _one_line_error(exc, "vehicle.mass_kg")
    with pytest.raises(ScenarioError) as exc:
        load_scenario("paper-2014", parse_set(["road.f_r=nan"]))
    _one_line_error(exc, "road.f_r")


@pytest.mark.parametrize("name", REQUIRED_SET_NAMES)
def test_required_set_names_exist(name):
    specs = field_specs()
    assert name in specs
    sc = load_scenario("paper-2014")
    old = sc.get(name)
    new = old * 1.5 if old else 1.0
    sc2 = load_scenario("paper-2014", parse_set([f"{name}={new!r}"]))
    assert sc2.get(name) == pytest.approx(new)
    assert sc2.replace({name: old}) == sc


def test_keyword_overrides():
    sc = modeshift.load_scenario("paper-2014", road__f_r=0.04, vehicle__mass_kg=2000)
    assert (sc.road.f_r, sc.vehicle.mass_kg) == (0.04, 2000.0)


# ----------------------------------------------------------------------------- provenance of paper-2014


def _file_keys(name):
    data = tomllib.loads((resources.files("modeshift") / "scenarios" / f"{name}.toml").read_text(encoding="utf-8"))
    return {f"{sec}.{k}" for sec, vals in data.items() if sec in SECTIONS for k in vals}


def _keys_without_default():
    return {f"{sec}.{f.name}" for sec, cls in SECTIONS.items() for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}


def test_paper_scenario_has_provenance_for_every_value():
    """Every value of paper-2014 (each one the file sets, and each one a scenario must set) says where it comes from.

    Optional values of later features, left out of the file, take their "off" default and are documented in the
    field specs instead.
    """
    sc = load_scenario("paper-2014")
    must = _file_keys("paper-2014") | _keys_without_default()
    missing = sorted(must - set(sc.provenance))
    assert not missing, f"no provenance for: {missing}"
    extra = sorted(set(sc.provenance) - set(field_specs()))
    assert not extra, f"provenance for unknown values: {extra}"
    for key in must:
        kind, _, reason = sc.provenance[key].partition(":")
        assert kind in ("paper", "assumed", "fitted"), f"{key}: {sc.provenance[key]!r}"
        assert reason.strip(), f"{key}: no reason given"
    assumed = [k for k in must if sc.provenance[k].startswith("assumed")]
    # these readings are the paper's gaps; each must be marked assumed
    for key in ("supervisor.epsilon_rad_s", "baseline.T_e0_Nm", "driveline.a0_Nm", "driver.T_dem0_Nm"):
        assert key in assumed or sc.provenance[key].startswith("fitted"), key
    for key, spec in field_specs().items():
        assert spec.doc.strip() and spec.unit.strip(), key


def test_paper_values_are_section4(paper):
    """Spot-check the values section 4 states."""
    expected = {
        "vehicle.mass_kg": 2300, "road.grade_deg": 0, "road.f_r": 0.02, "vehicle.wheel_radius_m": 0.308,
        "driveline.J_m_kg_m2": 0.22, "driveline.J_c_kg_m2": 0.05, "driveline.J_gb_kg_m2": 0.1,
        "engine.J_e_kg_m2": 0.4, "driveline.a1_Nms_rad": 0.4, "driveline.gear_ratio": 5,
        "driveline.b_m_Nms_rad": 0.005, "engine.b_e_Nms_rad": 0.1, "sim.sample_time_s": 0.01,
        "controller.r_w1": 1, "controller.r_w2": 4, "controller.r_w3": 3, "controller.N_p": 3, "controller.N_c": 1,
        "engine.idle_rpm": 800, "supervisor.v_switch_kmh": 30, "baseline.clutch_rate_Nm_s": 300,
        "baseline.engine_rate_Nm_s": 30,
    }
    for k, v in expected.items():
        assert paper.get(k) == v, k
        assert paper.provenance[k].startswith("paper"), k


# ----------------------------------------------------------------------------- batches


def test_batch_broadcast_reports_bad_rows():
    base = load_scenario("paper-2014")
    batch, errors = ScenarioBatch.broadcast(base, {"vehicle.mass_kg": np.array([2000.0, -1.0, np.nan, 2500.0])})
    assert errors[0] is None and errors[3] is None
    assert "vehicle.mass_kg" in errors[1] and "vehicle.mass_kg" in errors[2]
    assert np.all(np.isfinite(batch["vehicle.mass_kg"]))
    with pytest.raises(ScenarioError) as exc:
        ScenarioBatch.broadcast(base, {"controller.N_p": np.array([3, 4])})
    _one_line_error(exc, "controller.N_p")


def test_batch_from_scenarios_rejects_mixed_structure():
    a = load_scenario("paper-2014")
    b = a.replace({"controller.N_p": 5})
    with pytest.raises(ValueError, match="controller.N_p"):
        ScenarioBatch.from_scenarios([a, b])


def test_duration_must_be_a_whole_number_of_samples():
    with pytest.raises(ScenarioError, match="sim.duration_s.*whole number of samples"):
        load_scenario("paper-2014", {"sim.sample_time_s": 0.07})
    # a whole number of samples (within rounding) is fine
    assert load_scenario("paper-2014", {"sim.sample_time_s": 0.003}).sim.duration_s == 1.5


def test_a_kept_parse_is_handed_out_as_a_new_copy_and_a_changed_file_is_read_anew(tmp_path):
    from modeshift.scenario.io import parse_toml_bytes

    raw = b'name = "x"\n[vehicle]\nmass_kg = 1500.0\n[provenance]\n"vehicle.mass_kg" = "assumed: a test"\n'
    first = parse_toml_bytes(raw, "x.toml", "scenario")
    first["vehicle"]["mass_kg"] = -1.0  # a caller's edit of its copy
    first["provenance"].clear()
    again = parse_toml_bytes(raw, "x.toml", "scenario")
    assert again == tomllib.loads(raw.decode()) and again["vehicle"] is not first["vehicle"]
    f = tmp_path / "car.toml"
    f.write_text('extends = "paper-2014"\n[vehicle]\nmass_kg = 1500.0\n', encoding="utf-8")
    assert load_scenario(f).vehicle.mass_kg == 1500.0
    f.write_text('extends = "paper-2014"\n[vehicle]\nmass_kg = 1600.0\n', encoding="utf-8")
    assert load_scenario(f).vehicle.mass_kg == 1600.0
    assert load_scenario("paper-2014") == load_scenario("paper-2014")
