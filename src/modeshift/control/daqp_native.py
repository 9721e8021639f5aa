"""DAQP callable from compiled (numba ``@njit``) code, with persistent warm-started workspaces.

:class:`~modeshift.control.qp.DaqpBackend` solves each QP through the Python object
``daqp.Model``; this module calls the same C library directly, so that a compiled closed
loop can solve its QPs with no Python call per solve.  The problem is the one of
:mod:`modeshift.control.qp`,

.. math::

    \\min_z \\tfrac12 z^T H z + f^T z \\quad\\text{s.t.}\\quad
    \\ell \\le \\begin{bmatrix} z_{0..n_s-1} \\\\ A z \\end{bmatrix} \\le u,

with the first ``n_s = m - m_A`` rows of the stacked bounds ``lower``/``upper`` (length
``m``) bounding ``z`` directly (DAQP's convention; the MPC stacks ``[lb; bl]`` and
``[ub; bu]``, so ``n_s = n``).

Use
---
Set up in Python, once per QP instance and run; solve from compiled code::

    ws = DaqpWorkspaces(len(qps))
    for i, qp in enumerate(qps):
        ws.setup_qp(i, qp)                      # or ws.setup(i, H, A, f, lower, upper)
    table = ws.table                            # int64 (count, TABLE_WIDTH): what njit code needs

    @nb.njit
    def loop(table, F, LO, UP, Z):
        for i in range(table.shape[0]):         # or numba.prange: workspaces are independent
            flag, iters = daqp_solve(table, i, F[i], LO[i], UP[i], Z[i])

    ws.close()                                  # or ``with DaqpWorkspaces(n) as ws:``

:func:`daqp_solve` performs exactly what ``DaqpBackend.solve_stacked`` makes the Python
interface do: it copies ``f``, ``lower``, ``upper`` into the workspace's persistent arrays
(which the C problem points to), calls ``daqp_update_ldp`` with the mask
``UPDATE_v | UPDATE_d | UPDATE_sense`` (4 | 8 | 16 = 28: what ``Model.update(f=...,
bupper=..., blower=..., sense=...)`` passes), calls ``daqp_solve`` with a result whose
``x``/``lam`` point to persistent buffers (as ``Model.solve`` does), copies ``x`` to
``z_out`` and sets the warm start of the next solve as ``DaqpBackend`` does: ``sense =
(lam != 0)`` after a successful solve (exit flag > 0), all zeros after a failed one.  The
results are therefore bit-identical to ``DaqpBackend`` (same ``z``, exit flag and
iteration count), which ``tests/test_daqp_native.py`` checks on random and on the
recorded MPC QPs.  Set-up mirrors ``DaqpBackend.setup``: a zeroed workspace,
``allocate_daqp_settings`` (defaults), ``setup_daqp_main(qp, work, &t, 0)``, then the
caller's settings written over the defaults.

The library and its layout
--------------------------
The C library is the installed ``daqp`` extension module itself (it exports DAQP's C API):
located with ``importlib.util.find_spec("daqp").origin`` and loaded with
:class:`ctypes.CDLL`.  The :mod:`ctypes` structures below are written for DAQP as built
into the ``daqp`` 0.11.0 wheel, from DAQP's headers (github.com/darnstrom/daqp):
``DAQPProblem``, ``DAQPSettings`` and ``DAQPWorkspace`` after ``include/types.h`` of the
0.11 line (the revision with ``DAQPEqElim`` and the soft-weight arrays ``rho_ls`` ..
``w_us`` at the end of the workspace), ``DAQPResult`` after ``include/daqp/api.h``
(revision 63002e0); which C calls ``Model`` makes, after
``interfaces/daqp-python/daqp.pyx`` (the revision whose ``Model.setup`` calls
``setup_daqp_main(&qp, work, &t, 0)``).  The header revision that could be read
differs from the 0.11.0 build in two places -- the build has a ``presolve`` setting (an ``int``
after ``eq_reduction``) and, in the workspace, ``int outer_iter; DAQPHierarchy
*hierarchy`` after ``bnb`` where the header has ``int nh; int *break_points`` -- so every
offset and size was taken from the DWARF debug information of the installed extension
(``gdb -batch -ex "ptype /o DAQPWorkspace" <daqp .so>``; sizes 80, 136, 64 and 328 bytes),
and the sequence of C calls was confirmed on it with breakpoints: ``daqp.Model()`` calls
``allocate_daqp_settings``; ``setup`` calls ``allocate_daqp_settings`` and
``setup_daqp_main(qp, work, &t, 0)``; ``update(f=, bupper=, blower=, sense=)`` calls
``daqp_update_ldp(28, work, qp)``; ``solve`` calls ``daqp_solve(res, work)``; the
destructor ``free_daqp_workspace`` and ``free_daqp_ldp``.  Only ``qp``, ``n``, ``m``,
``ms`` and ``settings`` of the workspace are read here; the other fields are declared for
the size (the workspace's memory is owned by this module, zeroed as ``Model``'s
``calloc``).

Before the first workspace is made (not at import: ``import modeshift`` works with any
``daqp``, and only a strategy that solves with DAQP needs it), :func:`ensure_daqp` runs
:func:`check_layout` once.  It refuses (:class:`DaqpLayoutError`, one line saying what to
install) a ``daqp`` version other than :data:`SUPPORTED_VERSIONS`, and checks the layout against the library itself:
``daqp_default_settings`` must fill exactly ``sizeof(DAQPSettings)`` bytes (guard bytes
after it stay intact) with the values that ``daqp.Model().settings`` reports, field by
field; a tiny QP set up and solved through these structures must show the right ``n``,
``m``, ``ms``, problem pointer and settings in the workspace, and give the same solution,
multipliers, objective, exit flag and iteration count as ``daqp.Model``.  A mismatch
raises instead of letting DAQP write through a wrong layout.

Calls from compiled code, caching and threads
---------------------------------------------
A :mod:`ctypes` function referenced as a global of an ``@njit`` function is compiled as
its runtime address: numba then refuses to cache the function ("uses dynamic globals").
Here instead the C functions' addresses are stored, as integers, in each row of
:attr:`DaqpWorkspaces.table` (next to the addresses of the workspace, problem, result and
persistent arrays), and small numba intrinsics cast an integer to a typed function
pointer (``int (*)(int, void *, void *)`` for ``daqp_update_ldp``, ``void (*)(void *,
void *)`` for ``daqp_solve``) and call it.  No address is baked into the compiled code,
so every function here is compiled with ``cache=True`` and is loaded from numba's cache in
a new process (``daqp_solve.stats.cache_hits``, tested).

The solve path has no shared mutable state: DAQP's C code in the extension has no static
data (``nm`` lists only the Cython memoryview machinery's), a call touches only its own
workspace, problem, result and arrays, and the compiled code calls the C functions
directly, without the GIL.  Different threads may therefore solve *different* workspaces
at the same time (``numba.prange``, :func:`daqp_solve_batch`; tested against serial
calls); one workspace must never be solved by two threads at once.

Lifetime
--------
The table holds raw addresses of memory owned by the :class:`DaqpWorkspaces` object.
:meth:`DaqpWorkspaces.close` (also on leaving a ``with`` block, and from a finaliser when
the object is collected) frees the DAQP workspaces and zeroes every row of the table in
place; :func:`daqp_solve` on a zeroed row returns :data:`EXIT_NOT_SET_UP` without touching
memory.  A *copy* of the table must not outlive the object.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import importlib.util
import math
import operator
import weakref
from collections.abc import Mapping
from types import TracebackType
from typing import Any

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from ..errors import DependencyError
from .qp import DenseQP

__all__ = [
    "DaqpWorkspaces", "daqp_solve", "daqp_solve_batch", "daqp_dims", "daqp_last_result", "check_layout", "ensure_daqp",
    "library_path", "DaqpLayoutError", "DaqpSetupError", "DAQPProblem", "DAQPSettings", "DAQPResult", "DAQPWorkspace",
    "SUPPORTED_VERSIONS", "TABLE_WIDTH", "UPDATE_MASK", "EXIT_NOT_SET_UP", "EXIT_SIZE_MISMATCH",
]

SUPPORTED_VERSIONS = ("0.11.0",)
"""``daqp`` versions whose C structures match the layouts below."""

UPDATE_MASK = 4 | 8 | 16
"""``DAQP_UPDATE_v | DAQP_UPDATE_d | DAQP_UPDATE_sense``: the mask ``Model.update(f, bupper, blower, sense)`` uses."""

EXIT_NOT_SET_UP = -1000
"""Exit flag of :func:`daqp_solve` on a row that was never set up or was closed (no DAQP call)."""

EXIT_SIZE_MISMATCH = -1001
"""Exit flag of :func:`daqp_solve` when a vector's length does not fit the workspace (no DAQP call)."""


