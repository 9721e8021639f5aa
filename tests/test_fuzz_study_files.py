"""Property-based fuzz of experiment files and sweep files: they load, parse or run, or refuse with one line.

An experiment file loads or raises one line starting ``experiment``; a sweep file parses or raises one line, and
``modeshift sweep`` on it gives no traceback (exit code 2 and one line, or the sweep finishes).  The profiles are
those of ``tests/test_fuzz.py`` (shared in ``tests/_fuzz_inputs.py``).
"""

from __future__ import annotations

import importlib.util
import json
import tempfile
from pathlib import Path
from typing import Any

from hypothesis import given
from hypothesis import strategies as st

from modeshift.experiments import load_experiment
from modeshift.scenario import ScenarioError
from modeshift.sweep import parse_spec

_spec = importlib.util.spec_from_file_location("_fuzz_inputs", Path(__file__).with_name("_fuzz_inputs.py"))
fz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fz)  # the generators and contracts the fuzz modules share
SPECS, NUMERIC, SHIPPED, CONTROLLERS = fz.SPECS, fz.NUMERIC, fz.SHIPPED, fz.CONTROLLERS
HUGE_INTS, NAME_BAD, profile, toml_literal, invoke = fz.HUGE_INTS, fz.NAME_BAD, fz.profile, fz.toml_literal, fz.invoke
valid_value, invalid_value = fz.valid_value, fz.invalid_value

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
