"""The FMU under masters that step as FMI tools do (OMSimulator's variable steps, fmpy's defaults, a master
that frees its strings), with hostile inputs and steps, and its sources rebuilt by another tool."""

import math
import shutil
import subprocess
import types
import zipfile

import numpy as np
import pytest
from typer.testing import CliRunner

import modeshift
from modeshift.cli.app import app
from modeshift.export.cbuild import CController, build_shared, command_from_output, find_compiler
from modeshift.export.codegen import generate_controller
from modeshift.export.fmu import VR_IN, VR_LOCK, VR_MODE, VR_OUT, build_fmu, fmi_headers
from modeshift.export.verify import lockstep

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

CC = find_compiler()
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc/gcc) on this machine")

TINY_S = 9.3e-15  # OMSimulator's last step of a 2.5 s run at 10 ms


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    cache = {}

    def get(scenario, controller):
        if (scenario, controller) not in cache:
            sc = modeshift.load_scenario(scenario)
            cache[scenario, controller] = (sc, build_fmu(sc, controller, tmp_path_factory.mktemp("fmu")))
        return cache[scenario, controller]

    return get


def _slave(path, tmp_path, name="master"):
    md = read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), str(tmp_path / "x")),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    return md, fmu


def _outputs(f):
    out = dict(zip(VR_OUT, f.getReal(list(VR_OUT.values())), strict=True))
    engine_on, lock = f.getBoolean([31, VR_LOCK])
    o = types.SimpleNamespace(**out, mode=f.getInteger([VR_MODE])[0], engine_on=engine_on, lock_armed=lock)
    if o.omega_ref_rad_s == 0.0:
        o.omega_ref_rad_s = float("nan")
    return o


def _key(o):
    """The outputs as a comparable tuple (NaN as None)."""
    return tuple(None if isinstance(v, float) and math.isnan(v) else v for v in vars(o).values())


class OmsLikeMaster:
    """Steps an FMU the way OMSimulator does: the communication time accumulated in floating point (t += h), its
    points off the sample instants by rounding (9.3e-15 s before or after them), steps that split a sample
    (halves, quarters, 0.3/0.7), inputs set and outputs read at every communication point."""

    FRACTIONS = ([1.0], [0.25, 0.25, 0.25, 0.25], [0.3, 0.7], [0.5, 0.5], [1.0], [0.1, 0.9])
    OFFSETS = (0.0, -TINY_S, TINY_S, 0.0, -TINY_S, TINY_S, -TINY_S)

    def __init__(self, fmu, Ts):
        self.f, self.Ts, self.t, self.k = fmu, Ts, 0.0, 0

    def reset(self, seed=None):
        self.f.setupExperiment(startTime=0.0)
        self.f.enterInitializationMode()
        self.f.exitInitializationMode()
        self.t, self.k = 0.0, 0

    def step(self, meas):
        f = self.f
        u = [float(meas.omega_m_rad_s[0]), float(meas.omega_e_rad_s[0]), float(meas.T_dem_Nm[0])]
        target = (self.k + 1) * self.Ts + self.OFFSETS[self.k % len(self.OFFSETS)]
        span = target - self.t
        first = None
        fractions = self.FRACTIONS[self.k % len(self.FRACTIONS)]
        for i, fr in enumerate(fractions):
            h = target - self.t if i == len(fractions) - 1 else fr * span
            f.setReal(list(VR_IN.values()), u)  # the held measurement at every communication point
            o = _outputs(f)
            first = first or o
            assert _key(o) == _key(first)  # one command over the whole sample
            f.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
            self.t += h
        self.k += 1
        return command_from_output(first)


@pytest.mark.parametrize("scenario,controller", [("paper-2014", "paper-mpc"), ("realistic", "lurch-free"),
                                                 ("paper-2014", "baseline")])
def test_omsimulator_style_stepping_gives_the_simulations_commands(fmus, tmp_path, scenario, controller):
    """Variable steps, steps smaller than T_s, tiny remainders and a drifting communication time: one sample per
    sample instant, aligned to the communication point, and the commands of the simulation bit for bit."""
    sc, b = fmus(scenario, controller)
    md, f = _slave(b.path, tmp_path)
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    master = OmsLikeMaster(f, float(md.defaultExperiment.stepSize))
    try:
        res = lockstep(sc, controller, master)
        last = _outputs(f)
        assert abs(master.t - res.t_s.size * sc.sim.sample_time_s) < 1e-13
        f.setReal(list(VR_IN.values()), list(res.measurement[-1]))
        f.doStep(currentCommunicationPoint=master.t, communicationStepSize=TINY_S)  # a remainder to the stop time
        assert _key(_outputs(f)) == _key(last)  # it ran no sample
        f.doStep(currentCommunicationPoint=master.t + TINY_S, communicationStepSize=sc.sim.sample_time_s)
    finally:
        f.terminate()
        f.freeInstance()
    assert np.array_equal(res.deployed, res.python, equal_nan=True)
    np.testing.assert_array_equal(res.mode_deployed, res.mode_python)


