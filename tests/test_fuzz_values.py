"""Property-based fuzz of ``--set`` values and of physics: many valid values of a shipped scenario changed at once.

``--set`` items (valid values, invalid values and arbitrary text for every field and for unknown names) go through
``modeshift run`` in-process; valid physics (5 to 30 values changed at once) through ``load_scenario`` +
``simulate``, which ends with a status and finite states unless it failed.  The contracts and the profiles are
those of ``tests/test_fuzz.py`` (shared in ``tests/_fuzz_inputs.py``).
"""

from __future__ import annotations

import importlib.util
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import modeshift
from modeshift.errors import InputError
from modeshift.scenario import load_scenario
from modeshift.simulate import STATUSES

_spec = importlib.util.spec_from_file_location("_fuzz_inputs", Path(__file__).with_name("_fuzz_inputs.py"))
fz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fz)  # the generators and contracts the fuzz modules share
SPECS, SHIPPED, CONTROLLERS = fz.SPECS, fz.SHIPPED, fz.CONTROLLERS
profile, toml_literal = fz.profile, fz.toml_literal
valid_value, invalid_value, valid_changes, invoke = fz.valid_value, fz.invalid_value, fz.valid_changes, fz.invoke
check_input_error, check_run_output = fz.check_input_error, fz.check_run_output
STATE_COLUMNS = ("omega_m_rad_s", "omega_e_rad_s", "T_m_Nm", "T_c_Nm", "T_e_Nm", "v_m_s", "a_m_s2")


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