class DaqpLayoutError(DependencyError):
    """The installed DAQP does not match the C structure layouts of this module (message: one line)."""


class DaqpSetupError(RuntimeError):
    """DAQP refused a problem at set-up (negative flag of ``setup_daqp_main``, e.g. a non-convex ``H``)."""


# --------------------------------------------------------------------------- C structures (daqp 0.11.0)

_c_float = ctypes.c_double  # DAQP's c_float (double precision build)
_p_float = ctypes.POINTER(_c_float)
_p_int = ctypes.POINTER(ctypes.c_int)
# the pointers this module sets itself (problem data, result buffers): addresses, set from integers
_addr = ctypes.c_void_p


class DAQPProblem(ctypes.Structure):
    """``DAQPProblem`` (``include/types.h``): the QP's dimensions and pointers to its data (80 bytes)."""

    _fields_ = [
        ("n", ctypes.c_int),
        ("m", ctypes.c_int),
        ("ms", ctypes.c_int),
        ("H", _addr),
        ("f", _addr),
        ("A", _addr),
        ("bupper", _addr),
        ("blower", _addr),
        ("sense", _addr),
        ("break_points", _addr),
        ("nh", ctypes.c_int),
        ("problem_type", ctypes.c_int),
    ]


class DAQPSettings(ctypes.Structure):
    """``DAQPSettings`` (``include/types.h``; ``presolve`` as in the 0.11.0 build): 136 bytes."""

    _fields_ = [
        ("primal_tol", _c_float),
        ("dual_tol", _c_float),
        ("zero_tol", _c_float),
        ("pivot_tol", _c_float),
        ("progress_tol", _c_float),
        ("cycle_tol", ctypes.c_int),
        ("iter_limit", ctypes.c_int),
        ("fval_bound", _c_float),
        ("eps_prox", _c_float),
        ("eta_prox", _c_float),
        ("rho_soft", _c_float),
        ("rel_subopt", _c_float),
        ("abs_subopt", _c_float),
        ("sing_tol", _c_float),
        ("refactor_tol", _c_float),
        ("time_limit", _c_float),
        ("w_soft", _c_float),
        ("eq_reduction", ctypes.c_int),
        ("presolve", ctypes.c_int),
    ]


class DAQPResult(ctypes.Structure):
    """``DAQPResult`` (``include/api.h``): where ``daqp_solve`` reports (64 bytes)."""

    _fields_ = [
        ("x", _addr),
        ("lam", _addr),
        ("fval", _c_float),
        ("soft_slack", _c_float),
        ("exitflag", ctypes.c_int),
        ("iter", ctypes.c_int),
        ("nodes", ctypes.c_int),
        ("solve_time", _c_float),
        ("setup_time", _c_float),
    ]


