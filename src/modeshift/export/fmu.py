"""An FMI 2.0 co-simulation FMU of a whole controller, built from the generated C.

:func:`build_fmu` generates the controller (:func:`~.codegen.generate_controller`), adds an
FMI 2.0 wrapper (``fmu_wrapper.c``), compiles both for this platform with the system C
compiler against the FMI headers the installed ``fmpy`` package ships
(``fmpy/c-code``; they are not copied anywhere) and zips ``modelDescription.xml``,
``binaries/<platform>/<id><suffix>`` and ``sources/`` into ``<id>.fmu``.

Variables (value references in brackets):

* inputs: ``omega_m_rad_s`` [0], ``omega_e_rad_s`` [1] (measured speeds, rad/s),
  ``T_dem_Nm`` [2] (driver's demand, N m), ``transition_request`` [30] (Boolean, the host's
  energy manager asks for the transition);
* outputs: ``T_m_Nm`` [10], ``T_c_Nm`` [11], ``T_e_Nm`` [12] (the three torque commands, N m),
  ``omega_ref_rad_s`` [13] (reference model (27); 0 where it does not run),
  ``T_m_lock_Nm`` [14], ``T_c_lock_Nm`` [15], ``T_e_lock_Nm`` [16] (the armed lock-up commands;
  0 when not armed), ``mode`` [20] (Integer 1-4), ``engine_on`` [31], ``clutch_lock`` [32]
  (Boolean: the clutch lock command is armed for this sample);
* parameters (``fixed``, applied at the end of initialisation by ``ms_init``): the
  controller's tunable values (:class:`~.codegen.Tunable`), from [100] (Reals) and [200]
  (Booleans).

Timing: the FMU is a sampled controller of period ``T_s`` (``DefaultExperiment/stepSize``;
``canHandleVariableCommunicationStepSize = false``: ``fmi2DoStep`` refuses any other step).
Its outputs depend on its inputs at the same communication point: a host sets the
measurement at ``t_k``, reads the command (computed on first read; re-computed if the
inputs are set again at ``t_k``) and applies it over ``[t_k, t_k + T_s]``; ``fmi2DoStep``
then closes the sample (computing it first if the outputs were not read).  After
``fmi2DoStep(t_k, T_s)`` the outputs are that command until inputs are set at ``t_{k+1}``.
"""

from __future__ import annotations

import hashlib
import io
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ..fileio import make_dir, write_bytes
from ..scenario import Scenario
from .cbuild import build_objects, find_compiler, platform_suffix
from .codegen import CFLAGS, ControllerCode, generate_controller
from .csafe import c_identifier, c_real, comment_text

__all__ = ["FmuBuild", "build_fmu", "fmi_headers", "fmi_platform", "model_description"]

VR_IN = {"omega_m_rad_s": 0, "omega_e_rad_s": 1, "T_dem_Nm": 2}
VR_OUT = {"T_m_Nm": 10, "T_c_Nm": 11, "T_e_Nm": 12, "omega_ref_rad_s": 13, "T_m_lock_Nm": 14, "T_c_lock_Nm": 15,
          "T_e_lock_Nm": 16}
VR_MODE = 20
VR_REQUEST, VR_ENGINE_ON, VR_LOCK = 30, 31, 32
VR_PARAM_REAL, VR_PARAM_BOOL = 100, 200

_UNITS = {
    "rad/s": '<Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>',
    "N m": '<Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>',
    "N m/s": '<Unit name="N.m/s"><BaseUnit kg="1" m="2" s="-3"/></Unit>',
    "km/h": '<Unit name="km/h"><BaseUnit m="1" s="-1" factor="0.2777777777777778"/></Unit>',
    "s": '<Unit name="s"><BaseUnit s="1"/></Unit>',
}
_FMI_UNIT = {"rad/s": "rad/s", "N m": "N.m", "N m/s": "N.m/s", "km/h": "km/h", "s": "s"}


def fmi_headers() -> Path:
    """The folder of the FMI 2.0 headers the installed ``fmpy`` ships (``fmpy/c-code``)."""
    import fmpy

    d = Path(fmpy.__file__).parent / "c-code"
    if not (d / "fmi2Functions.h").exists():
        raise RuntimeError(f"fmpy's FMI headers not found in {d}")
    return d


def fmi_platform() -> str:
    """The FMI 2.0 platform folder of this machine (``linux64``, ``darwin64``, ``win64``, ...)."""
    bits = "64" if sys.maxsize > 2**32 else "32"
    if sys.platform.startswith("win"):
        return "win" + bits
    if sys.platform == "darwin":
        return "darwin" + bits
    return "linux" + bits