def _c_commands(sc, controller, tmp_path, inputs):
    """T_e of the compiled controller after each sample for a sequence of (w_m, w_e, T_dem)."""
    code = generate_controller(sc, controller)
    code.write(tmp_path / "c")
    cc = CController(code, build_shared(code, tmp_path / "c"))
    return np.array([cc.step_raw(*u).T_e_Nm for u in inputs])


@pytest.mark.parametrize("stop_s,h_s", [(10.0, 0.01), (10.0, 0.001), (10.0, 0.16), (10.0, 0.037), (None, 0.01)])
def test_long_runs_with_any_step_run_one_sample_per_instant(fmus, tmp_path, stop_s, h_s):
    """stopTime 10 s (and the default experiment), steps of T_s, T_s/10, 16 T_s (fmpy's default at 100 s) and a
    step unrelated to T_s, the time accumulated as OMSimulator does and a final remainder step to the stop time:
    every call succeeds, and the FMU has run exactly one sample per instant k T_s < stop (the baseline's engine
    ramp T_e = T_e0 + 30 tau counts them), with the inputs held over each communication step."""
    sc, b = fmus("paper-2014", "baseline")
    md, f = _slave(b.path, tmp_path)
    Ts = float(md.defaultExperiment.stepSize)
    stop = float(md.defaultExperiment.stopTime) if stop_s is None else stop_s
    f.setupExperiment(startTime=0.0, stopTime=stop)
    f.enterInitializationMode()
    f.exitInitializationMode()
    t, n_steps = 0.0, 0
    held = []  # the inputs in force at each sample instant
    while t < stop:  # to the stop time exactly: a final remainder of about 1e-13 s after the rounded steps
        h = min(h_s, stop - t)
        u = [140.0 + 0.01 * n_steps, 100.0, 50.0]  # above the switch speed: the transition runs, slip stays
        f.setReal(list(VR_IN.values()), u)
        k0 = math.ceil((t - 1e-6 * Ts) / Ts)
        while k0 * Ts < t + h - 1e-6 * Ts:
            if len(held) == k0:
                held.append(u)
            k0 += 1
        f.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
        n_steps += 1
    T_e = f.getReal([VR_OUT["T_e_Nm"]])[0]
    f.terminate()
    f.freeInstance()
    n = round(stop / Ts)
    assert len(held) == n
    ref = _c_commands(sc, "baseline", tmp_path, held)
    assert T_e == ref[-1]
    assert ref[-1] != ref[-2]  # one sample more or less would show


def test_steps_that_do_not_continue_or_are_not_finite_are_refused_and_change_nothing(fmus, tmp_path):
    """h = NaN, inf, 0, negative, a NaN or repeated communication point: fmi2Error, and the run goes on as if
    they had not been issued."""
    sc, b = fmus("paper-2014", "paper-mpc")
    md, f = _slave(b.path, tmp_path)
    Ts = float(md.defaultExperiment.stepSize)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    seq = []
    for k in range(40):
        f.setReal(list(VR_IN.values()), [140.0, 60.0 + k, 50.0])
        if k == 10:
            for t, h in ((k * Ts, math.nan), (k * Ts, math.inf), (k * Ts, 0.0), (k * Ts, -Ts), (math.nan, Ts),
                         ((k - 1) * Ts, Ts), ((k + 1) * Ts, Ts)):
                with pytest.raises(FMICallException):
                    f.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        f.doStep(currentCommunicationPoint=k * Ts, communicationStepSize=Ts)
        seq.append(f.getReal(list(VR_OUT.values())))
    f.terminate()
    f.freeInstance()
    code = generate_controller(sc, "paper-mpc")
    code.write(tmp_path / "c")
    cc = CController(code, build_shared(code, tmp_path / "c"))
    ref = [cc.step_raw(140.0, 60.0 + k, 50.0).T_m_Nm for k in range(40)]
    np.testing.assert_array_equal(np.array(seq)[:, 0], ref)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e5])
