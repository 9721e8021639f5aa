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

Timing: the FMU is a sampled controller of period ``T_s`` (``DefaultExperiment/stepSize``) that takes
communication steps of any size (``canHandleVariableCommunicationStepSize = true``).  Its samples fire at
``t_k = t_0 + k T_s``: a step ``[t, t + h)`` runs each sample whose instant it contains -- the one at
``t`` from the inputs set at ``t`` (computed when the outputs are first read, again if the inputs are set again),
those strictly inside from the same inputs (held over the step, FMI 2.0's rule) -- and a step that ends between
two instants runs none there (the outputs hold the last command).  ``currentCommunicationPoint`` must continue
the previous step; instants within ``1e-6 T_s`` of a communication point count as at it.  Non-finite or
implausible inputs and steps are refused with ``fmi2Error`` and change nothing (``csrc/fmu/fmu_wrapper.c``).

The FMU's ``sources/`` holds every C file flat (the package's own, ``ms_config.h``, the wrapper and, for the QP
laws, OSQP's generated code); ``<SourceFiles>`` lists those to compile (``ms_unity.c`` includes the
controller's other files): a tool builds the binary from them with ``sources/`` as its only include folder
(``fmpy.build.build_platform_binary``).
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
from .cbuild import find_compiler, platform_suffix
from .codegen import CFLAGS, ControllerCode, generate_controller
from .csafe import c_identifier, c_real, comment_text, xml_text
from .csource import fmu_source
from .objcache import compile_object

__all__ = ["FmuBuild", "BuildError", "build_fmu", "fmi_headers", "fmi_platform", "model_description"]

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

FMU_SOURCES = ("fmu_wrapper.c", "fmu_unsupported.c")
"""The FMI 2.0 wrapper's own C files (``csrc/fmu``), shipped and compiled beside the controller's."""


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
            f'variability={quoteattr(variability)}{ini} description={quoteattr(xml_text(desc))}>'
            f'<{typ}{extra}/></ScalarVariable>\n')


def model_description(code: ControllerCode, model_identifier: str, duration_s: float, guid: str = "",
                      sources: list[str] | None = None) -> str:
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
    sources : list of str, optional
        The C files in ``sources/`` (``<SourceFiles>``).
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
    desc = xml_text(f"{code.controller} torque coordination controller, scenario {code.scenario_name}")
    files = "".join(f'\n      <File name={quoteattr(n)}/>' for n in sources or [])
    source_files = f">\n    <SourceFiles>{files}\n    </SourceFiles>\n  </CoSimulation>" if files else "/>"
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(model_identifier)} guid={quoteattr(guid)}
  description={quoteattr(desc)} generationTool={quoteattr("modeshift " + comment_text(__version__))}
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier={quoteattr(model_identifier)} canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="{once}" canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"\
{source_files}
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
    BuildError
        No C compiler, or compilation failed (:attr:`BuildError.summary`: one line).
    """
    cc = cc or find_compiler()
    if cc is None:
        raise BuildError("no C compiler found (set CC, or install cc/gcc): the FMU's binary is built here")
    code = generate_controller(scenario, controller, ctype, limiter)
    ident = c_identifier("modeshift_" + controller)
    out = make_dir(Path(out), named_by_user=True)
    with tempfile.TemporaryDirectory(prefix="modeshift-fmu-") as tmp:
        root = Path(tmp) / "fmu"
        src = root / "sources"
        code.write(Path(tmp) / "generated")
        names = _flatten(Path(tmp) / "generated", src)
        for name in FMU_SOURCES:
            (src / name).write_bytes(fmu_source(name))
        # what compiles: the controller as one translation unit (ms_unity.c includes the package's other files),
        # the QP glue, OSQP's generated code and the wrapper
        c_files = [*code.own_sources, *sorted(Path(n).name for n in code.emitter.extra_sources()), *FMU_SOURCES]
        missing = [n for n in c_files if n not in names and n not in FMU_SOURCES]
        if missing:
            raise BuildError(f"the FMU's sources lack {', '.join(missing)}")
        md0 = model_description(code, ident, float(scenario.sim.duration_s), "", c_files)
        digest = hashlib.sha256((md0 + code.config).encode() + b"".join(code.files.values())).hexdigest()
        guid = "{" + f"{digest[:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[20:32]}" + "}"
        (src / "ms_config.h").write_text(code.config_with([("MS_FMU_GUID", f'"{guid}"')]))
        ours = {*code.files, *FMU_SOURCES}
        objs = []
        for name in c_files:
            flags = [*CFLAGS] if name in ours else ["-std=c99", "-O2", "-w"]  # OSQP's code: third-party flags
            obj = Path(tmp) / (name[:-2] + ".o")
            _compile(cc, [*flags, "-fPIC"], [str(src), str(fmi_headers())], src / name, obj, Path(tmp),
                     f"{Path(cc).name} failed on {name}")
            objs.append(obj)
        bindir = root / "binaries" / fmi_platform()
        bindir.mkdir(parents=True)
        lib = bindir / (ident + platform_suffix())
        _run([cc, "-shared", "-o", str(lib), *map(str, objs)] + (["-lm"] if code.needs_libm else []),
             f"linking {lib.name} failed")
        (root / "modelDescription.xml").write_text(model_description(code, ident, float(scenario.sim.duration_s),
                                                                     guid, c_files))
        fmu = out / (ident + ".fmu")
        blob = io.BytesIO()
        with zipfile.ZipFile(blob, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    zf.write(path, path.relative_to(root).as_posix())
        write_bytes(fmu, blob.getvalue())  # a new file renamed over the FMU, never written through a link
    return FmuBuild(fmu, ident, code, guid)


class BuildError(RuntimeError):
    """The FMU's binary could not be built: no compiler, or the compiler failed (the message's first line says
    which file and why; the rest is the compiler's output)."""

    @property
    def summary(self) -> str:
        """The message's first line."""
        return str(self).splitlines()[0] if str(self) else "the FMU's build failed"


def _compile(cc: str, flags: list[str], includes: list[str], src: Path, obj: Path, root: Path, what: str) -> None:
    try:
        res = compile_object(cc, flags, includes, src, obj, root=root)
    except OSError as exc:
        raise BuildError(f"{what}: {exc.strerror or exc}") from None
    _check(res, what)


def _run(cmd: list[str], what: str) -> None:
    try:
        res = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        raise BuildError(f"{what}: {exc.strerror or exc}") from None
    _check(res, what)


def _check(res, what: str) -> None:
    if res.returncode != 0:
        first = next((ln.strip() for ln in res.stderr.splitlines() if ln.strip()), "no message")
        raise BuildError(f"{what} (exit status {res.returncode}): {first}\n{res.stderr}")


def _flatten(generated: Path, src: Path) -> list[str]:
    """The C files of a generated controller folder (OSQP's tree too) copied flat into ``src``; their names."""
    src.mkdir(parents=True)
    names: list[str] = []
    for path in sorted(generated.rglob("*")):
        if not path.is_file() or path.suffix not in (".c", ".h"):
            continue
        if (src / path.name).exists():
            raise BuildError(f"two C files named {path.name} in the FMU's sources")
        (src / path.name).write_bytes(path.read_bytes())
        names.append(path.name)
    return names