@dataclass(frozen=True)
class FmuBuild:
    """What :func:`build_fmu` made.

    Attributes
    ----------
    path : Path
        The ``.fmu`` file.
    model_identifier : str
        Its model identifier (the binary's name).
    code : ControllerCode
        The generated controller inside.
    guid : str
        The model description's GUID.
    """

    path: Path
    model_identifier: str
    code: ControllerCode
    guid: str


def _var(name: str, vr: int, causality: str, variability: str, desc: str, typ: str, extra: str = "",
         initial: str | None = None) -> str:
    ini = f" initial={quoteattr(initial)}" if initial else ""
    return (f'    <ScalarVariable name={quoteattr(name)} valueReference="{vr}" causality={quoteattr(causality)} '
            f'variability={quoteattr(variability)}{ini} description={quoteattr(comment_text(desc, 200))}>'
            f'<{typ}{extra}/></ScalarVariable>\n')


def model_description(code: ControllerCode, model_identifier: str, duration_s: float, guid: str = "") -> str:
    """``modelDescription.xml`` of the controller's FMU (FMI 2.0 co-simulation; module docstring).

    Parameters
    ----------
    code : ControllerCode
        The generated controller.
    model_identifier : str
        A C identifier.
    duration_s : float
        Stop time of the default experiment (the scenario's run length), s.
    guid : str
        The GUID (empty: the text without it, from which the GUID is hashed).
    """
    from .. import __version__

    rows: list[str] = []
    outputs: list[int] = []

    def add(row: str) -> None:
        rows.append(row)

    def u(unit: str) -> str:
        return f' unit="{_FMI_UNIT[unit]}"' if unit in _FMI_UNIT else ""

    add(_var("omega_m_rad_s", VR_IN["omega_m_rad_s"], "input", "discrete", "measured motor speed", "Real",
             ' start="0.0"' + u("rad/s")))
    add(_var("omega_e_rad_s", VR_IN["omega_e_rad_s"], "input", "discrete", "measured engine speed", "Real",
             ' start="0.0"' + u("rad/s")))
    add(_var("T_dem_Nm", VR_IN["T_dem_Nm"], "input", "discrete", "driver demand at the gearbox input", "Real",
             ' start="0.0"' + u("N m")))
    add(_var("transition_request", VR_REQUEST, "input", "discrete",
             "the host energy manager asks for the EV to hybrid transition", "Boolean", ' start="false"'))
    descs = {"T_m_Nm": "motor torque command", "T_c_Nm": "clutch torque command on the motor side (eq. (5) sign)",
             "T_e_Nm": "engine and ISG torque command", "omega_ref_rad_s": "reference model (27) set-point, 0: none",
             "T_m_lock_Nm": "armed lock-up motor torque, 0: not armed",
             "T_c_lock_Nm": "armed lock-up clutch torque, 0: not armed",
             "T_e_lock_Nm": "armed lock-up engine torque, 0: not armed"}
    for name, vr in VR_OUT.items():
        unit = "rad/s" if name.startswith("omega") else "N m"
        outputs.append(len(rows) + 1)
        add(_var(name, vr, "output", "discrete", descs[name], "Real", u(unit)))
    outputs.append(len(rows) + 1)
    add(_var("mode", VR_MODE, "output", "discrete", "supervisor mode 1 EV, 2 speed-up, 3 slip, 4 locked", "Integer"))
    outputs.append(len(rows) + 1)
    add(_var("engine_on", VR_ENGINE_ON, "output", "discrete", "run the engine", "Boolean"))
    outputs.append(len(rows) + 1)
    add(_var("clutch_lock", VR_LOCK, "output", "discrete",
             "clutch lock command armed: from a synchronisation inside the sample on, apply the lock torques",
             "Boolean"))
    nr = nb = 0
    for t in code.tunables:
        name = comment_text(t.key, 80).replace(" ", "_")
        if t.boolean:
            start = "true" if t.value else "false"
            add(_var(name, VR_PARAM_BOOL + nb, "parameter", "fixed", t.doc, "Boolean", f' start="{start}"',
                     initial="exact"))
            nb += 1
        else:
            extra = f' start="{c_real(t.value, "double")}"' + u(t.unit)
            if t.lo is not None:
                extra += f' min="{c_real(t.lo, "double")}"'
            if t.hi is not None:
                extra += f' max="{c_real(t.hi, "double")}"'
            add(_var(name, VR_PARAM_REAL + nr, "parameter", "fixed", t.doc, "Real", extra, initial="exact"))
            nr += 1
    used = {t.unit for t in code.tunables} | {"rad/s", "N m"}
    units = "\n    ".join(_UNITS[k] for k in _UNITS if k in used)
    outs = "\n".join(f'      <Unknown index="{i}" dependencies="1 2 3 4" dependenciesKind="dependent dependent '
                     'dependent dependent"/>' for i in outputs)
    inits = "\n".join(f'      <Unknown index="{i}"/>' for i in outputs)
    once = "true" if code.single_instance else "false"
    desc = comment_text(f"{code.controller} torque coordination controller, scenario {code.scenario_name}", 200)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(model_identifier)} guid={quoteattr(guid)}
  description={quoteattr(desc)} generationTool={quoteattr("modeshift " + comment_text(__version__))}
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier={quoteattr(model_identifier)} canHandleVariableCommunicationStepSize="false"
    canBeInstantiatedOnlyOncePerProcess="{once}" canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    {units}
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="{c_real(duration_s, 'double')}" \
stepSize="{c_real(code.sample_time_s, 'double')}"/>
  <ModelVariables>
{''.join(rows)}  </ModelVariables>
  <ModelStructure>
    <Outputs>
{outs}
    </Outputs>
    <InitialUnknowns>
{inits}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


