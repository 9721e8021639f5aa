"""The closed loop of a transition batch, run by the core's C (``csrc/loop/transition.c``).

:func:`run_native` hands a built-in strategy's batch to ``ms_loop_run`` (``ms_loop.h``), which runs each
scenario's whole horizon in C -- sensors, the strategy's C (``ms_sim_strategy_step``), the command
checks, the plant, the failure checks, the metrics accumulator, the recorded rows.  cffi releases the
interpreter's lock during the call, so the scenarios of a batch are split over ``threads`` threads, each
running a contiguous range of them.

:func:`run_python` runs the same loop for a strategy written in Python: the batch sample by sample, the C's
``ms_loop_sample_sense`` (the demand and the speed readings of every scenario), then the strategy's ``step``
in Python, then ``ms_loop_sample_advance`` (the same command checks, plant, failure checks, metrics and
recorded rows as ``ms_loop_run``'s sample, the same C functions), so both give the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..control import layout as C
from ..native import ffi, lib, run_split
from . import loop

__all__ = ["run_native", "run_python", "strategy_rows", "RunPlan"]

# the loop's constants are the C's (ms_loop.h)
assert (loop.N_INFO, loop.N_DRV, loop.N_REC, loop.N_REC_ENERGY, loop.N_REC1) == (
    lib.MS_N_INFO, lib.MS_N_DRV, lib.MS_N_REC, lib.MS_N_REC_ENERGY, lib.MS_N_REC1)
assert (loop.ST_OVERFLOW, loop.I_MIN_V, loop.D_V_MAX) == (lib.MS_ST_OVERFLOW, lib.MS_I_MIN_V, lib.MS_D_V_MAX)


_F8, _I8 = np.dtype(np.float64), np.dtype(np.int64)


def _ptr(ctype: str, a: np.ndarray, dtype: object, ncols: int | None = None) -> object:
    """``a``'s memory as a C array of ``ctype`` (it keeps ``a`` alive), after checking that the C may index it by
    rows."""
    if not (a.flags.c_contiguous and (a.dtype is dtype or a.dtype == dtype) and (ncols is None or a.shape[1] == ncols)):
        raise ValueError(f"closed loop: an array of shape {a.shape} and type {a.dtype} is not a C-contiguous "
                         f"{np.dtype(dtype)} table{'' if ncols is None else f' of {ncols} columns'}")
    return ffi.from_buffer(_ARRAY_OF.get(ctype) or f"{ctype}[]", a)


_ARRAY_OF = {c: f"{c}[]" for c in ("double", "int64_t", "ms_plant_params", "ms_plant_state", "ms_plant_out",
                                   "ms_metrics_state", "ms_metrics_result")}
"""The C array type of each element type :func:`_ptr` is asked for (made once)."""


def _keep(keep: list, c: object) -> object:
    """``c``, kept alive in ``keep`` (a struct field pointing into ``c`` does not keep it)."""
    keep.append(c)
    return c


def strategy_rows(b: object, keep: list, kinds: tuple[int, int, int], SP: np.ndarray, SS: np.ndarray,
                  LP: np.ndarray, LS: np.ndarray, LI: np.ndarray, PP: np.ndarray, PS: np.ndarray) -> None:
    """The fields a closed loop's batch struct shares (``ms_loop_batch``, ``ms_cycle_batch``): the strategy's kinds
    and rows and the plant's, each checked (:func:`_ptr`) and kept alive in ``keep``.

    Parameters
    ----------
    b : cffi pointer
        The batch struct.
    keep : list
        Receives the C arrays the struct points into (alive while it lives).
    kinds : tuple of int
        The law's number, the estimator's and the limiter's kinds.
    SP, SS, LP, LS, LI : ndarray
        The strategy's constants and memory, the law's constants, memory and integer memory (one row a scenario).
    PP, PS : ndarray
        The plant's parameters and states (structured, one a scenario).
    """
    law, est, lim = kinds
    b.law, b.est_kind, b.lim_kind = int(law), int(est), int(lim)
    b.n_lp, b.n_ls, b.n_li = LP.shape[1], LS.shape[1], LI.shape[1]
    c = (_ptr("double", SP, _F8, C.N_SP), _ptr("double", SS, _F8, C.N_SS), _ptr("double", LP, _F8),
         _ptr("double", LS, _F8), _ptr("int64_t", LI, _I8), _ptr("ms_plant_params", PP, PP.dtype),
         _ptr("ms_plant_state", PS, PS.dtype))
    keep.extend(c)
    b.SP, b.SS, b.LP, b.LS, b.LI, b.PP, b.PS = c


def _batch(kinds: tuple[int, int, int], SP: np.ndarray, SS: np.ndarray, LP: np.ndarray, LS: np.ndarray,
           LI: np.ndarray, PP: np.ndarray, PS: np.ndarray, DRV: np.ndarray, seed: int, N: int, Ts: float,
           energies: bool, record: bool, post: float, post_x: float, sos: np.ndarray, REC: np.ndarray,
           REC1: np.ndarray, MSt: np.ndarray, INFO: np.ndarray, RES: np.ndarray, OUT: np.ndarray | None) -> tuple:
    """The ``ms_loop_batch`` of the arrays (checked) and the list that keeps its C arrays alive (``OUT`` None: the
    plant's sample outputs are not kept)."""
    B = PP.shape[0]
    b = ffi.new("ms_loop_batch *")
    keep: list = []  # the C arrays the struct points into, alive until the run returns
    strategy_rows(b, keep, kinds, SP, SS, LP, LS, LI, PP, PS)
    b.OUT = ffi.NULL if OUT is None else _keep(keep, _ptr("ms_plant_out", OUT, OUT.dtype))
    c = (_ptr("double", DRV, _F8, loop.N_DRV), _ptr("double", sos, _F8, 6), _ptr("double", REC, _F8),
         _ptr("double", REC1, _F8), _ptr("ms_metrics_state", MSt, MSt.dtype), _ptr("double", INFO, _F8, loop.N_INFO),
         _ptr("ms_metrics_result", RES, RES.dtype))
    keep.extend(c)
    b.DRV, b.sos, b.REC, b.REC1, b.MS, b.INFO, b.RES = c
    b.seed, b.N, b.Ts = int(seed), int(N), float(Ts)
    b.energies, b.record = int(bool(energies)), int(bool(record))
    b.post, b.post_x = float(post), float(post_x)
    b.n_rec = REC.shape[1]
    for a in (SS, LS, LP, LI, MSt, INFO, RES, PS, PP, DRV) + (() if OUT is None else (OUT,)):
        if a.shape[0] != B:
            raise ValueError(f"closed loop: an array of {a.shape[0]} rows for a batch of {B}")
    b.B = B
    return b, keep


def run_native(kinds: tuple[int, int, int], SP: np.ndarray, SS: np.ndarray, LP: np.ndarray, LS: np.ndarray,
               LI: np.ndarray, PP: np.ndarray, PS: np.ndarray, DRV: np.ndarray, seed: int, N: int, Ts: float,
               energies: bool, record: bool, post: float, post_x: float, sos: np.ndarray, REC: np.ndarray,
               REC1: np.ndarray, MSt: np.ndarray, INFO: np.ndarray, RES: np.ndarray, OUT: np.ndarray | None,
               threads: int = 1) -> None:
    """Run every scenario of the batch; the results land in ``PS``, ``OUT``, ``REC``, ``REC1``, ``MSt``,
    ``INFO``, ``RES`` (and the strategy's ``SS``, ``LS``), as :func:`run_python` leaves them.

    Parameters
    ----------
    kinds : tuple of int
        The strategy's law number, estimator and limiter kinds (:attr:`~modeshift.control.Strategy.kinds`).
    SP, SS, LP, LS, LI : ndarray
        The strategy's and the law's rows (``LI`` of int64), one per scenario.
    PP, PS : ndarray
        The plant's parameters and states (records of ``ms_plant_params``, ``ms_plant_state``), one per scenario.
    OUT : ndarray or None
        The plant's sample outputs (``ms_plant_out`` records, 8 kB each with the accelerometer's samples), one per
        scenario, left with each one's last sample; None: each thread's one record on its stack (a run that
        does not read them after: no memory per scenario).
    DRV : ndarray, shape (B, N_DRV)
        The driver's demand and the physical limits of each scenario (:mod:`.loop`).
    seed : int
        The sensors' noise seed.
    N : int
        Samples of the horizon.
    Ts : float
        Sample time, s.
    energies, record : bool
        Book the energies; keep the trajectories in ``REC`` and ``REC1``.
    post, post_x : float
        The comfort window after lock-up, s, and its extension (:mod:`modeshift.metrics.stream`).
    sos : ndarray, shape (7, 6)
        The comfort filters (:func:`modeshift.metrics.cabin.comfort_filters`).
    REC, REC1 : ndarray
        The per-sample and per-instant trajectory rows (:data:`.loop.N_REC`, :data:`.loop.N_REC1` columns).
    MSt, RES : ndarray
        The metrics accumulators and their results (records of ``ms_metrics_state``, ``ms_metrics_result``).
    INFO : ndarray, shape (B, N_INFO)
        Each scenario's outcome (status, failure time, rolled back, stalled, lowest speed).
    threads : int
        Threads the scenarios are split over (1: the caller's thread alone, e.g. with a Python QP solver).
    """
    b, keep = _batch(kinds, SP, SS, LP, LS, LI, PP, PS, DRV, seed, N, Ts, energies, record, post, post_x, sos, REC,
                     REC1, MSt, INFO, RES, OUT)
    B = PP.shape[0]
    run_split(lib.ms_loop_run, b, B, int(threads))


class RunPlan:
    """A small batch's run of a designed strategy, planned once: its ``ms_loop_batch`` with the constant fields
    filled (the strategy's and the plant's constants, the horizon, the comfort filters: pointers into read-only
    arrays it keeps), and one block of bytes laid out as every array the run writes (:data:`FIELDS`), with their
    values at the start (the strategy's rows after its reset, the plant states, metrics accumulators, run info and
    results zero, the recorded rows NaN).  A run copies the block and the struct (two copies, no per-array
    allocation or check: every array was checked once, by :func:`_batch`, in the plan) and points the struct into
    the copy; the numbers are those of :func:`run_native` on the same arrays.

    Parameters
    ----------
    kinds : tuple of int
        The strategy's law number, estimator and limiter kinds.
    SP, LP : ndarray
        The strategy's and the law's constants (kept, read-only).
    SS, LS, LI : ndarray
        The strategy's, the law's and the law's integer memory at the start of a run (copied into the block).
    PP, DRV, sos : ndarray
        The plant's parameters, the driver's and the limits' rows, the comfort filters (kept, read-only).
    N : int
        Samples of the horizon.
    Ts : float
        Sample time, s.
    energies, record : bool
        Book the energies; keep the trajectories (else the recorded rows are a one-sample stub, as
        :func:`run_native` is given them).
    post, post_x : float
        The comfort window after lock-up and its extension, s.
    """

    FIELDS = ("SS", "LS", "LI", "PS", "MS", "INFO", "RES", "REC", "REC1")
    """The arrays a run writes, in the block's order (the names of :attr:`dtype`'s fields)."""

    def __init__(self, kinds: tuple[int, int, int], SP: np.ndarray, LP: np.ndarray, SS: np.ndarray, LS: np.ndarray,
                 LI: np.ndarray, PP: np.ndarray, DRV: np.ndarray, sos: np.ndarray, N: int, Ts: float, energies: bool,
                 record: bool, post: float, post_x: float):
        from ..metrics import stream as MS
        from ..plant import layout as PL

        B = PP.shape[0]
        nrec = loop.N_REC_ENERGY if energies else loop.N_REC
        rec, rec1 = ((B, nrec, N), (B, loop.N_REC1, N + 1)) if record else ((1, nrec, 1), (1, loop.N_REC1, 1))
        self.B = B
        self.dtype = np.dtype([("SS", _F8, SS.shape), ("LS", _F8, LS.shape), ("LI", _I8, LI.shape),
                               ("PS", PL.STATE_DTYPE, (B,)), ("MS", MS.STATE_DTYPE, (B,)),
                               ("INFO", _F8, (B, loop.N_INFO)), ("RES", MS.RESULT_DTYPE, (B,)), ("REC", _F8, rec),
                               ("REC1", _F8, rec1)])
        if self.dtype.itemsize % 8 or any(self.dtype.fields[k][1] % 8 for k in self.FIELDS):
            raise RuntimeError("closed loop: a run's block with an array not on an 8-byte boundary")
        self._offsets = tuple(self.dtype.fields[k][1] // 8 for k in self.FIELDS)  # in doubles
        init = np.zeros(self.dtype.itemsize, np.uint8)
        a = np.ndarray((), self.dtype, init)
        a["SS"], a["LS"], a["LI"] = SS, LS, LI
        if record:
            a["REC"].fill(np.nan)
            a["REC1"].fill(np.nan)
        # the struct's constant fields, every array checked as run_native checks them (those of the block too)
        self._template, _ = _batch(kinds, SP, a["SS"], LP, a["LS"], a["LI"], PP, a["PS"], DRV, 0, N, Ts, energies,
                                   record, post, post_x, sos, a["REC"], a["REC1"], a["MS"], a["INFO"], a["RES"], None)
        for f in self.FIELDS:  # pointed into each run's own block; the constants' arrays kept alive here
            setattr(self._template, f, ffi.NULL)
        self._constants = (SP, LP, PP, DRV, sos)
        # kept: the start of every array but the recorded rows (whose size grows with the horizon: filled anew)
        self._head = self.dtype.fields["REC"][1] // 8
        self._init = init.view(_F8)[:self._head].copy()
        self._init.flags.writeable = False
        self._tail = np.nan if record else 0.0

    def run(self, seed: int) -> np.ndarray:
        """Run every scenario from the planned start; the run's arrays, a 0-d record of :attr:`dtype`.

        Parameters
        ----------
        seed : int
            The sensors' noise seed.

        Returns
        -------
        ndarray
            Its fields (:data:`FIELDS`) the arrays :func:`run_native` leaves its results in.
        """
        blk = np.empty(self.dtype.itemsize // 8)  # the block in doubles (every field on an 8-byte boundary)
        h = self._head
        blk[:h] = self._init
        blk[h:] = self._tail  # the recorded rows (REC, REC1: the block's last fields)
        b = ffi.new("ms_loop_batch *", self._template[0])
        p = ffi.from_buffer("double[]", blk)
        cast = ffi.cast
        o = self._offsets
        b.SS, b.LS, b.INFO, b.REC, b.REC1 = p + o[0], p + o[1], p + o[5], p + o[7], p + o[8]
        b.LI, b.PS = cast("int64_t *", p + o[2]), cast("ms_plant_state *", p + o[3])
        b.MS, b.RES = cast("ms_metrics_state *", p + o[4]), cast("ms_metrics_result *", p + o[6])
        b.seed = int(seed)
        lib.ms_loop_run(b, 0, self.B)
        return np.ndarray((), self.dtype, blk)


def run_python(step: Callable[[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray], None], SP: np.ndarray,
               PP: np.ndarray, PS: np.ndarray, DRV: np.ndarray, seed: int, N: int, Ts: float, energies: bool,
               record: bool, post: float, post_x: float, sos: np.ndarray, REC: np.ndarray, REC1: np.ndarray,
               MSt: np.ndarray, INFO: np.ndarray, RES: np.ndarray, OUT: np.ndarray | None) -> None:
    """The loop for a strategy written in Python: the C loop's sample functions, the batch sample by sample.

    Parameters
    ----------
    step : callable
        ``step(t, ym, ye, Td, cmd)``: writes every column of the command rows ``cmd`` (``(B, N_CMD)``) for the
        sample starting at ``t`` from the measured speeds and the demands (arrays of ``B``); an exception it raises
        ends the run and propagates.
    SP : ndarray, shape (B, N_SP)
        The bounds the command checks use (:func:`modeshift.control.limiter.pack_bounds`); the strategy's own
        constants stay in Python.
    PP, PS, DRV, seed, N, Ts, energies, record, post, post_x, sos, REC, REC1, MSt, INFO, RES, OUT
        As for :func:`run_native`.
    """
    B = PP.shape[0]
    none = np.zeros((B, 0))
    b, keep = _batch((0, 0, 0), SP, np.zeros((B, C.N_SS)), none, none, np.zeros((B, 0), np.int64), PP, PS, DRV, seed,
                     N, Ts, energies, record, post, post_x, sos, REC, REC1, MSt, INFO, RES, OUT)
    TD, YM, YE = np.empty(B), np.empty(B), np.empty(B)
    CMD = np.empty((B, C.N_CMD))
    ALIVE = np.ones(B, np.uint8)
    td, ym, ye = (ffi.from_buffer("double[]", a) for a in (TD, YM, YE))
    cmd, alive = ffi.from_buffer("double[]", CMD), ffi.from_buffer("uint8_t[]", ALIVE)
    lib.ms_loop_sample_start(b)
    for k in range(int(N)):
        lib.ms_loop_sample_sense(b, k, td, ym, ye)
        step(k * Ts, YM, YE, TD, CMD)
        lib.ms_loop_sample_advance(b, k, td, ym, ye, cmd, alive)
    lib.ms_loop_sample_finish(b)
