"""Property-based fuzz of every input path: scenario files, ``--set`` values, experiment files and sweep files.

Generated input, valid and invalid (wrong types, values out of range, unknown keys and sections, broken TOML, bytes
that are not UTF-8, integers beyond 1.8e308, odd names, ``extends`` chains with cycles and missing parents), goes
through the command-line entry point in-process (``typer.testing.CliRunner`` on ``modeshift.cli.app``) or through
``load_scenario`` + ``simulate``.  The contract:

* invalid input: exit code 2, exactly one line on stderr (``error: ...``, naming the field or file), nothing on
  stdout, no traceback;
* valid input: exit code 0 with finite metrics (or ``null`` where a metric is undefined, e.g. no lock-up), or an
  honest failure (exit code 1 and one line ``simulation failed: ...: failed: <reason>``); from the Python API, a
  status (``ok``, ``no_lockup``, ``rolled_back``, ``stalled``, ``event_budget``, ``failed: <reason>``) with finite
  states unless it failed;
* sweep files: no traceback (exit 2 with one line, or the sweep finishes).

Valid scenarios run short (at most 40 samples) and keep the horizons small (``controller.N_p <= 40``, ``N_c <= 8``,
``actuators.engine_delay_samples <= 10``) so that the default profile (a few hundred examples) stays under a minute.

Profiles.  The default runs with a fixed seed (``derandomize=True``, no example database), so a failure reproduces
on every machine.  A longer search sets the number of examples of every property::

    MODESHIFT_FUZZ_EXAMPLES=5000 .venv/bin/python -m pytest -q tests/test_fuzz.py

and ``MODESHIFT_FUZZ_SEED=<n>`` searches other inputs than the default (Hypothesis prints the failing example and
a ``@reproduce_failure`` blob).  ``docs/your-vehicle.md`` documents the rules the fuzz checks.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
import tomllib
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, assume, given, seed, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import modeshift
from modeshift.cli import app
from modeshift.control import STRATEGIES
from modeshift.errors import InputError
from modeshift.experiments import load_experiment
from modeshift.scenario import FieldSpec, ScenarioError, field_specs, list_scenarios, load_scenario
from modeshift.simulate import INCOMPLETE_STATUSES, STATUSES
from modeshift.sweep import parse_spec

SPECS: dict[str, FieldSpec] = field_specs()
NUMERIC = [k for k, s in SPECS.items() if s.numeric]
SHIPPED = list_scenarios()
CONTROLLERS = list(STRATEGIES)
CAPS = {"controller.N_p": 40, "controller.N_c": 8, "actuators.engine_delay_samples": 10}
"""Largest integers drawn for a run (the default profile's time budget)."""
SAMPLE_TIMES = (1e-4, 1e-3, 0.005, 0.01, 0.02, 0.05, 0.1)
STATE_COLUMNS = ("omega_m_rad_s", "omega_e_rad_s", "T_m_Nm", "T_c_Nm", "T_e_Nm", "v_m_s", "a_m_s2")

_N = int(os.environ.get("MODESHIFT_FUZZ_EXAMPLES", "0"))
_SEED = os.environ.get("MODESHIFT_FUZZ_SEED")


def profile(default: int):
    """Hypothesis settings of one property: ``default`` examples, or ``MODESHIFT_FUZZ_EXAMPLES``."""
    s = settings(max_examples=_N or default, derandomize=_SEED is None, database=None, deadline=None,
                 print_blob=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                         HealthCheck.filter_too_much])

    def wrap(fn):
        fn = s(fn)
        return seed(int(_SEED))(fn) if _SEED is not None else fn

    return wrap


# ----------------------------------------------------------------------------- TOML text of values