@pytest.mark.parametrize("vr", ["omega_m_rad_s", "omega_e_rad_s", "T_dem_Nm"])
def test_nonfinite_or_absurd_inputs_are_refused_without_corrupting_the_state(fmus, tmp_path, bad, vr):
    """One bad sample: fmi2Error from fmi2SetReal, the value is not taken, and every later command is the one of
    a run that never saw it (finite, equal); the shipped ms_step returns MS_STEP_REJECTED and changes nothing."""
    sc, b = fmus("paper-2014", "paper-mpc")
    if vr == "T_dem_Nm" and bad == 1e5:
        bad = 1e6  # 1e5 N m is the demand's bound itself
    md, f = _slave(b.path, tmp_path)
    Ts = float(md.defaultExperiment.stepSize)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    got = []
    for k in range(60):
        u = [140.0, 60.0 + k, 50.0]
        f.setReal(list(VR_IN.values()), u)
        if k == 20:
            with pytest.raises(FMICallException):
                f.setReal([VR_IN[vr]], [bad])
            assert f.getReal([VR_IN[vr]])[0] == u[list(VR_IN).index(vr)]
        f.doStep(currentCommunicationPoint=k * Ts, communicationStepSize=Ts)
        got.append(f.getReal(list(VR_OUT.values())[:3]))
    f.terminate()
    f.freeInstance()
    code = generate_controller(sc, "paper-mpc")
    code.write(tmp_path / "c")
    cc = CController(code, build_shared(code, tmp_path / "c"))
    ref = []
    for k in range(60):
        u = [140.0, 60.0 + k, 50.0]
        if k == 20:
            v = list(u)
            v[list(VR_IN).index(vr)] = bad
            before = [cc.out.T_m_Nm, cc.out.T_c_Nm, cc.out.T_e_Nm]
            o = cc.step_raw(*v)
            assert cc.rc == 1  # MS_STEP_REJECTED: the previous command stands
            assert [o.T_m_Nm, o.T_c_Nm, o.T_e_Nm] == before
        o = cc.step_raw(*u)
        assert cc.rc == 0
        ref.append([o.T_m_Nm, o.T_c_Nm, o.T_e_Nm])
    assert np.all(np.isfinite(got))
    np.testing.assert_array_equal(got, ref)
    clean = CController(code, build_shared(code, tmp_path / "c"))
    np.testing.assert_array_equal(ref, [[(o := clean.step_raw(140.0, 60.0 + k, 50.0)).T_m_Nm, o.T_c_Nm, o.T_e_Nm]
                                        for k in range(60)])


def test_outputs_hold_their_initial_values_in_initialization_mode(fmus, tmp_path):
    """The outputs (initial unknowns) read in Initialization Mode are the first sample's command for the inputs
    and parameters set so far, not 0 and mode 1."""
    sc, b = fmus("paper-2014", "baseline")
    md, f = _slave(b.path, tmp_path)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal(list(VR_IN.values()), [140.0, 100.0, 50.0])  # above the switch speed: mode 3 at once
    init = _outputs(f)
    f.exitInitializationMode()
    first = _outputs(f)
    f.terminate()
    f.freeInstance()
    assert init.mode == first.mode == 3 and init.T_m_Nm == first.T_m_Nm == 50.0
    assert _key(init) == _key(first)


MASTER_C = r"""
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status st, fmi2String cat,
                   fmi2String msg, ...)
{
    (void)env; (void)st; (void)cat; (void)msg;
    fprintf(stderr, "[%s] logged\n", name);  /* reads the name the FMU passes back */
}

int main(void)
{
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    char *name = malloc(32);
    fmi2Component c;
    fmi2ValueReference vr = 0;
    fmi2Real bad = 0.0 / 0.0, one = 140.0;
    strcpy(name, "freed-by-the-master");
    c = fmi2Instantiate(name, fmi2CoSimulation, GUID, "", &cb, fmi2False, fmi2True);
    free(name);  /* the master's string is gone: the FMU must have its own copy */
    if (!c) return 3;
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    fmi2ExitInitializationMode(c);
    fmi2SetReal(c, &vr, 1, &one);
    fmi2SetReal(c, &vr, 1, &bad);          /* refused (logged) */
    fmi2DoStep(c, 0.0, -1.0, fmi2True);    /* refused (logged) */
    {
        /* steps of every kind under the sanitizers: fractions, multiples and remainders of T_s */
        static const double hs[] = {1.0e-2, 2.5e-3, 9.3e-15, 3.0e-2, 7.0e-3};
        fmi2ValueReference in[3] = {0, 1, 2};
        fmi2ValueReference out[3] = {10, 11, 12};
        fmi2Real u[3], y[3], t = 0.0;
        int k;
        for (k = 0; k < 400; ++k) {
            u[0] = 140.0;
            u[1] = 60.0 + 0.2 * k;
            u[2] = 50.0;
            if (fmi2SetReal(c, in, 3, u) != fmi2OK || fmi2GetReal(c, out, 3, y) != fmi2OK) return 4;
            if (!(y[0] == y[0] && y[1] == y[1] && y[2] == y[2])) return 5;
            if (fmi2DoStep(c, t, hs[k % 5], fmi2True) != fmi2OK) return 6;
            t += hs[k % 5];
        }
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    printf("done\n");
    return 0;
}
"""


