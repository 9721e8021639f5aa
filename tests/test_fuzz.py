"""Property-based fuzz of scenario files: valid files run, invalid ones are one line and exit code 2.

The fuzz of every input path is three modules: scenario files (this one), ``--set`` values and physics
(``tests/test_fuzz_values.py``), experiment and sweep files (``tests/test_fuzz_study_files.py``); what they
share is ``tests/_fuzz_inputs.py``.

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

    MODESHIFT_FUZZ_EXAMPLES=5000 .venv/bin/python -m pytest -q tests/test_fuzz*.py

and ``MODESHIFT_FUZZ_SEED=<n>`` searches other inputs than the default (Hypothesis prints the failing example and
a ``@reproduce_failure`` blob).  ``docs/your-vehicle.md`` documents the rules the fuzz checks.
"""

from __future__ import annotations

import importlib.util
import os
import tempfile
import tomllib
from pathlib import Path
from typing import Any

from hypothesis import assume, given
from hypothesis import strategies as st

_spec = importlib.util.spec_from_file_location("_fuzz_inputs", Path(__file__).with_name("_fuzz_inputs.py"))
fz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fz)  # the generators and contracts the fuzz modules share
SPECS, NUMERIC, SHIPPED, CONTROLLERS = fz.SPECS, fz.NUMERIC, fz.SHIPPED, fz.CONTROLLERS
HUGE_INTS, NAME_BAD, profile, toml_literal = fz.HUGE_INTS, fz.NAME_BAD, fz.profile, fz.toml_literal
valid_changes, invalid_value, shipped_flat, invoke = fz.valid_changes, fz.invalid_value, fz.shipped_flat, fz.invoke
check_input_error, check_run_output = fz.check_input_error, fz.check_run_output

# ----------------------------------------------------------------------------- scenario files

NAME_OK = st.from_regex(r"[A-Za-z0-9]([A-Za-z0-9 ._-]{0,40}[A-Za-z0-9._-])?", fullmatch=True)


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
