"""Hostile inputs the toolkit must refuse in one line, or survive with a correct result: far start times of the
FMU, NaN where a range is required, empty or out-of-range arrays in the metrics functions."""

import math

import numpy as np
import pytest

import modeshift
from modeshift.errors import InputError
from modeshift.export.cbuild import find_compiler
from modeshift.export.fmu import VR_IN, VR_MODE, VR_OUT, build_fmu
from modeshift.metrics import compute_metrics, extended_metrics
from modeshift.validate import check_array

CC = find_compiler()


def _one_line(exc, *words):
    msg = str(exc.value)
    assert "\n" not in msg, msg
    for w in words:
        assert w in msg, (w, msg)


# ---- the FMU far from t = 0 ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_fmu(tmp_path_factory):
    if CC is None:
        pytest.skip("no C compiler (cc/gcc) on this machine")
    pytest.importorskip("fmpy")
    sc = modeshift.load_scenario("paper-2014")
    return build_fmu(sc, "paper-mpc", tmp_path_factory.mktemp("fmu")).path


def _fmu_run(path, tmp_path, t0, n=120):
    """Commands of a transition stepped one sample at a time from ``t0`` (time accumulated as masters do)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), str(tmp_path / f"x{t0!r}")),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="far")
    f.instantiate()
    Ts = float(md.defaultExperiment.stepSize)
    try:
        f.setupExperiment(startTime=t0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        out, t = [], t0
        for k in range(n):
            w = 100.0 + 0.1 * k
            f.setReal(list(VR_IN.values()), [w, 0.0 if k < 20 else min(w, 5.0 * (k - 20)), 80.0])
            f.setBoolean([30], [k >= 5])
            f.doStep(currentCommunicationPoint=t, communicationStepSize=Ts)
            t += Ts
            out.append([*f.getReal(list(VR_OUT.values())), f.getInteger([VR_MODE])[0]])
        f.terminate()
        return np.array(out)
    finally:
        f.freeInstance()


def test_fmu_started_far_from_zero_runs_as_from_zero_or_refuses(paper_fmu, tmp_path):
    """Started at a time where a double no longer resolves the sample instants (1e15 s: its spacing is 0.125 s),
    the FMU ran no sample and returned mode 0 and zero torques with fmi2OK; at 1e12 s its commands drifted. It
    refuses such a start time with fmi2Error, and a start time inside its range gives the commands of t0 = 0."""
    from fmpy.fmi1 import FMICallException

    ref = _fmu_run(paper_fmu, tmp_path, 0.0)
    assert set(ref[:, -1]) == {1.0, 2.0, 3.0, 4.0}
    np.testing.assert_array_equal(_fmu_run(paper_fmu, tmp_path, -1.0e5), ref)
    for t0 in (1e12, 1e15, -1e300):
        with pytest.raises(FMICallException):
            _fmu_run(paper_fmu, tmp_path, t0)
