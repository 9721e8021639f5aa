"""Figures the documentation states, computed again from the code: a stale figure fails here."""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import pytest

import modeshift
from modeshift.cycle.traces import SPEED_UNITS, parse_trace_csv
from modeshift.errors import InputError
from modeshift.scenario import list_scenarios

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def test_cycles_md_states_the_locked_engine_speed_at_hybrid_min_kmh():
    text = (DOCS / "cycles.md").read_text(encoding="utf-8")
    line = next(x for x in text.splitlines() if x.startswith("| `cycle.hybrid_min_kmh`"))
    m = re.search(r"(\d+) r/min .*?(\d+(?:\.\d+)?) times the (\d+) r/min idle", line)
    assert m, line
    f = modeshift.load_scenario("cycle-car").to_flat()
    v_m_s = f["cycle.hybrid_min_kmh"] / 3.6
    rpm = v_m_s / f["vehicle.wheel_radius_m"] * f["driveline.gear_ratio"] * 60 / (2 * math.pi)
    assert int(m.group(1)) == round(rpm)
    assert float(m.group(2)) == round(rpm / f["engine.idle_rpm"], 2)
    assert float(m.group(3)) == f["engine.idle_rpm"]


def _sizeof(controller: str, tmp_path: Path) -> int:
    from modeshift.export.cbuild import find_compiler
    from modeshift.export.codegen import generate_controller

    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler")
    code = generate_controller(modeshift.load_scenario("paper-2014"), controller)
    out = tmp_path / controller
    code.write(out)
    (out / "sz.c").write_text('#include <stdio.h>\n#include "ms_controller.h"\n'
                              'int main(void) { printf("%zu\\n", sizeof(ms_controller)); return 0; }\n')
    exe = out / "sz"
    subprocess.run([cc, "-std=c99", "-O2", f"-I{out}", str(out / "sz.c"), "-o", str(exe)], check=True,
                   capture_output=True, timeout=120)
    return int(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout)


@pytest.mark.parametrize("controller", ["baseline", "paper-mpc"])
def test_deploy_md_states_the_sizeof_the_generated_controller_has(controller, tmp_path):
    text = (DOCS / "deploy.md").read_text(encoding="utf-8")
    m = re.search(rf"^\| {re.escape(controller)} \| (\d+) B", text, re.M)
    assert m, f"deploy.md: no sizeof row for {controller}"
    assert int(m.group(1)) == _sizeof(controller, tmp_path)


def test_readme_layout_lists_every_shipped_scenario():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"src/modeshift/scenarios/\s+shipped scenarios \(([^)]*)\)", text)
    assert m
    assert sorted(s.strip() for s in m.group(1).split(",")) == list_scenarios()


@pytest.mark.parametrize("text", ["", "# only a comment\n"])
def test_a_trace_without_header_names_every_speed_column(text):
    with pytest.raises(InputError) as e:
        parse_trace_csv(text, "my-trace.csv")
    for name in ("t_s", *SPEED_UNITS):
        assert name in str(e.value), name


def test_a_missing_trace_names_every_speed_column(tmp_path):
    from modeshift.cycle.traces import load_trace

    with pytest.raises(InputError) as e:
        load_trace(str(tmp_path / "nowhere.csv"))
    for name in ("t_s", *SPEED_UNITS):
        assert name in str(e.value), name


def test_the_shipped_trace_template_loads(tmp_path):
    from modeshift.cycle.traces import load_trace

    tr = load_trace(str(DOCS / "examples" / "my-trace.csv"))
    assert tr.duration_s > 30 and tr.v_m_s.max() > 50 / 3.6  # long and fast enough for a hybrid transition


def test_install_and_test_times_are_stated_in_one_place():
    for path in (ROOT / "README.md", ROOT / "Makefile"):
        text = path.read_text(encoding="utf-8")
        assert not re.search(r"about (a|one|two|\d+) minutes?", text.split("## Use")[0]), path
        assert "see docs/testing.md" in text, path
    assert not re.search(r"make test` runs the whole suite \(about", (DOCS / "testing.md").read_text())