_WRAPPER = r"""/* fmu_wrapper.c - generated by modeshift: FMI 2.0 co-simulation interface of ms_controller. */
#include <stddef.h>
#include <string.h>
#include "fmi2Functions.h"
#include "ms_controller.h"

#define GUID "@GUID@"
#define ONE_INSTANCE @ONCE@
#define N_PREAL @NPR@
#define N_PBOOL @NPB@

typedef struct {
    ms_controller c;
    ms_controller before;   /* the controller before this sample's evaluation (re-evaluation) */
    ms_params p;
    ms_input in;
    ms_output out;
    int evaluated;          /* this sample's command is computed */
    int dirty;              /* inputs set since */
    int initialized;
    fmi2CallbackFunctions cb;
    fmi2String name;
} Instance;

static int instances = 0;

static void logmsg(Instance *s, fmi2Status st, const char *msg)
{
    if (s && s->cb.logger) s->cb.logger(s->cb.componentEnvironment, s->name, st, "error", "%s", msg);
}

static ms_real *preal(ms_params *p, unsigned int i)
{
    switch (i) {
@PREAL_CASES@    default: return NULL;
    }
}

static int *pbool(ms_params *p, unsigned int i)
{
    switch (i) {
@PBOOL_CASES@    default: return NULL;
    }
}

static void evaluate(Instance *s)
{
    if (s->evaluated) {
        s->c = s->before;  /* inputs set again at this communication point: compute the sample again */
    } else {
        s->before = s->c;
    }
    ms_step(&s->c, &s->in, &s->out);
    s->evaluated = 1;
    s->dirty = 0;
}

static void refresh(Instance *s)
{
    if (s->initialized && s->dirty) evaluate(s);
}

static fmi2Real zero_nan(ms_real v) { return v == v ? (fmi2Real)v : 0.0; }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[])
{
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging)
{
    Instance *s;
    (void)location; (void)visible; (void)logging;
    if (!functions || !functions->allocateMemory || type != fmi2CoSimulation) return NULL;
    if (!guid || strcmp(guid, GUID) != 0) {
        if (functions->logger) functions->logger(functions->componentEnvironment, name, fmi2Error, "error",
                                                 "wrong GUID");
        return NULL;
    }
    if (ONE_INSTANCE && instances > 0) {
        if (functions->logger) functions->logger(functions->componentEnvironment, name, fmi2Error, "error",
                                                 "one instance per process (the QP solver's workspace is static)");
        return NULL;
    }
    s = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!s) return NULL;
    memset(s, 0, sizeof(Instance));
    s->cb = *functions;
    s->name = name;
    ms_default_params(&s->p);
    instances += 1;
    return s;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *s = (Instance *)c;
    if (!s) return;
    instances -= 1;
    s->cb.freeMemory(s);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolOn, fmi2Real tol, fmi2Real t0, fmi2Boolean stopOn,
                               fmi2Real t1)
{
    (void)c; (void)tolOn; (void)tol; (void)t0; (void)stopOn; (void)t1;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *s = (Instance *)c;
    int rc = ms_init(&s->c, &s->p);
    if (rc != 0) {
        logmsg(s, fmi2Error, "a parameter is out of its allowed range (see modelDescription.xml min/max)");
        return fmi2Error;
    }
    s->initialized = 1;
    s->evaluated = 0;
    s->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *s = (Instance *)c;
    s->initialized = 0;
    s->evaluated = 0;
    s->dirty = 0;
    ms_default_params(&s->p);
    memset(&s->in, 0, sizeof(s->in));
    memset(&s->out, 0, sizeof(s->out));
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    Instance *s = (Instance *)c;
    size_t i;
    refresh(s);
    for (i = 0; i < n; ++i) {
        ms_real *q;
        switch (vr[i]) {
        case 0: v[i] = s->in.omega_m_rad_s; break;
        case 1: v[i] = s->in.omega_e_rad_s; break;
        case 2: v[i] = s->in.T_dem_Nm; break;
        case 10: v[i] = s->out.T_m_Nm; break;
        case 11: v[i] = s->out.T_c_Nm; break;
        case 12: v[i] = s->out.T_e_Nm; break;
        case 13: v[i] = zero_nan(s->out.omega_ref_rad_s); break;
        case 14: v[i] = s->out.lock_armed ? zero_nan(s->out.T_m_lock_Nm) : 0.0; break;
        case 15: v[i] = s->out.lock_armed ? zero_nan(s->out.T_c_lock_Nm) : 0.0; break;
        case 16: v[i] = s->out.lock_armed ? zero_nan(s->out.T_e_lock_Nm) : 0.0; break;
        default:
            q = vr[i] >= 100 ? preal(&s->p, vr[i] - 100) : NULL;
            if (!q) return fmi2Error;
            v[i] = *q;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
{
    Instance *s = (Instance *)c;
    size_t i;
    refresh(s);
    for (i = 0; i < n; ++i) {
        if (vr[i] != 20) return fmi2Error;
        v[i] = s->initialized ? s->out.mode : 1;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{
    Instance *s = (Instance *)c;
    size_t i;
    refresh(s);
    for (i = 0; i < n; ++i) {
        int *q;
        switch (vr[i]) {
        case 30: v[i] = s->in.transition_request ? fmi2True : fmi2False; break;
        case 31: v[i] = s->out.engine_on ? fmi2True : fmi2False; break;
        case 32: v[i] = s->out.lock_armed ? fmi2True : fmi2False; break;
        default:
            q = vr[i] >= 200 ? pbool(&s->p, vr[i] - 200) : NULL;
            if (!q) return fmi2Error;
            v[i] = *q ? fmi2True : fmi2False;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    Instance *s = (Instance *)c;
    size_t i;
    for (i = 0; i < n; ++i) {
        ms_real *q;
        switch (vr[i]) {
        case 0: s->in.omega_m_rad_s = (ms_real)v[i]; s->dirty = 1; break;
        case 1: s->in.omega_e_rad_s = (ms_real)v[i]; s->dirty = 1; break;
        case 2: s->in.T_dem_Nm = (ms_real)v[i]; s->dirty = 1; break;
        default:
            q = vr[i] >= 100 ? preal(&s->p, vr[i] - 100) : NULL;
            if (!q || s->initialized) {
                logmsg(s, fmi2Error, "not a settable Real (parameters are fixed after initialisation)");
                return fmi2Error;
            }
            *q = (ms_real)v[i];
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
{
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
{
    Instance *s = (Instance *)c;
    size_t i;
    for (i = 0; i < n; ++i) {
        int *q;
        if (vr[i] == 30) {
            s->in.transition_request = v[i] ? 1 : 0;
            s->dirty = 1;
            continue;
        }
        q = vr[i] >= 200 ? pbool(&s->p, vr[i] - 200) : NULL;
        if (!q || s->initialized) {
            logmsg(s, fmi2Error, "not a settable Boolean (parameters are fixed after initialisation)");
            return fmi2Error;
        }
        *q = v[i] ? 1 : 0;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
{
    (void)c; (void)vr; (void)v;
    return n == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) { (void)c; (void)st; return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) { (void)c; (void)st; return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) { (void)c; (void)st; return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *n)
{
    (void)c; (void)st; (void)n;
    return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t n)
{
    (void)c; (void)st; (void)b; (void)n;
    return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *st)
{
    (void)c; (void)b; (void)n; (void)st;
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[])
{
    (void)c; (void)vr; (void)n; (void)order; (void)v;
    return fmi2OK;  /* a sampled controller: input derivatives do not matter */
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[])
{
    size_t i;
    (void)c; (void)vr; (void)order;
    for (i = 0; i < n; ++i) v[i] = 0.0;  /* outputs are held over the sample */
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    Instance *s = (Instance *)c;
    double d = h - (double)MS_SAMPLE_TIME_S;
    (void)t; (void)noSetPrior;
    if (!s->initialized) return fmi2Error;
    if (d < 0) d = -d;
    if (d > 1e-9 * (double)MS_SAMPLE_TIME_S) {
        logmsg(s, fmi2Error, "the communication step size must be the controller's sample time T_s");
        return fmi2Error;
    }
    if (!s->evaluated || s->dirty) evaluate(s);  /* the sample's command, if the host did not read it */
    s->evaluated = 0;
    s->dirty = 0;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{
    (void)c; (void)k;
    *v = fmi2OK;
    return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    (void)c; (void)k; (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{
    (void)c; (void)k; (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{
    (void)c; (void)k; (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{
    (void)c; (void)k; (void)v;
    return fmi2Discard;
}
"""


