"""The constrained MPC's QPs as embedded C: OSQP's own code generator, and the data of the glue ``ms_qp.c``.

The glue (``modeshift/csrc/control/ms_qp.c``, ``ms_qp.h``) is a file of the package, shipped unchanged; the
QPs' sizes, their unscaled matrices and the initial step ``rho`` reach it through ``ms_config.h``
(:meth:`OsqpPart.defines`).

Why OSQP: its Python package generates embedded C for a given QP (``OSQP.codegen``:
the solver's sources and a workspace holding the problem's data, no heap), and it is
one of the two solvers the Python controller offers (``controller.qp_solver``).  DAQP's
Python package (0.11) generates no C.  The generated folder ``osqp/`` is OSQP's
(Apache-2.0); nothing of it is kept in this repository.

Two workspaces with the synchronisation deadline.  The Python law solves the full QP
(moves, slacks and the engine-error variables ``t``) while some ``t`` is free, and the
paper's QP without ``t`` (a second solver) while every ``t`` is 0
(:mod:`modeshift.control.constrained_mpc`).  OSQP's code generator writes one workspace
per QP (``msq_solver``: the full QP; ``msp_solver``: the paper's) beside one copy of its
sources, which take the workspace as an argument; ``ms_qp_solve(k, ...)`` solves QP ``k``.
Without the deadline there is one QP and one workspace.

Same solver, same iterates.  The Python controller (``controller.qp_solver = "osqp"``)
sets each of its OSQP solvers up *at its first QP of a run*, with that QP's linear cost:
OSQP's Ruiz scaling then depends on it (the cost scaling ``c`` of ``scale_data`` uses
``||q||_inf``).  The generated workspaces were set up at code-generation time, with
``q = 0``; so at the first solve of each workspace in a run ``ms_qp.c`` does what
``osqp_setup`` did in Python -- restore the unscaled ``P`` and ``A`` (the values Python
passed), take this QP's ``q``, ``l``, ``u``, scale (``scale_data``), set the step sizes
``rho`` (``set_rho_vec``), refactor the KKT matrix and cold-start -- and then updates the
vectors and solves exactly as :class:`~modeshift.control.qp.OsqpBackend` does
(``update(q, l, u)``, ``solve``, warm start from that workspace's previous solution, the
same settings, :data:`modeshift.control.qp.OSQP_SETTINGS`, which OSQP's code generator writes
into the workspaces: ``eps_abs = eps_rel = 1e-7``, ``rho`` adapted every 30 iterations, the
termination tested every 10, no polishing; an absent bound, modeshift's ``1e20``, reaches OSQP
as OSQP's infinity as :func:`modeshift.control.qp.osqp_bounds` passes it).  In double
the C and Python solvers then run the same iterations, so their commands agree to
rounding, not merely to OSQP's tolerance.  This uses OSQP's internal (private-header)
functions of the installed version: :func:`check_osqp_version` refuses other major versions.

In float (``--type float``) OSQP's float build cannot meet the controller's 1e-7: it would run to its
iteration limit and the law would fall back to its safe command.  The float controller's OSQP therefore
stops at ``eps_abs = eps_rel = 1e-5`` (:data:`FLOAT_SETTINGS`).

The generated code is OSQP's *embedded mode 2* (``parameters="matrices"``): the
refactorisation that ``rho`` adaptation and the per-run set-up need is included; it
needs ``sqrt`` from the C library (``libm``), OSQP's only libm call.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control import constrained_mpc as CM
from ..fileio import make_dir
from .csafe import c_init, c_real

__all__ = ["OsqpPart", "QPWorkspace", "check_osqp_version", "osqp_sources", "OSQP_PREFIX", "OSQP_PREFIXES",
           "FLOAT_SETTINGS"]

OSQP_PREFIXES = ("msq_", "msp_")
"""Prefixes of OSQP's generated workspaces: the full QP (``msq_solver``), the paper's QP without ``t``
(``msp_solver``)."""
OSQP_PREFIX = OSQP_PREFIXES[0]
"""Prefix of the full QP's workspace."""