class DAQPWorkspace(ctypes.Structure):
    """``DAQPWorkspace`` (``include/types.h``; hierarchy fields as in the 0.11.0 build): 328 bytes.

    Pointers to DAQP's internal structures (``DAQPBnB``, ``DAQPHierarchy``, ``DAQPAVI``,
    ``DAQPEqElim``, the timer) are declared ``void *``: they are never followed here.
    """

    _fields_ = [
        ("qp", ctypes.POINTER(DAQPProblem)),
        ("n", ctypes.c_int),
        ("m", ctypes.c_int),
        ("ms", ctypes.c_int),
        ("M", _p_float),
        ("dupper", _p_float),
        ("dlower", _p_float),
        ("Rinv", _p_float),
        ("v", _p_float),
        ("sense", _p_int),
        ("scaling", _p_float),
        ("RinvD", _p_float),
        ("x", _p_float),
        ("xold", _p_float),
        ("lam", _p_float),
        ("lam_star", _p_float),
        ("u", _p_float),
        ("fval", _c_float),
        ("L", _p_float),
        ("D", _p_float),
        ("xldl", _p_float),
        ("zldl", _p_float),
        ("reuse_ind", ctypes.c_int),
        ("WS", _p_int),
        ("n_active", ctypes.c_int),
        ("iterations", ctypes.c_int),
        ("sing_ind", ctypes.c_int),
        ("prox_mask", _p_int),
        ("n_prox", ctypes.c_int),
        ("soft_slack", _c_float),
        ("settings", ctypes.POINTER(DAQPSettings)),
        ("bnb", ctypes.c_void_p),
        ("outer_iter", ctypes.c_int),
        ("hierarchy", ctypes.c_void_p),
        ("avi", ctypes.c_void_p),
        ("eq", ctypes.c_void_p),
        ("timer", ctypes.c_void_p),
        ("Mu", _p_float),
        ("rho_ls", _p_float),
        ("rho_us", _p_float),
        ("w_ls", _p_float),
        ("w_us", _p_float),
        ("state", ctypes.c_int),
    ]


# sizes and offsets read from the DWARF information of the 0.11.0 extension (module docstring)
_EXPECTED_SIZES = {DAQPProblem: 80, DAQPSettings: 136, DAQPResult: 64, DAQPWorkspace: 328}
_EXPECTED_OFFSETS = {
    (DAQPProblem, "sense"): 56, (DAQPProblem, "problem_type"): 76,
    (DAQPSettings, "iter_limit"): 44, (DAQPSettings, "presolve"): 132,
    (DAQPResult, "exitflag"): 32, (DAQPResult, "solve_time"): 48,
    (DAQPWorkspace, "settings"): 224, (DAQPWorkspace, "timer"): 272, (DAQPWorkspace, "state"): 320,
}

# what the compiled code reads from a DAQPResult, in units of its element type
_R_FVAL = DAQPResult.fval.offset // 8
_R_SOFT_SLACK = DAQPResult.soft_slack.offset // 8
_R_EXITFLAG = DAQPResult.exitflag.offset // 4
_R_ITER = DAQPResult.iter.offset // 4
_R_NODES = DAQPResult.nodes.offset // 4
_R_SOLVE_TIME = DAQPResult.solve_time.offset // 8
_R_SETUP_TIME = DAQPResult.setup_time.offset // 8
_R_WORDS = ctypes.sizeof(DAQPResult) // 8

# columns of DaqpWorkspaces.table
(_T_WORK, _T_QP, _T_RES, _T_X, _T_LAM, _T_F, _T_LO, _T_UP, _T_SENSE, _T_N, _T_M, _T_FN_UPDATE, _T_FN_SOLVE
 ) = range(13)
TABLE_WIDTH = 13
"""Columns of :attr:`DaqpWorkspaces.table` (addresses and sizes of one workspace, see :func:`daqp_solve`)."""


# --------------------------------------------------------------------------- the library

def library_path() -> str:
    """Path of the installed ``daqp`` extension module, which exports DAQP's C API.

    Returns
    -------
    str
        ``importlib.util.find_spec("daqp").origin``.
    """
    spec = importlib.util.find_spec("daqp")
    if spec is None or not spec.origin:
        raise DaqpLayoutError("the daqp package is not installed")
    return spec.origin


def _load_library() -> ctypes.CDLL:
    lib = ctypes.CDLL(library_path())
    p_work = ctypes.POINTER(DAQPWorkspace)
    protos: dict[str, tuple[Any, list[Any]]] = {
        "daqp_default_settings": (None, [ctypes.c_void_p]),  # into a guarded buffer (check_layout)
        "allocate_daqp_settings": (None, [p_work]),
        "setup_daqp_main": (ctypes.c_int, [ctypes.POINTER(DAQPProblem), p_work, ctypes.POINTER(_c_float),
                                           ctypes.c_int]),
        "daqp_update_ldp": (ctypes.c_int, [ctypes.c_int, p_work, ctypes.POINTER(DAQPProblem)]),
        "daqp_solve": (None, [ctypes.POINTER(DAQPResult), p_work]),
        "free_daqp_workspace": (None, [p_work]),
        "free_daqp_ldp": (None, [p_work]),
    }
    for name, (restype, argtypes) in protos.items():
        try:
            fn = getattr(lib, name)
        except AttributeError:
            raise DaqpLayoutError(f"{library_path()} does not export {name}") from None
        fn.restype = restype
        fn.argtypes = argtypes
    return lib


def _address(fn: Any) -> int:
    return int(ctypes.cast(fn, ctypes.c_void_p).value or 0)


_STATE: dict[str, Any] = {"lib": None, "checked": False, "error": None, "checking": False}
"""The loaded library (on first use) and the outcome of the one layout check."""


def _lib() -> ctypes.CDLL:
    """DAQP's C library, loaded on first use."""
    if _STATE["lib"] is None:
        _STATE["lib"] = _load_library()
    return _STATE["lib"]


def ensure_daqp() -> None:
    """Check once that the installed DAQP can be called through this module's layouts; raise if not.

    Runs :func:`check_layout` on the first call and remembers its outcome; the first workspace
    (:class:`DaqpWorkspaces`) calls it, so ``import modeshift`` does not need a matching ``daqp``.

    Raises
    ------
    DaqpLayoutError
        Another ``daqp`` version or layout (one line: what is installed, what to install).
    """
    if _STATE["checked"] or _STATE["checking"]:
        if _STATE["error"] is not None:
            raise DaqpLayoutError(_STATE["error"])
        return
    try:
        check_layout()
    except DaqpLayoutError as exc:
        _STATE["error"] = str(exc)
        raise
    finally:
        _STATE["checked"] = True