def test_instance_name_is_copied_asan_master(fmus, tmp_path):
    """A C master of our own frees its instanceName right after fmi2Instantiate; built with the FMU's sources
    under AddressSanitizer (and UBSan), every later logger call must read the FMU's own copy (no
    heap-use-after-free), and 400 steps of every size run clean."""
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    sc, b = fmus("paper-2014", "paper-mpc")
    src = tmp_path / "fmu"
    with zipfile.ZipFile(b.path) as zf:
        zf.extractall(src)
    guid = read_model_description(str(b.path)).guid
    (tmp_path / "master.c").write_text(MASTER_C.replace("GUID", '"' + guid + '"', 1)
                                       .replace("GUID,", '"' + guid + '",'))
    listed = read_model_description(str(b.path)).buildConfigurations[0].sourceFileSets[0].sourceFiles
    sources = [str(src / "sources" / n) for n in listed]
    exe = tmp_path / "master"
    build = subprocess.run(["gcc", "-std=c99", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                            "-fno-omit-frame-pointer",
                            f"-I{src / 'sources'}", f"-I{fmi_headers()}", str(tmp_path / "master.c"), *sources,
                            "-lm", "-o", str(exe)], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, env={"ASAN_OPTIONS": "detect_leaks=0"})
    assert "heap-use-after-free" not in run.stderr
    assert run.returncode == 0 and "done" in run.stdout, run.stderr
    assert "[freed-by-the-master] logged" in run.stderr


@pytest.mark.parametrize("controller", ["paper-mpc", "constrained-mpc"])
def test_sources_rebuild_with_fmpy_and_simulate_with_defaults(fmus, tmp_path, controller):
    """<SourceFiles> lists sources/: fmpy.build.build_platform_binary compiles a binary from them alone (OSQP's
    generated solver too), and fmpy.simulate_fmu runs the rebuilt FMU with its default experiment and with
    stop_time=100 (its default output interval is then 16 T_s)."""
    if shutil.which("cmake") is None:
        pytest.skip("no cmake")
    from fmpy.build import build_platform_binary

    sc, b = fmus("realistic" if controller == "constrained-mpc" else "paper-2014", controller)
    unz = tmp_path / "unz"
    with zipfile.ZipFile(b.path) as zf:
        zf.extractall(unz)
    md = read_model_description(str(b.path))
    listed = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert set(listed) <= {p.name for p in (unz / "sources").glob("*.c")}
    assert "ms_unity.c" in listed and "fmu_wrapper.c" in listed and "ms_controller.c" not in listed  # included
    shutil.rmtree(unz / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unz, tmp_path / "build")
    assert any((unz / "binaries").rglob("*.so")) or any((unz / "binaries").rglob("*.dylib"))
    default = fmpy.simulate_fmu(str(unz))
    long = fmpy.simulate_fmu(str(unz), stop_time=100)
    shipped = fmpy.simulate_fmu(str(b.path), stop_time=100)  # the binary modeshift built, the same defaults
    for res in (default, long, shipped):
        for name in ("T_m_Nm", "T_c_Nm", "T_e_Nm"):
            assert np.all(np.isfinite(res[name]))
    assert long["time"][-1] == 100.0


def test_descriptions_keep_their_text_in_the_fmu_and_the_header(fmus, tmp_path):
    """Field docs reach modelDescription.xml (XML-escaped) and ms_config.h (comment-safe) whole: no mangled
    "->", apostrophes or bars, and not cut short."""
    from modeshift.scenario.fields import SPECS

    sc, b = fmus("paper-2014", "paper-mpc")
    md = read_model_description(str(b.path))
    desc = {v.name: v.description for v in md.modelVariables}
    assert desc["supervisor.v_switch_kmh"] == SPECS["supervisor.v_switch_kmh"].doc
    assert "(mode 1 -> 2)" in desc["supervisor.v_switch_kmh"]
    assert desc["supervisor.arm_lockup"] == SPECS["supervisor.arm_lockup"].doc
    assert "the MPC's own clutch torque achieved" in desc["supervisor.arm_lockup"]
    assert desc["supervisor.lock_tol_rad_s"] == SPECS["supervisor.lock_tol_rad_s"].doc
    with zipfile.ZipFile(b.path) as zf:
        header = zf.read("sources/ms_config.h").decode()
    for key in ("supervisor.v_switch_kmh", "supervisor.arm_lockup", "supervisor.lock_tol_rad_s"):
        assert SPECS[key].doc in header


def test_a_failing_compiler_is_one_line_and_exit_2(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "false")
    res = CliRunner().invoke(app, ["fmu", "--controller", "paper-mpc", "--scenario", "paper-2014", "--out",
                                   str(tmp_path / "out")])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "false" in lines[0] and ".c" in lines[0], res.output
    assert not list((tmp_path / "out").glob("*.fmu")) if (tmp_path / "out").exists() else True
