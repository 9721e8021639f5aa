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
import os
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ..scenario import Scenario
from .cbuild import build_objects, find_compiler, platform_suffix
from .codegen import CFLAGS, ControllerCode, generate_controller
from .csafe import c_identifier, c_real, comment_text
from .csource import fmu_source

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
    digest = hashlib.sha256((md0 + code.config).encode() + b"".join(code.files.values())).hexdigest()
    guid = "{" + f"{digest[:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[20:32]}" + "}"
    md = model_description(code, ident, float(scenario.sim.duration_s), guid)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="modeshift-fmu-") as tmp:
        root = Path(tmp)
        src = root / "sources"
        code.write(src)
        (src / "ms_config.h").write_text(code.config_with([("MS_FMU_GUID", f'"{guid}"')]))
        (src / "fmu_wrapper.c").write_bytes(fmu_source("fmu_wrapper.c"))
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
        tmp_fmu = out / (ident + ".fmu.part")
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    zf.write(path, path.relative_to(root).as_posix())
        os.replace(tmp_fmu, fmu)
    return FmuBuild(fmu, ident, code, guid)