FLOAT_SETTINGS = {"eps_abs": 1e-5, "eps_rel": 1e-5}
"""OSQP's tolerances in the float controller: float's 24-bit mantissa cannot meet the controller's 1e-7
(OSQP then runs to its iteration limit and the law falls back to its safe command)."""


def check_osqp_version() -> str:
    """The installed OSQP's version; raises ``RuntimeError`` unless it is 1.x (the API ``ms_qp.c`` uses)."""
    import osqp

    version = str(getattr(osqp, "__version__", "0"))
    if version.split(".")[0] != "1":
        raise RuntimeError(f"osqp {version} installed; the generated QP glue needs osqp 1.x")
    return version


@dataclass
class QPWorkspace:
    """One QP of the law as OSQP sees it: fixed ``P = triu(H)``, ``[I; A]``, and the bounds of code generation.

    Attributes
    ----------
    prefix : str
        Prefix of OSQP's generated workspace.
    H, A : ndarray
        The QP's Hessian and general constraint rows.
    lb, ub : ndarray
        Simple bounds of the variables at code generation.
    bl, bu : ndarray
        Bounds of the general rows at code generation.
    """

    prefix: str
    H: np.ndarray
    A: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    bl: np.ndarray
    bu: np.ndarray

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.H.shape[0])

    @property
    def m(self) -> int:
        """Number of constraint rows ``[I; A]``."""
        return int(self.H.shape[0] + self.A.shape[0])

    def matrices(self):  # noqa: ANN201 - two scipy.sparse csc matrices
        """``P`` and ``[I; A]`` exactly as :meth:`modeshift.control.qp.OsqpBackend.setup` builds them."""
        import scipy.sparse as sps

        return sps.csc_matrix(np.triu(self.H)), sps.csc_matrix(np.vstack([np.eye(self.n), self.A]))

    def solver(self, **settings: float):  # noqa: ANN201 - an osqp.OSQP
        """OSQP set up on this QP (``q = 0``) by the controller's own backend: its matrices and settings.

        Parameters
        ----------
        **settings
            OSQP settings over the backend's.
        """
        from ..control.qp import DenseQP, OsqpBackend

        be = OsqpBackend(**settings)
        be.setup(DenseQP(self.H, np.zeros(self.n), self.lb, self.ub, self.A, self.bl, self.bu))
        solver = be._solver  # the backend's own osqp.OSQP: the same matrices and settings as the controller's
        if solver is None:
            raise RuntimeError("OSQP was not set up")
        return solver