def toml_literal(v: Any) -> str:
    """``v`` as TOML text."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):  # JSON escapes are TOML escapes, except surrogate pairs: keep other characters as they are
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list):
        return "[" + ", ".join(toml_literal(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_literal(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


HUGE_INTS = st.builds(lambda sign, digits: sign * 10**digits, st.sampled_from([1, -1]), st.integers(309, 600))


def valid_value(spec: FieldSpec) -> st.SearchStrategy:
    """A value the field accepts (its range, the edges, 0 where 0 switches it off)."""
    if spec.choices is not None:
        return st.sampled_from(spec.choices)
    if spec.boolean:
        return st.booleans()
    lo, hi = spec.lo, spec.hi
    assert lo is not None and hi is not None
    if spec.integer:
        return st.integers(int(lo), int(min(hi, CAPS.get(spec.key, hi))))
    lo_f = math.nextafter(lo, math.inf) if spec.lo_open else lo
    options = [st.floats(lo_f, hi, allow_nan=False), st.sampled_from([lo_f, hi])]
    if lo_f > 0 and hi / lo_f > 100:  # wide positive range: log-uniform, so that small values are drawn too
        options.append(st.floats(math.log(lo_f), math.log(hi)).map(lambda x: min(max(math.exp(x), lo_f), hi)))
    if spec.zero_off:
        options.append(st.just(0.0))
    if float(lo_f).is_integer() and float(hi).is_integer() and hi - lo_f < 1e6:
        options.append(st.integers(int(lo_f), int(hi)))  # an integer literal in a float field
    return st.one_of(options)


def invalid_value(spec: FieldSpec) -> st.SearchStrategy:
    """A value the field refuses."""
    junk = st.one_of(st.text(max_size=12), st.lists(st.integers(0, 9), max_size=3),
                     st.dictionaries(st.sampled_from(["a", "b"]), st.integers(0, 3), max_size=2))
    if spec.choices is not None:
        return st.one_of(st.text(max_size=20).filter(lambda s: s not in spec.choices), st.integers(), st.booleans())
    if spec.boolean:
        return st.one_of(st.integers(0, 1), st.text(max_size=8), st.floats(allow_nan=False))
    lo, hi = spec.lo, spec.hi
    assert lo is not None and hi is not None
    below = st.floats(max_value=lo, allow_nan=False, allow_infinity=False).filter(
        lambda x: x <= lo if spec.lo_open else x < lo)
    above = st.floats(min_value=hi, allow_nan=False, allow_infinity=False).filter(lambda x: x > hi)
    if spec.zero_off:
        below = below.filter(lambda x: x != 0)
    options = [below, above, st.sampled_from([math.nan, math.inf, -math.inf]), HUGE_INTS, junk, st.booleans()]
    if spec.integer:
        options.append(st.floats(lo, hi, allow_nan=False).filter(lambda x: x != int(x)))
    return st.one_of(options)


# ----------------------------------------------------------------------------- scenario files

NAME_OK = st.from_regex(r"[A-Za-z0-9]([A-Za-z0-9 ._-]{0,40}[A-Za-z0-9._-])?", fullmatch=True)
_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9 ._-]{0,63}")
NAME_BAD = st.one_of(
    st.text(max_size=80).filter(lambda s: not (_NAME_RE.fullmatch(s) and s == s.rstrip())),
    st.integers(), st.booleans(), st.floats(allow_nan=False), st.lists(st.integers(), max_size=2),
    st.just("a" * 65), st.sampled_from(["../up", "a/b", "x*/y", "caf\u00e9", "", " lead", "tab\there"]),
)


_SHIPPED_FLAT: dict[str, dict[str, Any]] = {}


def shipped_flat(base: str) -> dict[str, Any]:
    """The values of shipped ``base``, read once (a copy)."""
    if base not in _SHIPPED_FLAT:
        _SHIPPED_FLAT[base] = load_scenario(base).to_flat()
    return dict(_SHIPPED_FLAT[base])


def repair(base: str, values: dict[str, Any]) -> dict[str, Any]:
    """Make ``values`` (changes of shipped ``base``) obey the rules between values, by adding changes."""
    flat = {**shipped_flat(base), **values}
    out = dict(values)

    def put(k: str, v: Any) -> None:
        out[k] = v
        flat[k] = v

    if flat["controller.N_c"] > flat["controller.N_p"]:
        put("controller.N_c", flat["controller.N_p"])
    if flat["clutch.mu_l"] < flat["clutch.mu_s"]:
        put("clutch.mu_l", flat["clutch.mu_s"])
    if flat["driver.T_dem0_Nm"] > flat["driver.T_dem_max_Nm"]:
        put("driver.T_dem0_Nm", flat["driver.T_dem_max_Nm"])
    if flat["supervisor.lock_tol_rad_s"] >= flat["supervisor.epsilon_rad_s"]:
        put("supervisor.lock_tol_rad_s", flat["supervisor.epsilon_rad_s"] / 2)
    if flat["actuators.stall_rpm"] >= flat["engine.idle_rpm"]:
        put("actuators.stall_rpm", flat["engine.idle_rpm"] / 2)
    if flat["engine.firing_rpm"] > flat["engine.idle_rpm"]:
        put("engine.firing_rpm", flat["engine.idle_rpm"])
    for lo, hi in (("cycle.hybrid_off_kmh", "cycle.hybrid_on_kmh"), ("cycle.hybrid_off_Nm", "cycle.hybrid_on_Nm"),
                   ("cycle.soc_min", "cycle.soc_max")):
        if flat[lo] >= flat[hi]:
            put(lo, SPECS[lo].lo)
            if flat[lo] >= flat[hi]:
                put(hi, SPECS[hi].hi)
    if not flat["cycle.soc_min"] < flat["cycle.soc_target"] < flat["cycle.soc_max"]:
        put("cycle.soc_target", 0.5 * (flat["cycle.soc_min"] + flat["cycle.soc_max"]))
    # the clutch start runs on the rigid driveline with the ideal actuators only
    active = (flat["actuators.limits"] or flat["actuators.isg_start"] or flat["actuators.engine_delay_samples"] > 0
              or any(flat[f"actuators.{k}"] > 0 for k in ("engine_lag_s", "motor_lag_s", "clutch_lag_s",
                                                           "clutch_force_rate_N_s", "idle_governor_Nms_rad")))
    if flat["engine.start_through_clutch"] and (active or flat["driveline.shaft_stiffness_Nm_rad"] > 0):
        put("engine.start_through_clutch", False)
    if flat["driveline.backlash_rad"] > 0 and flat["driveline.shaft_stiffness_Nm_rad"] == 0:
        put("driveline.backlash_rad", 0.0)
    if flat["clutch.friction_substep_s"] < 1e-4:  # sub-steps of the varying friction: the time budget
        put("clutch.friction_substep_s", 1e-4)
    for k, cap in CAPS.items():
        if flat[k] > cap:
            put(k, cap)
            if k == "controller.N_p" and flat["controller.N_c"] > cap:
                put("controller.N_c", min(cap, CAPS["controller.N_c"]))
    return out


@st.composite
def valid_changes(draw, base: str, max_fields: int = 8, min_fields: int = 0) -> dict[str, Any]:
    """A few valid changes of ``base`` and a short run (2 to 40 samples)."""
    keys = draw(st.lists(st.sampled_from([k for k in SPECS if not k.startswith("sim.")] + ["sim.v0_kmh"]),
                         min_size=min_fields, max_size=max_fields, unique=True))
    values = {k: draw(valid_value(SPECS[k])) for k in keys}
    ts = draw(st.sampled_from(SAMPLE_TIMES))
    n = draw(st.integers(2, 40))
    values["sim.sample_time_s"] = ts
    values["sim.duration_s"] = round(n * ts, 12)
    return repair(base, values)


def scenario_text(extends: str | None, values: dict[str, Any], name: Any = None, extra: str = "") -> str:
    lines = []
    if extends is not None:
        lines.append(f"extends = {toml_literal(extends)}")
    if name is not None:
        lines.append(f"name = {toml_literal(name)}")
    lines.append(extra)
    sections: dict[str, list[str]] = {}
    for k, v in values.items():
        sec, key = k.split(".", 1)
        sections.setdefault(sec, []).append(f"{key} = {toml_literal(v)}")
    for sec, body in sections.items():
        lines.append(f"[{sec}]")
        lines.extend(body)
    return "\n".join(lines) + "\n"


@st.composite
def valid_scenario_files(draw) -> tuple[dict[str, bytes], str]:
    """Files of a valid scenario, possibly a chain child -> parent -> shipped; returns (files, file to load)."""
    base = draw(st.sampled_from(SHIPPED))
    values = draw(valid_changes(base))
    name = draw(st.none() | NAME_OK)
    layout = draw(st.sampled_from(["one", "sibling", "subfolder", "updir"]))
    if layout == "one":
        return {"car.toml": scenario_text(base, values, name).encode()}, "car.toml"
    split = draw(st.sets(st.sampled_from(sorted(values)))) if values else set()
    parent = {k: v for k, v in values.items() if k in split}
    child = {k: v for k, v in values.items() if k not in split}
    where, ref = {"sibling": ("parent.toml", "parent.toml"), "subfolder": ("sub/parent.toml", "sub/parent.toml"),
                  "updir": ("parent.toml", "../parent.toml")}[layout]
    at = "car.toml" if layout != "updir" else "cars/car.toml"
    return {where: scenario_text(base, parent).encode(), at: scenario_text(ref, child, name).encode()}, at


MUTATIONS = ("bad_value", "unknown_key", "unknown_section", "section_not_table", "broken_toml", "not_utf8",
             "huge_literal", "bad_name", "extends_missing", "extends_not_string", "extends_cycle",
             "extends_folder", "cross_rule", "too_many_samples", "no_extends", "bad_provenance")


@st.composite
def invalid_scenario_files(draw) -> tuple[dict[str, bytes], str, str, tuple[str, ...]]:
    """A scenario file with one thing wrong: (files, file to load, mutation, what the error line must name)."""
    base = draw(st.sampled_from(SHIPPED))
    values = draw(valid_changes(base, max_fields=4))
    kind = draw(st.sampled_from(MUTATIONS))
    files: dict[str, bytes] = {}
    needles: tuple[str, ...] = ()
    extends: str | None = base
    name, extra = None, ""
    if kind == "bad_value":
        key = draw(st.sampled_from(sorted(SPECS)))
        values[key] = draw(invalid_value(SPECS[key]))
        needles = (key,)
    elif kind == "unknown_key":
        sec = draw(st.sampled_from(sorted({k.split(".")[0] for k in SPECS})))
        key = draw(st.from_regex(r"[a-z][a-z0-9_]{0,12}", fullmatch=True).filter(lambda k: f"{sec}.{k}" not in SPECS))
        values[f"{sec}.{key}"] = 1.0
        needles = (f"{sec}.{key}",)
    elif kind == "unknown_section":
        sec = draw(st.from_regex(r"[a-z][a-z0-9_]{0,12}", fullmatch=True).filter(
            lambda s: s not in {k.split(".")[0] for k in SPECS} | {"name", "extends", "provenance"}))
        values[f"{sec}.x"] = 1.0
        needles = (sec,)
    elif kind == "section_not_table":
        sec = draw(st.sampled_from(sorted({k.split(".")[0] for k in SPECS})))
        values = {k: v for k, v in values.items() if not k.startswith(sec + ".")}
        extra = f"{sec} = {toml_literal(draw(st.one_of(st.integers(), st.text(max_size=5))))}"
        needles = (sec,)
    elif kind == "huge_literal":
        key = draw(st.sampled_from(NUMERIC))
        values[key] = draw(HUGE_INTS)
        needles = (key, "digits")
    elif kind == "bad_name":
        name = draw(NAME_BAD)
        needles = ("name",)
    elif kind == "extends_missing":
        extends = draw(st.one_of(st.from_regex(r"[a-z]{1,8}\.toml", fullmatch=True), st.sampled_from(
            ["../nowhere/x.toml", "sub/none.toml", "no-such-scenario", "..", "paper-2014/../realistic"])))
        needles = ("extends", "car.toml")
    elif kind == "extends_not_string":
        extends = draw(st.one_of(st.integers(), st.booleans(), st.lists(st.just("paper-2014"), max_size=2)))
        needles = ("extends",)
    elif kind == "extends_cycle":
        depth = draw(st.integers(0, 3))
        chain = [f"c{i}.toml" for i in range(depth)]
        for i, f in enumerate(chain):
            nxt = chain[i + 1] if i + 1 < depth else "car.toml"
            files[f] = f'extends = "{nxt}"\n'.encode()
        extends = chain[0] if chain else "car.toml"
        needles = ("extends", "cycle", "car.toml ->")
    elif kind == "extends_folder":
        files["folder/keep.txt"] = b""
        extends = "folder/"
        needles = ("extends", "folder")
    elif kind == "cross_rule":
        rule = draw(st.sampled_from(["T_dem", "lock_tol", "stall", "mu", "N_c"]))
        flat = {**shipped_flat(base), **values}
        if rule == "T_dem":
            values["driver.T_dem0_Nm"] = min(flat["driver.T_dem_max_Nm"] + draw(st.floats(1e-6, 100)), 2000)
            values["driver.T_dem_max_Nm"] = min(flat["driver.T_dem_max_Nm"], 1999)
            needles = ("driver.T_dem0_Nm", "driver.T_dem_max_Nm")
        elif rule == "lock_tol":
            values["supervisor.epsilon_rad_s"] = eps = draw(st.floats(0.1, 50))
            values["supervisor.lock_tol_rad_s"] = draw(st.floats(eps, 50))
            needles = ("supervisor.lock_tol_rad_s", "supervisor.epsilon_rad_s")
        elif rule == "stall":
            values["engine.idle_rpm"] = idle = draw(st.floats(400, 2000))
            values["actuators.stall_rpm"] = draw(st.floats(idle, 2000))
            needles = ("actuators.stall_rpm", "engine.idle_rpm")
        elif rule == "mu":
            values["clutch.mu_s"] = mu = draw(st.floats(0.06, 0.8))
            values["clutch.mu_l"] = draw(st.floats(0.05, mu, exclude_max=True))
            needles = ("clutch.mu_l", "clutch.mu_s")
        else:
            values["controller.N_p"] = n_p = draw(st.integers(1, 20))
            values["controller.N_c"] = draw(st.integers(n_p + 1, 200))
            needles = ("controller.N_c", "controller.N_p")
    elif kind == "too_many_samples":
        values["sim.sample_time_s"] = draw(st.sampled_from([1e-4, 2e-4, 5e-4, 1e-3]))
        values["sim.duration_s"] = 3600.0
        needles = ("sim.duration_s", "1,000,000")
    elif kind == "no_extends":
        extends = None
        needles = ("missing", 'extends = "paper-2014"')
    elif kind == "bad_provenance":
        extra = draw(st.sampled_from(['[provenance]\n"vehicle.mas_kg" = "assumed: typo"',
                                      '[provenance]\n"vehicle.mass_kg" = 5', "provenance = 3"]))
        needles = ("provenance",)
    text = scenario_text(extends, values, name, extra).encode()
    if kind == "broken_toml":
        cut = draw(st.integers(1, max(1, len(text) - 1)))
        junk = draw(st.sampled_from([b"[[", b"= =", b'"', b"[vehicle", b"x = ", b"\x00", b"]", b"a.b.c"]))
        text = text[:cut] + junk + text[cut:]
        try:
            tomllib.loads(text.decode("utf-8"))
            assume(False)  # still valid TOML: not this mutation
        except (tomllib.TOMLDecodeError, UnicodeDecodeError):
            pass
        needles = ("car.toml",)
    elif kind == "not_utf8":
        bad = draw(st.sampled_from([b"\xff", b"\xc3\x28", b"\xed\xa0\x80", b"\xe9", b"\xf8\x88\x80\x80\x80"]))
        cut = draw(st.integers(0, len(text)))
        text = text[:cut] + bad + text[cut:]
        needles = ("car.toml", "UTF-8")
    files["car.toml"] = text
    return files, "car.toml", kind, needles


def materialise(files: dict[str, bytes], root: Path) -> None:
    for rel, data in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)


def invoke(*args: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return CliRunner().invoke(app, list(args))


def check_input_error(res, needles: tuple[str, ...] = ()) -> None:
    """The contract of bad input: exit 2, nothing on stdout, one line on stderr naming the culprit."""
    detail = (res.exit_code, res.stdout[-400:], res.stderr[-400:], repr(res.exception))
    assert res.exit_code == 2, detail
    assert res.exception is None or isinstance(res.exception, SystemExit), detail
    assert "Traceback" not in res.stdout + res.stderr, detail
    assert res.stdout == "", detail
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), detail
    for n in needles:
        assert n in lines[0], (n, lines[0])


def check_run_output(res) -> dict[str, Any] | None:
    """The contract of a valid run: exit 0 and finite metrics (null where undefined), or an honest status.

    An incomplete transition (``no_lockup``, ``rolled_back``, ``stalled``) exits 3 with its metrics and one
    line saying so; an honest failure is exit code 1 and one line ``simulation failed: ... <reason>`` (the
    run's state became non-finite, or a sample's event budget ran out, which the closed loop detects and
    reports).
    """
    detail = (res.exit_code, res.stdout[-400:], res.stderr[-400:], repr(res.exception))
    assert "Traceback" not in res.stdout + res.stderr, detail
    if res.exit_code == 1 and isinstance(res.exception, SystemExit):
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("simulation failed: "), detail
        assert ": failed: " in lines[0] or lines[0].endswith(": event_budget"), detail
        return None
    assert res.exit_code in (0, 3), detail
    assert res.exception is None or res.exit_code == 3, detail
    metrics = json.loads(res.stdout)
    if res.exit_code == 3:
        assert metrics["status"] in INCOMPLETE_STATUSES and len(res.stderr.strip().splitlines()) == 1, detail
    else:
        assert metrics["status"] == "ok", detail
    for k, v in metrics.items():
        assert k == "status" or v is None or math.isfinite(v), (k, v)
    return metrics


@profile(default=100)
@given(case=valid_scenario_files(), controller=st.sampled_from(CONTROLLERS))
def test_valid_scenario_files_run(case, controller):
    files, entry = case
    with tempfile.TemporaryDirectory() as tmp:
        materialise(files, Path(tmp))
        res = invoke("run", "--scenario", str(Path(tmp) / entry), "--controller", controller, "--format", "json")
        check_run_output(res)


@profile(default=250)
@given(case=invalid_scenario_files())
def test_invalid_scenario_files_are_one_line_exit_2(case):
    files, entry, _kind, needles = case
    with tempfile.TemporaryDirectory() as tmp:
        materialise(files, Path(tmp))
        cwd = os.getcwd()
        os.chdir(tmp)  # relative paths in messages, as a user types them
        try:
            res = invoke("run", "--scenario", entry, "--format", "json")
        finally:
            os.chdir(cwd)
        check_input_error(res, needles)


# ----------------------------------------------------------------------------- --set

RULE_FIELDS = {"controller.N_p", "controller.N_c", "clutch.mu_s", "clutch.mu_l", "driver.T_dem0_Nm",
               "driver.T_dem_max_Nm", "supervisor.epsilon_rad_s", "supervisor.lock_tol_rad_s", "engine.idle_rpm",
               "actuators.stall_rpm", "sim.sample_time_s", "sim.duration_s", "engine.firing_rpm",
               "cycle.hybrid_off_kmh", "cycle.hybrid_on_kmh", "cycle.hybrid_off_Nm", "cycle.hybrid_on_Nm",
               "cycle.soc_min", "cycle.soc_max", "cycle.soc_target"}
"""Fields that appear in a rule between values (model.CROSS_CHECKS and the horizon and sample rules)."""

SET_KEY = st.one_of(st.sampled_from(sorted(SPECS)), st.sampled_from(sorted(SPECS)).map(lambda k: k + "x"),
                    st.from_regex(r"[a-z]{1,8}(\.[a-z_]{1,10})?", fullmatch=True))


@st.composite
def set_items(draw) -> tuple[str, str, str]:
    """A ``--set`` item: (item, key, expectation) with expectation ``valid``, ``invalid`` or ``either``."""
    key = draw(SET_KEY)
    if key not in SPECS:
        raw = draw(st.text(max_size=10).filter(lambda s: "\n" not in s and "\r" not in s))
        return f"{key}={raw}", key, "invalid"
    spec = SPECS[key]
    how = draw(st.sampled_from(["valid", "invalid", "text", "no_equals"]))
    if how == "no_equals":
        return key, key, "invalid"
    if how == "text":
        raw = draw(st.text(max_size=30))
        return f"{key}={raw}", key, "either"
    value = draw(valid_value(spec) if how == "valid" else invalid_value(spec))
    raw = toml_literal(value)
    if how == "valid" and spec.choices is not None and draw(st.booleans()):
        raw = value  # a bare word is read as a string
    # a valid value of a field in a rule between values may still break it (T_dem_max below T_dem0): either outcome
    expect = "invalid" if how == "invalid" else ("either" if key in RULE_FIELDS else "valid")
    return f"{key}={raw}", key, expect


@profile(default=200)
@given(item=set_items(), controller=st.sampled_from(CONTROLLERS))
def test_set_values(item, controller):
    text, key, expect = item
    res = invoke("run", "--controller", controller, "--format", "json", "--set", "sim.duration_s=0.3",
                 "--set", text)
    if expect == "valid":
        check_run_output(res)
    elif expect == "invalid" or res.exit_code == 2:
        check_input_error(res, (key,))
    else:
        check_run_output(res)


# ----------------------------------------------------------------------------- physics: valid values, all at once

@st.composite
def physics(draw) -> tuple[str, dict[str, Any], str]:
    base = draw(st.sampled_from(SHIPPED))
    return base, draw(valid_changes(base, max_fields=30, min_fields=5)), draw(st.sampled_from(CONTROLLERS))


@profile(default=150)
@given(case=physics())
def test_valid_physics_gives_a_finite_result_or_an_honest_status(case):
    base, values, controller = case
    sc = load_scenario(base, values)  # valid by construction: never raises
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            res = modeshift.simulate(sc, controller, raise_on_failure=False)
        except InputError as exc:
            # a controller may refuse values its design cannot represent (e.g. the MPC's Euler model at a
            # sample time longer than the engine's friction time constant): one line naming the field
            assert "\n" not in str(exc) and exc.field, str(exc)
            return
    assert res.status in STATUSES or res.status.startswith("failed: "), res.status
    if not (res.status.startswith("failed") or res.status == "event_budget"):
        for c in STATE_COLUMNS:
            assert np.all(np.isfinite(res.trajectory[c].to_numpy())), (c, res.status)
        for k, v in res.metrics.to_dict().items():
            assert v is None or math.isfinite(v), (k, v)


def test_a_controller_refuses_a_sample_time_its_design_model_cannot_represent():
    """The engine's friction time constant J_e / b_e (10 ms) below the 0.1 s sample: the MPCs' Euler design model
    (paper eq. (11)) has its engine pole at 1 - b_e T_s / J_e = -9; the MPCs refuse with one line, exit 2."""
    sets = ["--set", "engine.J_e_kg_m2=0.01", "--set", "engine.b_e_Nms_rad=1.0", "--set", "controller.N_p=10",
            "--set", "sim.sample_time_s=0.1", "--set", "sim.duration_s=0.2"]
    for controller in ("paper-mpc", "constrained-mpc", "offset-free-mpc"):
        check_input_error(invoke("run", "--controller", controller, *sets), ("sim.sample_time_s",))
    check_run_output(invoke("run", "--controller", "baseline", "--format", "json", *sets))


# ----------------------------------------------------------------------------- experiment files


@st.composite
def experiment_files(draw) -> bytes:
    name = draw(st.one_of(st.from_regex(r"[A-Za-z0-9][A-Za-z0-9_-]{0,20}", fullmatch=True), NAME_BAD))
    parts = [f"name = {toml_literal(name)}"]
    if draw(st.booleans()):
        scen = draw(st.one_of(st.sampled_from(SHIPPED), st.text(max_size=12), st.integers()))
        parts.append(f"scenario = {toml_literal(scen)}")
    if draw(st.booleans()):
        ctrl = draw(st.lists(st.sampled_from([*CONTROLLERS, "pid", ""]), max_size=3))
        parts.append(f"controllers = {toml_literal(ctrl)}")
    if draw(st.booleans()):
        parts.append(f"label = {toml_literal(draw(st.one_of(st.just('{value:g}'), st.text(max_size=15))))}")
    if draw(st.booleans()):
        key = draw(st.sampled_from(NUMERIC + ["x.y"]))
        vals = draw(st.lists(st.one_of(valid_value(SPECS[key]) if key in SPECS else st.floats(), HUGE_INTS,
                                       st.text(max_size=3)), max_size=3))
        parts.append(f"[vary]\n{json.dumps(key)} = {toml_literal(vals)}")
    if draw(st.booleans()):
        kind = draw(st.one_of(st.sampled_from(["jerk", "speeds"]), st.integers(), st.lists(st.integers(), max_size=2)))
        parts.append(f"[[figure]]\nkind = {toml_literal(kind)}")
    text = "\n".join(parts).encode()
    if draw(st.integers(0, 5)) == 0:
        cut = draw(st.integers(0, len(text)))
        text = text[:cut] + draw(st.sampled_from([b"\xff", b"[[", b"=", b'"'])) + text[cut:]
    return text


@profile(default=150)
@given(text=experiment_files())
def test_experiment_files_load_or_raise_one_line(text):
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "exp.toml"
        p.write_bytes(text)
        try:
            exp = load_experiment(p)
        except ScenarioError as exc:
            assert "\n" not in str(exc) and str(exc).startswith("experiment"), str(exc)
        else:
            assert exp.n_variants >= 1 and all(isinstance(s, str) for s in exp.labels)


# ----------------------------------------------------------------------------- sweep files


@st.composite
def sweep_data(draw) -> dict[str, Any]:
    """A small sweep file as a dict: mostly well formed, with scenario-layer values that may be bad."""
    data: dict[str, Any] = {}
    if draw(st.booleans()):
        data["scenario"] = draw(st.one_of(st.sampled_from(SHIPPED), st.sampled_from(["nope", "../x", "x.toml"]),
                                          st.integers()))
    if draw(st.booleans()):
        data["controller"] = draw(st.one_of(st.sampled_from(CONTROLLERS), st.text(max_size=6)))
    fixed: dict[str, Any] = {"sim.duration_s": 0.1}
    if draw(st.booleans()):
        key = draw(st.sampled_from(sorted(SPECS)))
        fixed[key] = draw(st.one_of(valid_value(SPECS[key]), invalid_value(SPECS[key])))
    data["set"] = fixed
    key = draw(st.sampled_from([k for k in NUMERIC if not SPECS[k].structural] + ["sim.sample_time_s", "x.y"]))
    spec = SPECS.get(key)
    finite = st.floats(-1e6, 1e6, allow_nan=False)
    values = st.lists(valid_value(spec) if spec is not None else finite, min_size=1, max_size=2, unique=True)
    if spec is not None and draw(st.integers(0, 3)) == 0:
        values = st.lists(st.one_of(valid_value(spec), finite), min_size=1, max_size=2, unique=True)
    if draw(st.booleans()):
        data["grid"] = {key: draw(values)}
    else:
        lo = draw(finite)
        data["monte_carlo"] = {"n": draw(st.integers(1, 3)), "seed": draw(st.integers(0, 2**31)),
                               key: {"uniform": [lo, lo + draw(st.floats(1e-6, 1e3))]}}
    return data


@profile(default=150)
@given(data=sweep_data())
def test_sweep_specs_parse_or_raise_one_line(data):
    try:
        sp = parse_spec(data)
    except ScenarioError as exc:
        assert "\n" not in str(exc)
    else:
        assert sp.size >= 1


@profile(default=25)
@given(data=sweep_data())
def test_sweep_files_run_or_exit_2_with_one_line(data):
    text = "\n".join(f"{k} = {toml_literal(v)}" for k, v in data.items() if not isinstance(v, dict))
    for k, v in data.items():
        if isinstance(v, dict):
            text += f"\n[{k}]\n" + "\n".join(f"{json.dumps(kk)} = {toml_literal(vv)}" for kk, vv in v.items())
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "sweep.toml"
        p.write_text(text + "\n", encoding="utf-8")
        res = invoke("sweep", str(p), "--out", str(Path(tmp) / "out"), "--no-progress", "--chunk", "4")
        assert res.exception is None or isinstance(res.exception, SystemExit), (text, repr(res.exception))
        assert "Traceback" not in res.stdout + res.stderr, text
        if res.exit_code != 0:
            assert res.exit_code == 2, (text, res.stderr)
            lines = res.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("error: "), (text, res.stderr)
