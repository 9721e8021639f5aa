"""The compiled core: built from this checkout's C sources, structs seen from Python as the C defines them."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from modeshift import native
from modeshift.metrics import EXTENDED_KEYS, METRIC_KEYS
from modeshift.metrics.stream import RESULT_DTYPE, STATE_DTYPE
from modeshift.plant.layout import OUT_DTYPE, PARAMS_DTYPE
from modeshift.plant.layout import STATE_DTYPE as PLANT_STATE_DTYPE

ROOT = Path(__file__).resolve().parents[1]
CSRC = ROOT / "src" / "modeshift" / "csrc"


def _build_script():
    spec = importlib.util.spec_from_file_location("build_core_under_test", CSRC / "build_core.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize(("cname", "dtype"), [
    ("ms_plant_params", PARAMS_DTYPE), ("ms_plant_state", PLANT_STATE_DTYPE), ("ms_plant_out", OUT_DTYPE),
    ("ms_metrics_state", STATE_DTYPE), ("ms_metrics_result", RESULT_DTYPE),
])
def test_every_struct_is_the_c_definition(cname, dtype):
    ffi = native.ffi
    assert dtype.itemsize == ffi.sizeof(cname)
    fields = ffi.typeof(cname).fields
    assert list(dtype.names) == [n for n, _ in fields]
    for name, f in fields:
        assert dtype.fields[name][1] == f.offset == ffi.offsetof(cname, name)
        assert dtype.fields[name][0].itemsize == ffi.sizeof(f.type)


def test_a_record_written_in_python_is_read_by_the_c():
    p = np.zeros(1, PARAMS_DTYPE)
    s = np.zeros(1, PLANT_STATE_DTYPE)
    p["wheel_radius_m"], p["gear_ratio"] = 0.3, 5.0
    s["omega_m_rad_s"] = 100.0
    v = native.lib.ms_vehicle_speed(native.ffi.from_buffer("ms_plant_params *", p),
                                    native.ffi.from_buffer("ms_plant_state *", s))
    assert v == 100.0 * (0.3 / 5.0)


def test_metric_results_are_named_as_the_metric_keys():
    assert set(METRIC_KEYS) | (set(EXTENDED_KEYS) - {"engine_stalled", "qp_fallbacks"}) == set(RESULT_DTYPE.names)


def test_the_module_was_built_from_these_sources_and_a_changed_source_is_noticed(tmp_path):
    built = native.ffi.string(native.lib.ms_sources_digest()).decode()
    assert built == _build_script().sources_digest()
    # a copy of the sources with one changed operation has another digest: importing would refuse the module
    copy = tmp_path / "csrc"
    shutil.copytree(CSRC, copy, ignore=shutil.ignore_patterns("__pycache__"))
    rigid = copy / "plant" / "rigid.c"
    rigid.write_text(rigid.read_text().replace("0.5 * h", "0.25 * h", 1))
    with pytest.raises(native.StaleCoreError, match="rebuild it"):
        native.check_sources(built, copy / "build_core.py")
    native.check_sources(built, CSRC / "build_core.py")  # this checkout's own sources pass


def test_the_c_is_compiled_without_contraction_or_fast_math():
    flags = _build_script().CFLAGS
    assert "-ffp-contract=off" in flags and "-ffast-math" not in flags


def test_the_built_module_is_not_tracked_by_git():
    so = Path(native._core.__file__)
    r = subprocess.run(["git", "check-ignore", "-q", str(so)], cwd=ROOT, capture_output=True)
    if r.returncode == 128:
        pytest.skip("not a git checkout")
    assert r.returncode == 0, f"{so.name} is not ignored"


def test_importing_the_package_compiles_no_c():
    # a fresh interpreter imports modeshift with no C compiler reachable: the core was built at install
    code = ("import os; os.environ['PATH'] = ''; os.environ['CC'] = '/nonexistent'; "
            "import modeshift.native, modeshift.plant; print('ok')")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]