# --------------------------------------------------------------------------- workspaces

_INT_SETTINGS = {name for name, ctype in DAQPSettings._fields_ if ctype is ctypes.c_int}
_SETTING_NAMES = tuple(name for name, _ in DAQPSettings._fields_)


class _Slot:
    """Memory of one workspace: the C structures and the arrays they point to (kept alive here).

    The float data live in one block (``H``, ``A``, ``f``, ``lower``, ``upper`` and the result
    buffers ``x``, ``lam`` are views of it), so that their addresses are the block's plus offsets.
    """

    def __init__(self, H: np.ndarray, A: np.ndarray | None, f: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 sense: np.ndarray, ms: int):
        n, m = f.shape[0], lower.shape[0]
        nA = 0 if A is None else A.size
        sizes = (n * n, nA, n, m, m, n, max(m, 1))
        block = np.zeros(sum(sizes))
        views = []
        o = 0
        for size in sizes:
            views.append(block[o:o + size])
            o += size
        base = block.ctypes.data
        addr = [base + 8 * sum(sizes[:k]) for k in range(len(sizes))]
        self.block = block
        self.H = views[0].reshape(n, n)
        self.H[:] = H
        self.A = None if A is None else views[1].reshape(A.shape)
        if A is not None:
            self.A[:] = A
        self.f, self.lower, self.upper = views[2], views[3], views[4]
        self.f[:] = f
        self.lower[:] = lower
        self.upper[:] = upper
        self.sense = sense
        sense_addr = sense.ctypes.data
        # result buffers of Model.solve: persistent, zero at set-up
        self.x, self.lam = views[5], views[6]
        self.qp = DAQPProblem(n, m, ms, addr[0], addr[2], addr[1] if A is not None else None,
                              addr[4] if m else None, addr[3] if m else None, sense_addr if m else None, None, 0, 0)
        self.res = DAQPResult()
        self.res.x = addr[5]
        self.res.lam = addr[6] if m else None
        self.work = DAQPWorkspace()  # zeroed, like Model's calloc
        self.live = False  # DAQP holds memory for this workspace (to free)
        self._row_data = [addr[5], addr[6], addr[2], addr[3], addr[4], sense_addr, n, m]

    def row(self) -> list[int]:
        a = ctypes.addressof
        x, lam, f, lower, upper, sense, n, m = self._row_data
        lib = _lib()
        return [a(self.work), a(self.qp), a(self.res), x, lam, f, lower, upper, sense, n, m,
                _address(lib.daqp_update_ldp), _address(lib.daqp_solve)]

    def free(self) -> None:
        if self.live:
            # what Model.__dealloc__ does (the workspace itself is ctypes memory)
            _lib().free_daqp_workspace(ctypes.byref(self.work))
            _lib().free_daqp_ldp(ctypes.byref(self.work))
            self.live = False


def _release(slots: list[_Slot | None], table: np.ndarray) -> None:
    table[:] = 0
    for k, slot in enumerate(slots):
        if slot is not None:
            slot.free()
            slots[k] = None