class OsqpPart:
    """The QPs of a constrained-MPC law (batch of one) as OSQP embedded C (module docstring).

    Parameters
    ----------
    law : ConstrainedMPCLaw
        The law (its ``H``, ``A``, bounds and packed offsets for scenario 0).
    ctype : {"double", "float"}
        Floating-point type (``float``: OSQP's ``use_float``).

    Attributes
    ----------
    workspaces : list of QPWorkspace
        The full QP, and with the synchronisation deadline the paper's QP without ``t``.
    """

    def __init__(self, law, ctype: str):  # noqa: ANN001 - a ConstrainedMPCLaw
        check_osqp_version()
        self.law = law
        self.ctype = ctype
        self.settings: dict[str, float] = dict(FLOAT_SETTINGS) if ctype == "float" else {}
        """OSQP settings over the controller's (:class:`~modeshift.control.qp.OsqpBackend`): none in double."""
        self.n = int(law.nz)
        self.m = int(law.nz + law.A.shape[1])
        lp = law.params[0]
        o_l0, o_u0 = int(lp[CM.H_LOW0]), int(lp[CM.H_UP0])
        self.low0 = np.array(lp[o_l0: o_l0 + self.m])
        self.up0 = np.array(lp[o_u0: o_u0 + self.m])
        nz, H, A = self.n, law.H[0], law.A[0]
        rows_l, rows_u = self.low0[nz:], self.up0[nz:]
        self.workspaces = [QPWorkspace(OSQP_PREFIXES[0], H, A, self.low0[:nz], self.up0[:nz], rows_l, rows_u)]
        if law.nt:
            p = int(law.nz_p)  # as ConstrainedMPCLaw._paper_qp cuts it
            self.workspaces.append(QPWorkspace(OSQP_PREFIXES[1], H[:p, :p], A[:, :p], self.low0[:p], self.up0[:p],
                                               rows_l, rows_u))

    @property
    def rho0(self) -> float:
        """The initial ADMM step ``rho`` of the controller's settings."""
        return float(self.workspaces[0].solver(**self.settings).settings.rho)

    def sources(self) -> list[str]:
        """OSQP's C files to compile (relative to the output folder); the glue ``ms_qp.c`` is the package's."""
        srcs = [f"osqp/{w.prefix}workspace.c" for w in self.workspaces]
        srcs += [f"osqp/src/{n}" for n in osqp_sources()]
        return srcs

    def defines(self) -> list[tuple[str, str]]:
        """``(name, value)`` of the macros ``ms_qp.c`` reads: the QPs' sizes, unscaled matrices and ``rho``."""
        T = self.ctype
        d = [("MS_QP_N_WORKSPACES", str(len(self.workspaces))),
             ("MS_QP_M_MAX", str(max(w.m for w in self.workspaces)))]
        for ws in self.workspaces:
            name = f"MS_QP_{ws.prefix.strip('_').upper()}"
            P, Aall = ws.matrices()
            rho0 = float(ws.solver(**self.settings).settings.rho)
            d += [(f"{name}_N", str(ws.n)), (f"{name}_M", str(ws.m)), (f"{name}_NNZ_P", str(P.nnz)),
                  (f"{name}_NNZ_A", str(Aall.nnz)), (f"{name}_RHO0", c_real(rho0, T)),
                  (f"{name}_PX_INIT", c_init(P.data, T)), (f"{name}_AX_INIT", c_init(Aall.data, T))]
        return d

    def write(self, out: Path) -> list[Path]:
        """Run OSQP's code generator into ``out/osqp`` (once per QP).

        Parameters
        ----------
        out : Path
            The output folder.

        Returns
        -------
        list of Path
            The workspace files (OSQP's own files are under ``out/osqp``).
        """
        folder = out / "osqp"
        if os.path.lexists(folder):
            make_dir(folder)  # a link or a file there is refused, never followed or removed
            shutil.rmtree(folder)
        for k, ws in enumerate(self.workspaces):
            solver = ws.solver(**self.settings)
            if k == 0:
                self._codegen(solver, folder, ws.prefix)
            else:
                # the solver's sources are the same for every workspace: only the workspace files are taken
                with tempfile.TemporaryDirectory() as tmp:
                    other = Path(tmp) / "osqp"
                    self._codegen(solver, other, ws.prefix)
                    for suffix in ("workspace.c", "workspace.h"):
                        shutil.copyfile(other / f"{ws.prefix}{suffix}", folder / f"{ws.prefix}{suffix}")
        missing = [s for s in self.sources() if not (out / s).exists()]
        if missing:
            raise RuntimeError(f"OSQP's code generator did not write {', '.join(missing)}")
        return [out / f"osqp/{w.prefix}workspace.c" for w in self.workspaces]

    def _codegen(self, solver, folder: Path, prefix: str) -> None:  # noqa: ANN001 - an osqp.OSQP
        solver.codegen(str(folder), parameters="matrices", extension_name=None, prefix=prefix,
                       force_rewrite=True, use_float=self.ctype == "float")
        example = folder / "emosqp.c"  # OSQP's example program (it has a main): not part of the controller
        if example.exists():
            example.unlink()

    @staticmethod
    def include_dirs() -> list[str]:
        """Include folders (relative to the output folder) OSQP's sources and the glue need."""
        return ["osqp/inc/public", "osqp/inc/private", "osqp"]


def osqp_sources() -> list[str]:
    """The C files of OSQP's code-generation sources in the installed package (names)."""
    import importlib.resources

    src = importlib.resources.files("osqp.codegen").joinpath("codegen_src").joinpath("src")
    return sorted(p.name for p in src.iterdir() if p.name.endswith(".c"))
