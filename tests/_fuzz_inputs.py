"""What the fuzz modules share (``tests/test_fuzz*.py``): field values valid and invalid, their TOML text, a few
valid changes of a shipped scenario, the Hypothesis profile and the contracts of the command line's answers.

Loaded by each fuzz module from its file (``importlib``), as ``tests/test_plant_golden.py`` loads its recorder.
"""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from typing import Any

from hypothesis import HealthCheck, seed, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from modeshift.cli import app
from modeshift.control import STRATEGIES
from modeshift.scenario import FieldSpec, field_specs, list_scenarios, load_scenario
from modeshift.simulate import INCOMPLETE_STATUSES

SPECS: dict[str, FieldSpec] = field_specs()
NUMERIC = [k for k, s in SPECS.items() if s.numeric]
SHIPPED = list_scenarios()
CONTROLLERS = list(STRATEGIES)
CAPS = {"controller.N_p": 40, "controller.N_c": 8, "actuators.engine_delay_samples": 10}
"""Largest integers drawn for a run (the default profile's time budget)."""
SAMPLE_TIMES = (1e-4, 1e-3, 0.005, 0.01, 0.02, 0.05, 0.1)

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