class DaqpWorkspaces:
    """``count`` independent DAQP workspaces, each with its persistent problem data and warm start.

    Parameters
    ----------
    count : int
        Number of workspaces (QP instances); each is set up with :meth:`setup` or
        :meth:`setup_qp` and then solved from compiled code through :attr:`table`.

    Examples
    --------
    >>> import numpy as np
    >>> from modeshift.control.qp import DenseQP
    >>> qp = DenseQP(np.eye(2), np.array([-2.0, -2.0]), -np.ones(2), np.ones(2),
    ...              np.array([[1.0, 1.0]]), np.array([-10.0]), np.array([1.5]))
    >>> with DaqpWorkspaces(1) as ws:
    ...     _ = ws.setup_qp(0, qp)  # returns DAQP's set-up time
    ...     z, flag, iters = ws.solve(0, qp.f, np.r_[qp.lb, qp.bl], np.r_[qp.ub, qp.bu])
    >>> z.round(6).tolist(), int(flag)
    ([0.75, 0.75], 1)
    """

    def __init__(self, count: int):
        ensure_daqp()
        count = operator.index(count)
        if count < 0:
            raise ValueError(f"count must be >= 0, got {count}")
        self._slots: list[_Slot | None] = [None] * count
        self._table = np.zeros((count, TABLE_WIDTH), dtype=np.int64)
        self._finalizer = weakref.finalize(self, _release, self._slots, self._table)

    # -- set-up

    def setup(self, i: int, H: np.ndarray, A: np.ndarray, f: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              sense: np.ndarray | None = None, settings: Mapping[str, float] | None = None) -> float:
        """Set up workspace ``i`` for a QP (frees what it held before).

        Mirrors ``DaqpBackend.setup``: the data are copied into arrays owned here, the
        workspace gets DAQP's default settings, ``setup_daqp_main`` runs, then ``settings``
        are written over the defaults.

        Parameters
        ----------
        i : int
            Workspace index, ``0 <= i < count``.
        H : ndarray, shape (n, n)
            Symmetric positive definite Hessian.
        A : ndarray, shape (m_A, n)
            General constraint rows (``m_A`` may be 0).
        f : ndarray, shape (n,)
            Linear cost of the first problem.
        lower, upper : ndarray, shape (m,)
            Stacked bounds, ``m >= m_A``: the first ``m - m_A`` rows bound ``z[0..m-m_A-1]``,
            the last ``m_A`` bound ``A z`` (``+-1e20`` or more for none).
        sense : ndarray of int, shape (m,), optional
            Initial constraint flags (DAQP's ``sense``); default all 0.  Kept as the warm start.
        settings : mapping, optional
            DAQP settings by name (fields of :class:`DAQPSettings`), as ``DaqpBackend(**settings)``.

        Returns
        -------
        float
            DAQP's set-up time, s.
        """
        i = self._index(i)
        H = np.array(H, dtype=np.float64, order="C", copy=True)
        A = np.array(A, dtype=np.float64, order="C", copy=True)
        f = np.array(f, dtype=np.float64, copy=True).reshape(-1)
        lower = np.array(lower, dtype=np.float64, copy=True).reshape(-1)
        upper = np.array(upper, dtype=np.float64, copy=True).reshape(-1)
        n = f.shape[0]
        if A.size == 0:
            A = A.reshape(0, n)
        m = lower.shape[0]
        if H.shape != (n, n):
            raise ValueError(f"H must be ({n}, {n}), got {H.shape}")
        if A.ndim != 2 or A.shape[1] != n:
            raise ValueError(f"A must be (m_A, {n}), got {A.shape}")
        mA = A.shape[0]
        if upper.shape[0] != m or m < mA or m - mA > n:
            raise ValueError(f"lower and upper must have the same length m with {mA} <= m <= {n + mA}; "
                             f"got {m} and {upper.shape[0]}")
        if sense is None:
            sense_a = np.zeros(m, dtype=np.intc)
        else:
            sense_a = np.array(sense, dtype=np.intc, copy=True).reshape(-1)
            if sense_a.shape[0] != m:
                raise ValueError(f"sense must have length {m}, got {sense_a.shape[0]}")
        new_settings = _checked_settings(settings)
        self._free_slot(i)
        slot = _Slot(H, A if mA else None, f, lower, upper, sense_a, m - mA)
        self._slots[i] = slot
        work = ctypes.byref(slot.work)
        _lib().allocate_daqp_settings(work)
        slot.live = True
        t = _c_float(0.0)
        flag = _lib().setup_daqp_main(ctypes.byref(slot.qp), work, ctypes.byref(t), 0)
        if flag < 0:
            self._free_slot(i)
            raise DaqpSetupError(f"DAQP refused the QP of workspace {i} at set-up (flag {flag})")
        s = slot.work.settings.contents
        for name, value in new_settings.items():
            setattr(s, name, value)
        self._table[i] = slot.row()
        return float(t.value)

    def setup_qp(self, i: int, qp: DenseQP, settings: Mapping[str, float] | None = None) -> float:
        """Set up workspace ``i`` for a :class:`~modeshift.control.qp.DenseQP`, as ``DaqpBackend.setup(qp)``.

        Parameters
        ----------
        i : int
            Workspace index.
        qp : DenseQP
            Problem; its vectors are the first data, bounds stacked as ``[lb; bl]``, ``[ub; bu]``.
        settings : mapping, optional
            DAQP settings by name.

        Returns
        -------
        float
            DAQP's set-up time, s.
        """
        return self.setup(i, qp.H, qp.A, qp.f, np.concatenate([qp.lb, qp.bl]), np.concatenate([qp.ub, qp.bu]),
                          settings=settings)

    # -- access

    @property
    def count(self) -> int:
        """Number of workspaces."""
        return len(self._slots)

    @property
    def table(self) -> np.ndarray:
        """int64 array (count, :data:`TABLE_WIDTH`): per workspace the addresses and sizes :func:`daqp_solve` needs.

        A row is zero until its workspace is set up, and again after :meth:`close`.  The
        array is owned by this object: pass it to compiled code, do not keep copies.
        """
        return self._table

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran (or the finaliser)."""
        return not self._finalizer.alive

    def is_set_up(self, i: int) -> bool:
        """Whether workspace ``i`` holds a problem.

        Parameters
        ----------
        i : int
            Workspace index.
        """
        i = self._index(i)
        return self._slots[i] is not None

    def n_var(self, i: int) -> int:
        """Number of variables of workspace ``i``.

        Parameters
        ----------
        i : int
            Workspace index.
        """
        return int(self._slot(i).f.shape[0])

    def n_con(self, i: int) -> int:
        """Number of stacked bounds ``m`` of workspace ``i`` (simple bounds and rows of ``A``).

        Parameters
        ----------
        i : int
            Workspace index.
        """
        return int(self._slot(i).lower.shape[0])

    def sense(self, i: int) -> np.ndarray:
        """The warm start of workspace ``i`` (its persistent ``sense`` array, int32, writable view).

        Parameters
        ----------
        i : int
            Workspace index.
        """
        return self._slot(i).sense

    def multipliers(self, i: int) -> np.ndarray:
        """The dual solution of the last solve of workspace ``i`` (persistent buffer, read it, do not keep it).

        Parameters
        ----------
        i : int
            Workspace index.
        """
        slot = self._slot(i)
        return slot.lam[: slot.lower.shape[0]]

    def last_result(self, i: int) -> dict[str, float]:
        """DAQP's report of the last solve of workspace ``i``.

        Parameters
        ----------
        i : int
            Workspace index.

        Returns
        -------
        dict
            ``exitflag``, ``iterations``, ``nodes``, ``fval``, ``soft_slack``, ``solve_time`` (s).
        """
        r = self._slot(i).res
        return {"exitflag": int(r.exitflag), "iterations": int(r.iter), "nodes": int(r.nodes),
                "fval": float(r.fval), "soft_slack": float(r.soft_slack), "solve_time": float(r.solve_time)}

    def settings(self, i: int) -> dict[str, float]:
        """Settings of workspace ``i`` as DAQP holds them (the keys of ``daqp.Model().settings``).

        Parameters
        ----------
        i : int
            Workspace index.
        """
        s = self._slot(i).work.settings.contents
        return {name: getattr(s, name) for name in _SETTING_NAMES}

    def solve(self, i: int, f: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, int, int]:
        """One solve of workspace ``i`` from Python (through the compiled :func:`daqp_solve`).

        Parameters
        ----------
        i : int
            Workspace index.
        f : ndarray, shape (n,)
            Linear cost.
        lower, upper : ndarray, shape (m,)
            Stacked bounds.

        Returns
        -------
        z : ndarray, shape (n,)
            Primal solution (DAQP's iterate also when the solve failed).
        exitflag : int
            DAQP's exit flag (> 0: solved), or :data:`EXIT_SIZE_MISMATCH`.
        iterations : int
        """
        i = self._index(i)
        slot = self._slot(i)
        z = np.empty(slot.f.shape[0])
        flag, iters = daqp_solve(self._table, i, np.ascontiguousarray(f, dtype=np.float64),
                                 np.ascontiguousarray(lower, dtype=np.float64),
                                 np.ascontiguousarray(upper, dtype=np.float64), z)
        return z, int(flag), int(iters)

    # -- lifetime

    def close(self) -> None:
        """Free every DAQP workspace now and zero :attr:`table` (idempotent)."""
        self._finalizer()

    def __enter__(self) -> DaqpWorkspaces:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __len__(self) -> int:
        return len(self._slots)

    def __repr__(self) -> str:
        state = "closed" if self.closed else f"{sum(s is not None for s in self._slots)} set up"
        return f"DaqpWorkspaces({self.count}; {state})"

    # -- internals

    def _index(self, i: int) -> int:
        i = operator.index(i)
        if not 0 <= i < len(self._slots):
            raise IndexError(f"workspace {i} out of range 0..{len(self._slots) - 1}")
        if self.closed:
            raise RuntimeError("DaqpWorkspaces is closed")
        return i

    def _slot(self, i: int) -> _Slot:
        slot = self._slots[self._index(i)]
        if slot is None:
            raise RuntimeError(f"workspace {i} is not set up")
        return slot

    def _free_slot(self, i: int) -> None:
        self._table[i] = 0
        slot = self._slots[i]
        if slot is not None:
            slot.free()
            self._slots[i] = None


def _checked_settings(settings: Mapping[str, float] | None) -> dict[str, float | int]:
    out: dict[str, float | int] = {}
    for name, value in (settings or {}).items():
        if name not in _SETTING_NAMES:
            raise ValueError(f"unknown DAQP setting {name!r}; known: {', '.join(_SETTING_NAMES)}")
        out[name] = operator.index(value) if name in _INT_SETTINGS else float(value)
    return out


# --------------------------------------------------------------------------- compiled calls

@intrinsic
def _voidptr(typingctx, addr):  # pragma: no cover - compiled
    """``(void *) addr`` for an integer address."""
    if not isinstance(addr, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(addr), codegen


def _memory_intrinsics(nbtype: types.Type, irtype: ir.Type) -> tuple[Any, Any]:
    """A load and a store of ``nbtype`` at ``addr + index * size`` for an integer address (no array view:
    the compiled loop runs without the reference-counting runtime, which ``numba.carray`` needs)."""

    @intrinsic
    def load(typingctx, addr, index):  # pragma: no cover - compiled
        if not (isinstance(addr, types.Integer) and isinstance(index, types.Integer)):
            return None

        def codegen(context, builder, signature, args):
            ptr = builder.inttoptr(args[0], irtype.as_pointer())
            idx = context.cast(builder, args[1], signature.args[1], types.intp)
            return builder.load(builder.gep(ptr, [idx]))

        return nbtype(addr, index), codegen

    @intrinsic
    def store(typingctx, addr, index, value):  # pragma: no cover - compiled
        if not (isinstance(addr, types.Integer) and isinstance(index, types.Integer)):
            return None

        def codegen(context, builder, signature, args):
            ptr = builder.inttoptr(args[0], irtype.as_pointer())
            idx = context.cast(builder, args[1], signature.args[1], types.intp)
            val = context.cast(builder, args[2], signature.args[2], nbtype)
            builder.store(val, builder.gep(ptr, [idx]))
            return context.get_dummy_value()

        return types.none(addr, index, value), codegen

    return load, store


_load_f64, _store_f64 = _memory_intrinsics(types.float64, ir.DoubleType())
_load_i32, _store_i32 = _memory_intrinsics(types.int32, ir.IntType(32))


@intrinsic
def _call_update_ldp(typingctx, fn, mask, work, qp):  # pragma: no cover - compiled
    """``((int (*)(int, DAQPWorkspace *, DAQPProblem *)) fn)(mask, work, qp)``: ``daqp_update_ldp``."""
    if not all(isinstance(a, types.Integer) for a in (fn, mask, work, qp)):
        return None

    def codegen(context, builder, signature, args):
        i32 = ir.IntType(32)
        vp = cgutils.voidptr_t
        fnty = ir.FunctionType(i32, [i32, vp, vp])
        fptr = builder.inttoptr(args[0], fnty.as_pointer())
        m = context.cast(builder, args[1], signature.args[1], types.int32)
        return builder.call(fptr, [m, builder.inttoptr(args[2], vp), builder.inttoptr(args[3], vp)])

    return types.int32(fn, mask, work, qp), codegen


@intrinsic
def _call_solve(typingctx, fn, res, work):  # pragma: no cover - compiled
    """``((void (*)(DAQPResult *, DAQPWorkspace *)) fn)(res, work)``: ``daqp_solve``."""
    if not all(isinstance(a, types.Integer) for a in (fn, res, work)):
        return None

    def codegen(context, builder, signature, args):
        vp = cgutils.voidptr_t
        fnty = ir.FunctionType(ir.VoidType(), [vp, vp])
        fptr = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(fptr, [builder.inttoptr(args[1], vp), builder.inttoptr(args[2], vp)])
        return context.get_dummy_value()

    return types.none(fn, res, work), codegen


@nb.njit(cache=True, nogil=True)
def daqp_solve(table, i, f, lower, upper, z_out):  # pragma: no cover - compiled; covered by the tests
    """Solve workspace ``i`` for new vectors, warm-started; callable from ``@njit`` code.

    Copies ``f``, ``lower``, ``upper`` into the workspace, calls ``daqp_update_ldp`` with
    :data:`UPDATE_MASK` and ``daqp_solve``, writes the primal solution into ``z_out[:n]``
    (DAQP's iterate also when the solve failed, as ``DaqpBackend``) and sets the warm start
    of the next solve: the active set ``lam != 0`` on success (exit flag > 0), zeros on
    failure.  No Python call; safe in ``numba.prange`` over *distinct* workspaces.

    Parameters
    ----------
    table : ndarray of int64, shape (count, TABLE_WIDTH)
        :attr:`DaqpWorkspaces.table`.
    i : int
        Workspace index (row of ``table``).
    f : ndarray of float64, shape (n,)
        Linear cost.
    lower, upper : ndarray of float64, shape (m,)
        Stacked bounds (simple bounds first, then the rows of ``A``).
    z_out : ndarray of float64, shape (>= n,)
        Receives the solution.

    Returns
    -------
    exitflag : int32
        DAQP's exit flag (1 optimal, 2 soft-optimal, < 0 failed: -1 infeasible, ...), or
        :data:`EXIT_NOT_SET_UP` / :data:`EXIT_SIZE_MISMATCH` (then nothing was called or changed).
    iterations : int32
        DAQP's iteration count (0 with the two codes above).
    """
    work = table[i, _T_WORK]
    if work == 0:
        return np.int32(EXIT_NOT_SET_UP), np.int32(0)
    n = table[i, _T_N]
    m = table[i, _T_M]
    if f.shape[0] != n or lower.shape[0] != m or upper.shape[0] != m or z_out.shape[0] < n:
        return np.int32(EXIT_SIZE_MISMATCH), np.int32(0)
    a_f, a_lo, a_up = table[i, _T_F], table[i, _T_LO], table[i, _T_UP]
    for k in range(n):
        _store_f64(a_f, k, f[k])
    for k in range(m):
        _store_f64(a_lo, k, lower[k])
        _store_f64(a_up, k, upper[k])
    # Model.update(f=, bupper=, blower=, sense=): its flag is not looked at (as DaqpBackend)
    _call_update_ldp(table[i, _T_FN_UPDATE], UPDATE_MASK, work, table[i, _T_QP])
    # Model.solve: a fresh DAQPResult around the persistent x and lam buffers
    res = table[i, _T_RES]
    _store_f64(res, _R_FVAL, 0.0)
    _store_f64(res, _R_SOFT_SLACK, 0.0)
    _store_i32(res, _R_EXITFLAG, 0)
    _store_i32(res, _R_ITER, 0)
    _store_i32(res, _R_NODES, 0)
    _store_f64(res, _R_SOLVE_TIME, 0.0)
    _store_f64(res, _R_SETUP_TIME, 0.0)
    _call_solve(table[i, _T_FN_SOLVE], res, work)
    flag = _load_i32(res, _R_EXITFLAG)
    iters = _load_i32(res, _R_ITER)
    a_x = table[i, _T_X]
    for k in range(n):
        z_out[k] = _load_f64(a_x, k)
    a_s = table[i, _T_SENSE]
    if flag > 0:
        a_lam = table[i, _T_LAM]
        for k in range(m):
            _store_i32(a_s, k, 1 if _load_f64(a_lam, k) != 0.0 else 0)
    else:
        for k in range(m):
            _store_i32(a_s, k, 0)
    return flag, iters


@nb.njit(cache=True, nogil=True)
def daqp_dims(table, i):  # pragma: no cover - compiled; covered by the tests
    """``(n, m)`` of workspace ``i`` (variables, stacked bounds), from compiled code; ``(0, 0)`` if not set up.

    Parameters
    ----------
    table : ndarray of int64, shape (count, TABLE_WIDTH)
        :attr:`DaqpWorkspaces.table`.
    i : int
        Workspace index.
    """
    return table[i, _T_N], table[i, _T_M]


@nb.njit(cache=True, nogil=True)
def daqp_last_result(table, i):  # pragma: no cover - compiled; covered by the tests
    """DAQP's report of the last solve of workspace ``i``, from compiled code.

    Parameters
    ----------
    table : ndarray of int64, shape (count, TABLE_WIDTH)
        :attr:`DaqpWorkspaces.table`.
    i : int
        Workspace index.

    Returns
    -------
    exitflag : int32
    iterations : int32
    fval : float
        Objective value.
    solve_time : float
        DAQP's own solve time, s (``clock_gettime`` inside ``daqp_solve``).
    """
    res = table[i, _T_RES]
    if table[i, _T_WORK] == 0 or res == 0:
        return np.int32(EXIT_NOT_SET_UP), np.int32(0), math.nan, math.nan
    return (_load_i32(res, _R_EXITFLAG), _load_i32(res, _R_ITER), _load_f64(res, _R_FVAL),
            _load_f64(res, _R_SOLVE_TIME))


@nb.njit(cache=True, parallel=True)
def daqp_solve_batch(table, idx, F, LO, UP, Z, flags, iters):  # pragma: no cover - compiled; covered by the tests
    """Solve workspaces ``idx[k]`` with the vectors of row ``k``, in parallel (``numba.prange``).

    Parameters
    ----------
    table : ndarray of int64, shape (count, TABLE_WIDTH)
        :attr:`DaqpWorkspaces.table`.
    idx : ndarray of int64, shape (K,)
        Distinct workspace indices (a workspace must not be solved by two threads at once).
    F : ndarray of float64, shape (K, >= n)
        Linear costs (row ``k`` holds workspace ``idx[k]``'s in its first ``n`` entries:
        workspaces of different sizes share padded arrays).
    LO, UP : ndarray of float64, shape (K, >= m)
        Stacked bounds, likewise in the first ``m`` entries of each row.
    Z : ndarray of float64, shape (K, >= n)
        Receives the solutions (first ``n`` entries of each row).
    flags, iters : ndarray of int32, shape (K,)
        Receive the exit flags and iteration counts (see :func:`daqp_solve`).
    """
    K = idx.shape[0]
    if F.shape[0] < K or LO.shape[0] < K or UP.shape[0] < K or Z.shape[0] < K or flags.shape[0] < K \
            or iters.shape[0] < K:
        raise ValueError("F, LO, UP, Z, flags and iters need a row for every entry of idx")
    seen = np.zeros(table.shape[0], dtype=np.bool_)
    for k in range(K):
        j = idx[k]
        if j < 0 or j >= table.shape[0]:
            raise IndexError("workspace index out of range")
        if seen[j]:
            raise ValueError("a workspace appears twice in idx")
        seen[j] = True
    for k in nb.prange(K):
        j = idx[k]
        n = table[j, _T_N]
        m = table[j, _T_M]
        flags[k], iters[k] = daqp_solve(table, j, F[k, :n], LO[k, :m], UP[k, :m], Z[k])


# --------------------------------------------------------------------------- load-time check

def _solve_ctypes(slot: _Slot, f: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[int, int]:
    """The sequence of :func:`daqp_solve` through ctypes (used by the load-time check only)."""
    slot.f[:] = f
    slot.lower[:] = lower
    slot.upper[:] = upper
    _lib().daqp_update_ldp(UPDATE_MASK, ctypes.byref(slot.work), ctypes.byref(slot.qp))
    r = slot.res
    r.fval = r.soft_slack = r.solve_time = r.setup_time = 0.0
    r.exitflag = r.iter = r.nodes = 0
    _lib().daqp_solve(ctypes.byref(r), ctypes.byref(slot.work))
    if r.exitflag > 0:
        slot.sense[:] = slot.lam[: slot.sense.shape[0]] != 0.0
    else:
        slot.sense[:] = 0
    return int(r.exitflag), int(r.iter)


def check_layout() -> None:
    """Check that the installed DAQP matches this module's structures (:func:`ensure_daqp` runs it once).

    Raises
    ------
    DaqpLayoutError
        On an unsupported ``daqp`` version, a structure whose size or offsets differ from
        the 0.11.0 build, default settings that differ from ``daqp.Model().settings``, or a
        tiny QP whose workspace or result through these structures differs from ``daqp.Model``'s.
    """
    before = _STATE["checking"]
    _STATE["checking"] = True  # the test QP's workspace must not start a check of its own
    try:
        _check_layout()
    finally:
        _STATE["checking"] = before


def _check_layout() -> None:
    import daqp

    try:
        version = importlib.metadata.version("daqp")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    if version not in SUPPORTED_VERSIONS:
        raise DaqpLayoutError(f"daqp {version} is installed; the constrained MPCs call DAQP through the C structure "
                              f"layouts of daqp {', '.join(SUPPORTED_VERSIONS)} and refuse another; allowed: "
                              f"pip install daqp=={SUPPORTED_VERSIONS[0]}, or controller.qp_solver = \"osqp\"")
    for struct, size in _EXPECTED_SIZES.items():
        if ctypes.sizeof(struct) != size:
            raise DaqpLayoutError(f"sizeof({struct.__name__}) is {ctypes.sizeof(struct)}, expected {size}")
    for (struct, field), offset in _EXPECTED_OFFSETS.items():
        if getattr(struct, field).offset != offset:
            raise DaqpLayoutError(f"{struct.__name__}.{field} at {getattr(struct, field).offset}, expected {offset}")

    # default settings: exactly sizeof(DAQPSettings) bytes written, field by field as Model reports
    size = ctypes.sizeof(DAQPSettings)
    guard = 64
    buf = (ctypes.c_ubyte * (size + guard))(*([0xA5] * (size + guard)))
    _lib().daqp_default_settings(ctypes.addressof(buf))
    if bytes(buf[size:]) != bytes([0xA5] * guard):
        raise DaqpLayoutError("daqp_default_settings writes past sizeof(DAQPSettings): the layout differs")
    ours = DAQPSettings.from_buffer(buf)
    model = daqp.Model()
    theirs = dict(model.settings)
    if set(theirs) != set(_SETTING_NAMES):
        raise DaqpLayoutError(f"daqp.Model().settings has the fields {sorted(theirs)}, this layout "
                              f"{sorted(_SETTING_NAMES)}")
    for name in _SETTING_NAMES:
        if getattr(ours, name) != theirs[name]:
            raise DaqpLayoutError(f"default setting {name}: {getattr(ours, name)!r} through this layout, "
                                  f"{theirs[name]!r} from daqp.Model")

    # a tiny QP through these structures and through daqp.Model: same workspace fields and results
    H = np.array([[2.0, 0.5], [0.5, 1.0]])
    A = np.array([[1.0, 1.0]])
    f = np.array([-3.0, -2.0])
    lower = np.array([-1.0, -1.0, -10.0])
    upper = np.array([1.0, 1.0, 1.2])
    ws = DaqpWorkspaces(1)
    try:
        ws.setup(0, H, A, f, lower, upper)
        slot = ws._slot(0)
        w = slot.work
        if (w.n, w.m, w.ms) != (2, 3, 2) or ctypes.cast(w.qp, ctypes.c_void_p).value != ctypes.addressof(slot.qp):
            raise DaqpLayoutError(f"workspace after set-up: n, m, ms = {w.n}, {w.m}, {w.ms} (expected 2, 3, 2) "
                                  "or a wrong problem pointer")
        if not w.settings or ws.settings(0) != theirs:
            raise DaqpLayoutError("workspace settings after set-up differ from DAQP's defaults")
        mdl = daqp.Model()
        mdl.setup(H.copy(), f.copy(), A.copy(), upper.copy(), lower.copy(), np.zeros(3, dtype=np.intc))
        sense = np.zeros(3, dtype=np.intc)
        for f_k in (f, np.array([-0.5, 3.0])):
            flag, iters = _solve_ctypes(slot, f_k, lower, upper)
            mdl.update(f=f_k.copy(), bupper=upper.copy(), blower=lower.copy(), sense=sense)
            x, fval, mflag, info = mdl.solve()
            sense = (np.asarray(info["lam"]) != 0).astype(np.intc)
            r = slot.res
            same = (flag == mflag and iters == info["iterations"] and r.fval == fval
                    and np.array_equal(slot.x, x) and np.array_equal(slot.lam[:3], info["lam"]))
            if not same or mflag != 1:
                raise DaqpLayoutError("a test QP solved through this module's structures differs from daqp.Model "
                                      f"(flag {flag} vs {mflag}, iterations {iters} vs {info['iterations']})")
    finally:
        ws.close()