def _wrapper(code: ControllerCode, guid: str) -> str:
    reals = [t for t in code.tunables if not t.boolean]
    bools = [t for t in code.tunables if t.boolean]
    rc = "".join(f"    case {i}: return &p->{t.c_name};\n" for i, t in enumerate(reals))
    bc = "".join(f"    case {i}: return &p->{t.c_name};\n" for i, t in enumerate(bools))
    if not reals:
        rc = "    case 0: (void)p; return NULL;\n"
    if not bools:
        bc = "    case 0: (void)p; return NULL;\n"
    return (_WRAPPER.replace("@GUID@", guid).replace("@ONCE@", "1" if code.single_instance else "0")
            .replace("@NPR@", str(len(reals))).replace("@NPB@", str(len(bools)))
            .replace("@PREAL_CASES@", rc).replace("@PBOOL_CASES@", bc))


def build_fmu(scenario: Scenario, controller: str, out: Path, ctype: str = "double", limiter: bool = False,
              cc: str | None = None) -> FmuBuild:
    """Generate, compile and package the FMU of ``controller`` for ``scenario`` (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The (tuned) scenario.
    controller : str
        A strategy with a C emitter.
    out : Path
        Output folder (created); the FMU is ``out/<model identifier>.fmu``.
    ctype : {"double", "float"}
        Floating-point type of the controller inside.
    limiter : bool
        Add the output limiter (see :func:`~.codegen.generate_controller`).
    cc : str, optional
        The C compiler; default :func:`~.cbuild.find_compiler`.

    Returns
    -------
    FmuBuild

    Raises
    ------
    RuntimeError
        No C compiler, or compilation failed.
    """
    cc = cc or find_compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC, or install cc/gcc): the FMU's binary is built here")
    code = generate_controller(scenario, controller, ctype, limiter)
    ident = c_identifier("modeshift_" + controller)
    md0 = model_description(code, ident, float(scenario.sim.duration_s))
    digest = hashlib.sha256((md0 + code.source).encode()).hexdigest()
    guid = "{" + f"{digest[:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[20:32]}" + "}"
    md = model_description(code, ident, float(scenario.sim.duration_s), guid)
    out = make_dir(Path(out), named_by_user=True)
    with tempfile.TemporaryDirectory(prefix="modeshift-fmu-") as tmp:
        root = Path(tmp)
        src = root / "sources"
        code.write(src)
        (src / "fmu_wrapper.c").write_text(_wrapper(code, guid))
        objs = build_objects(code, src, cc)
        wrap_o = src / "fmu_wrapper.o"
        flags = [*CFLAGS, "-fPIC", f"-I{fmi_headers()}", f"-I{src}"]
        res = subprocess.run([cc, *flags, "-c", str(src / "fmu_wrapper.c"), "-o", str(wrap_o)], capture_output=True,
                             text=True)
        if res.returncode != 0:
            raise RuntimeError(f"{cc} failed on fmu_wrapper.c:\n{res.stderr}")
        bindir = root / "binaries" / fmi_platform()
        bindir.mkdir(parents=True)
        lib = bindir / (ident + platform_suffix())
        cmd = [cc, "-shared", "-o", str(lib), *map(str, objs), str(wrap_o)] + (["-lm"] if code.needs_libm else [])
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"linking {lib.name} failed:\n{res.stderr}")
        for o in [*objs, wrap_o]:
            o.unlink()
        (root / "modelDescription.xml").write_text(md)
        fmu = out / (ident + ".fmu")
        blob = io.BytesIO()
        with zipfile.ZipFile(blob, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    zf.write(path, path.relative_to(root).as_posix())
        write_bytes(fmu, blob.getvalue())  # a new file renamed over the FMU, never written through a link
    return FmuBuild(fmu, ident, code, guid)

