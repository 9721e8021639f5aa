"""Compile a generated controller with the system C compiler and call it from Python (ctypes).

:func:`build_shared` compiles the files of a :class:`~.codegen.ControllerCode` written to a
folder into a shared library -- modeshift's own files under :data:`~.codegen.CFLAGS`
(``-std=c99 -Wall -Wextra -Werror -pedantic``), OSQP's under ``-std=c99 -O2 -w`` (third-party
code, not warning-free under ``-Wextra``).  :class:`CController` loads it and steps it with
the :class:`~modeshift.signals.Measurement` / :class:`~modeshift.signals.Command` of the
Python strategies, so that the C controller closes the loop around
:class:`modeshift.plant.Plant` exactly as a :class:`~modeshift.control.Strategy` does.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from ..signals import Command, Measurement
from .codegen import CFLAGS, ControllerCode
from .objcache import compile_object

__all__ = ["find_compiler", "build_objects", "build_shared", "CController", "platform_suffix"]


def find_compiler() -> str | None:
    """The system C compiler (``$CC``, ``cc`` or ``gcc``), or None."""
    env = os.environ.get("CC")
    for name in ([env] if env else []) + ["cc", "gcc"]:
        path = shutil.which(name)
        if path:
            return path
    return None


def platform_suffix() -> str:
    """The shared-library suffix of this platform (``.so``, ``.dylib`` or ``.dll``)."""
    import sys

    return ".dll" if sys.platform.startswith("win") else ".dylib" if sys.platform == "darwin" else ".so"


def build_objects(code: ControllerCode, folder: Path, cc: str | None = None, extra_flags: list[str] | None = None,
                  pic: bool = True) -> list[Path]:
    """Compile every source of ``code`` (written to ``folder``) to object files; returns them.

    Parameters
    ----------
    code : ControllerCode
        The generated controller (its sources and include folders).
    folder : Path
        Where it was written (:meth:`ControllerCode.write`).
    cc : str, optional
        The compiler; default :func:`find_compiler`.
    extra_flags : list of str, optional
        More flags for every file (e.g. ``["-O3"]``).
    pic : bool
        Position-independent code (for a shared library).

    Notes
    -----
    With ``MODESHIFT_OBJECT_CACHE`` set, an object whose compile is identical to an earlier one is copied from
    that folder instead (:mod:`modeshift.export.objcache`).

    Raises
    ------
    RuntimeError
        No compiler, or a file that does not compile (the compiler's message).
    """
    cc = cc or find_compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC, or install cc/gcc)")
    folder = Path(folder)
    inc = [str(folder / d) for d in code.include_dirs]
    objs = []
    for src in code.sources:
        flags = (["-std=c99", "-O2", "-w"] if src.startswith("osqp/") else list(CFLAGS)) + (extra_flags or [])
        if pic:
            flags.append("-fPIC")
        obj = folder / (src[:-2].replace("/", "_") + ".o")
        res = compile_object(cc, flags, inc, folder / src, obj, root=folder)
        if res.returncode != 0:
            raise RuntimeError(f"{cc} failed on {src}:\n{res.stderr}")
        objs.append(obj)
    return objs


def build_shared(code: ControllerCode, folder: Path, lib: Path | None = None, cc: str | None = None,
                 extra_objects: list[Path] | None = None) -> Path:
    """Compile and link the controller written to ``folder`` into a shared library.

    Parameters
    ----------
    code : ControllerCode
        The generated controller.
    folder : Path
        Where it was written.
    lib : Path, optional
        The library's path; default ``folder/libms_controller`` with the platform's suffix.
    cc : str, optional
        The compiler.
    extra_objects : list of Path, optional
        More object files to link in (an FMI wrapper).

    Returns
    -------
    Path
    """
    cc = cc or find_compiler()
    objs = build_objects(code, folder, cc)
    lib = Path(lib) if lib is not None else Path(folder) / ("libms_controller" + platform_suffix())
    cmd = [str(cc), "-shared", "-o", str(lib), *map(str, objs), *map(str, extra_objects or [])]
    if code.needs_libm:
        cmd.append("-lm")
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"linking {lib.name} failed:\n{res.stderr}")
    return lib


class CController:
    """A compiled controller behind the strategies' ``reset`` / ``step(Measurement) -> Command`` contract.

    Parameters
    ----------
    code : ControllerCode
        The generated controller (for the layout of ``ms_params``, ``ms_input``, ``ms_output``).
    lib : Path
        Its shared library (:func:`build_shared`).
    params : dict, optional
        Tunable values by ``c_name`` over the scenario's (``ms_default_params``).

    Raises
    ------
    ValueError
        ``ms_init`` refused a parameter (its name in the message).
    """

    def __init__(self, code: ControllerCode, lib: Path, params: dict[str, float] | None = None):
        real = ctypes.c_double if code.ctype == "double" else ctypes.c_float
        self.code = code
        self._real = real
        self._lib = ctypes.CDLL(str(lib))

        class Params(ctypes.Structure):
            _fields_ = [(t.c_name, ctypes.c_int if t.boolean else real) for t in code.tunables]

        class Input(ctypes.Structure):
            _fields_ = [("omega_m_rad_s", real), ("omega_e_rad_s", real), ("T_dem_Nm", real),
                        ("transition_request", ctypes.c_int)]

        class Output(ctypes.Structure):
            _fields_ = [("T_m_Nm", real), ("T_c_Nm", real), ("T_e_Nm", real), ("engine_on", ctypes.c_int),
                        ("mode", ctypes.c_int), ("omega_ref_rad_s", real), ("lock_armed", ctypes.c_int),
                        ("T_m_lock_Nm", real), ("T_c_lock_Nm", real), ("T_e_lock_Nm", real)]

        self._lib.ms_sizeof_controller.restype = ctypes.c_ulong
        self._state = ctypes.create_string_buffer(int(self._lib.ms_sizeof_controller()))
        self.params = Params()
        self._lib.ms_default_params(ctypes.byref(self.params))
        for k, v in (params or {}).items():
            setattr(self.params, k, v)
        self._in = Input()
        self.out = Output()
        self._lib.ms_init.restype = ctypes.c_int
        rc = self._lib.ms_init(self._state, ctypes.byref(self.params))
        if rc != 0:
            t = code.tunables[rc - 1] if rc <= len(code.tunables) else None
            raise ValueError(f"ms_init: {t.key if t else 'supervisor.lock_tol_rad_s < supervisor.epsilon_rad_s'} "
                             "out of range")
        self.request = 0
        """The transition request passed with every step (0: none)."""
        self._lib.ms_step.restype = ctypes.c_int
        self.rc = 0
        """``ms_step``'s return value of the last step (0, or ``MS_STEP_REJECTED`` = 1: input refused)."""

    def reset(self, seed: int | None = None) -> None:
        """``ms_reset``: back to mode 1 with no memory.

        Parameters
        ----------
        seed : int, optional
            Accepted for the strategies' contract (the controller is deterministic).
        """
        self._lib.ms_reset(self._state)

    def step_raw(self, omega_m_rad_s: float, omega_e_rad_s: float, T_dem_Nm: float, request: int = 0):  # noqa: ANN201
        """One ``ms_step``; returns the ``ms_output`` struct (reused by the next call), its return value in ``rc``.

        Parameters
        ----------
        omega_m_rad_s, omega_e_rad_s : float
            Measured speeds, rad/s.
        T_dem_Nm : float
            Driver's demand, N m.
        request : int
            Transition request (0: none).
        """
        i = self._in
        i.omega_m_rad_s = omega_m_rad_s
        i.omega_e_rad_s = omega_e_rad_s
        i.T_dem_Nm = T_dem_Nm
        i.transition_request = request
        self.rc = int(self._lib.ms_step(self._state, ctypes.byref(i), ctypes.byref(self.out)))
        return self.out

    def step(self, meas: Measurement) -> Command:
        """The command of a batch of one for the sample of ``meas`` (the strategies' contract).

        Parameters
        ----------
        meas : Measurement
            Time, measured speeds and demand (arrays of one entry).
        """
        o = self.step_raw(float(np.asarray(meas.omega_m_rad_s)[0]), float(np.asarray(meas.omega_e_rad_s)[0]),
                          float(np.asarray(meas.T_dem_Nm)[0]), self.request)
        return command_from_output(o)


def command_from_output(o) -> Command:  # noqa: ANN001 - an ms_output (ctypes, or any object with its fields)
    """A :class:`~modeshift.signals.Command` of a batch of one from an ``ms_output``.

    Parameters
    ----------
    o : object
        With the fields of ``ms_output`` (``T_m_Nm`` ... ``T_e_lock_Nm``).
    """
    one = lambda v: np.array([float(v)])  # noqa: E731
    lockup = (one(o.T_m_lock_Nm), one(o.T_c_lock_Nm), one(o.T_e_lock_Nm)) if o.lock_armed else None
    return Command(one(o.T_m_Nm), one(o.T_c_Nm), one(o.T_e_Nm), np.array([bool(o.engine_on)]),
                   np.array([int(o.mode)], dtype=np.int64), one(o.omega_ref_rad_s), lockup=lockup)


__all__ += ["command_from_output"]
