"""How a batched run keeps its trajectories: every recorded row of every sample, read back bit for bit.

The closed loop writes its recorded rows (:mod:`.loop`): ``n_rec`` rows per sample, ``(B, n_rec, N)``, and
``N_REC1`` per sample instant, ``(B, N_REC1, N + 1)``, all float64.  A small batch keeps that table as it is
(:class:`DenseStore`).  A large one (:class:`CompactStore`) runs in chunks of scenarios (:data:`CHUNK_SCENARIOS`),
the loop writing each chunk's rows into one scratch table that is coded into the store before the next chunk:

* dense rows, kept as they are: ``omega_ref_rad_s``, ``T_m_Nm``, ``T_e_Nm``, the energies, and the motor speed
  ``omega_m_rad_s`` at the sample instants;
* predicted rows, kept as the samples where the row departs, bit for bit, from a prediction made of what the
  store holds, with their values (a sample index and a float each):

  - the previous sample (mode, clutch phase, engine on, clutch command, armed lock-up torques, lock-up instant,
    friction work: piecewise constant over a transition);
  - the driver's ramp ``T_dem = min(T_dem0 + rate t, T_dem_max)`` at ``t = k T_s`` (``T_dem_Nm``), as the loop
    computes it;
  - another row: the held motor and engine commands from the mean torques applied (they differ only where an
    armed lock-up switched them or through the actuators), the clutch torque from its command (equal while the
    clutch slips at the commanded capacity), the engine speed from the motor speed (equal while locked);
  - the vehicle speed of a rigid driveline ``v = omega_m R / i`` (``v_m_s``).

A prediction decides only how much is kept: a sample it misses is kept with its value, so what is read back is
what the loop wrote (NaN payloads included), whichever way the rows behave.  On ``paper-2014`` (paper-mpc) a
transition keeps about 7.6 kB instead of the table's 23 kB.

With ``precision="float32"`` (an option, never the default) every recorded value is first rounded to float32
and kept in 4 bytes; what is read back is float64 (those rounded values), the integer rows (mode, phase) exact.
"""

from __future__ import annotations

import numpy as np

from ..native import ffi, lib
from . import loop

__all__ = ["DenseStore", "CompactStore", "PRECISIONS", "CHUNK_SCENARIOS", "COMPACT_MIN_BATCH"]

PRECISIONS = ("float64", "float32")
"""How recorded values are kept: float64 (exact, the default) or float32 (rounded, half the memory)."""
CHUNK_SCENARIOS = 1024
"""Scenarios a large batch's loop writes into its scratch table at once (about 24 kB each with their plant states
and metrics accumulators)."""
COMPACT_MIN_BATCH = 64
"""Batches at least this large keep their trajectories in a :class:`CompactStore`."""

_DENSE, _PREV, _DEMAND, _SPEED = "dense", "previous", "demand", "speed"
_CODING = {
    loop.R_MODE: _PREV, loop.R_PHASE: _PREV, loop.R_WREF: _DENSE, loop.R_TDEM: _DEMAND, loop.R_TM: _DENSE,
    loop.R_TCCMD: _PREV, loop.R_TC: loop.R_TCCMD, loop.R_TE: _DENSE, loop.R_TLOCK: _PREV, loop.R_WF: _PREV,
    loop.R_CTM: loop.R_TM, loop.R_CTE: loop.R_TE, loop.R_CENG: _PREV, loop.R_LKM: _PREV, loop.R_LKC: _PREV,
    loop.R_LKE: _PREV,
}
"""How each per-sample row is kept (a row number: predicted by that row, an earlier one); the energies are dense."""
_CODING1 = {loop.R1_WM: _DENSE, loop.R1_WE: loop.R1_WM, loop.R1_V: _SPEED}
"""How each per-instant row is kept."""


class DenseStore:
    """The loop's table kept as it is (a small batch).

    Parameters
    ----------
    rec : ndarray, shape (B, n_rec, N)
        The per-sample rows.
    rec1 : ndarray, shape (B, N_REC1, N + 1)
        The per-instant rows.
    """

    def __init__(self, rec: np.ndarray, rec1: np.ndarray):
        self.rec, self.rec1 = rec, rec1
        self.B, self.n_rec, self.N = rec.shape
        self.precision = "float64"

    def row(self, r: int) -> np.ndarray:
        """Per-sample row ``r`` of every scenario, (B, N).

        Parameters
        ----------
        r : int
            A row of :mod:`.loop` (``R_*``).
        """
        return self.rec[:, r, :]

    def row1(self, r: int) -> np.ndarray:
        """Per-instant row ``r`` of every scenario, (B, N + 1).

        Parameters
        ----------
        r : int
            A row of :mod:`.loop` (``R1_*``).
        """
        return self.rec1[:, r, :]

    def scenario(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Scenario ``j``'s rows, ``(n_rec, N)`` and ``(N_REC1, N + 1)``.

        Parameters
        ----------
        j : int
            Scenario index.
        """
        return self.rec[j], self.rec1[j]

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole table, ``(B, n_rec, N)`` and ``(B, N_REC1, N + 1)``."""
        return self.rec, self.rec1


class _Departures:
    """The predicted rows of one table (per sample or per instant): for each scenario and row, the samples where
    the row departs from its prediction and their values, scenario by scenario, row by row.

    Its arrays are reserved for every sample of the batch and filled chunk by chunk; only the pages written
    become memory, and :meth:`finish` gives back the rest (no copy of what is kept).
    """

    def __init__(self, B: int, rows: list[int], how: list[int], n: int, k_type: type, dtype: np.dtype):
        self.rows, self.n = rows, n
        self._rows = np.array(rows, np.int32)
        self._how = np.array(how, np.int32)  # ms_store_departures' predictions: -1 the sample before, a row, or
        R = len(rows)                         # -2 - e the caller's row e
        self.offsets = np.zeros(B * R + 1, np.int64)
        self.k = np.empty(B * R * n, k_type)
        self.val = np.empty(B * R * n, dtype)
        self._n = 0

    def add(self, j0: int, table: np.ndarray, ext: np.ndarray) -> None:
        """Keep the departures of a chunk's rows of :attr:`rows` in ``table`` (b, table rows, n), scenarios
        ``j0 <= j < j0 + b``, from their predictions (the caller's in ``ext``, (b, rows, n)); the core's C."""
        b, n_tab, n = table.shape
        R = len(self.rows)
        if not (table.flags.c_contiguous and table.dtype == np.float64 and ext.flags.c_contiguous
                and ext.dtype == np.float64 and ext.shape[0] == b and ext.shape[2] == n and n == self.n):
            raise ValueError(f"trajectory store: a chunk of shape {table.shape} and predictions {ext.shape}")
        counts = self.offsets[j0 * R + 1:(j0 + b) * R + 1]
        p = ffi.from_buffer
        m = lib.ms_store_departures(b, n_tab, n, p("double[]", table), R, p("int32_t[]", self._rows),
                                    p("int32_t[]", self._how), p("double[]", ext), ext.shape[1], self.k.itemsize,
                                    p(self.k[self._n:]), int(self.val.dtype == np.float32), p(self.val[self._n:]),
                                    p("int64_t[]", counts))
        np.cumsum(counts, out=counts)
        counts += self._n
        self._n += m

    def finish(self) -> None:
        self.k.resize(self._n, refcheck=False)  # the unwritten reserve given back, nothing copied
        self.val.resize(self._n, refcheck=False)

    def decode(self, i: int, j0: int, j1: int, pred: np.ndarray | None) -> np.ndarray:
        """Row ``rows[i]`` of scenarios ``j0 <= j < j1``, (j1 - j0, n) float64, from its prediction ``pred``
        (None: the previous sample)."""
        b, n, R = j1 - j0, self.n, len(self.rows)
        seg = np.arange(j0, j1) * R + i
        starts = self.offsets[seg]
        counts = self.offsets[seg + 1] - starts
        ends = np.cumsum(counts)
        ids = np.repeat(starts - (ends - counts), counts) + np.arange(int(ends[-1]) if b else 0)
        jj = np.repeat(np.arange(b), counts)
        kk, val = self.k[ids], self.val[ids]
        if pred is not None:
            out = np.array(pred, np.float64)
            out[jj, kk] = val
            return out
        kept = np.empty((b, n))
        kept[jj, kk] = val
        at = np.zeros((b, n), np.intp)
        at[jj, kk] = kk
        np.maximum.accumulate(at, axis=1, out=at)  # each sample's latest departure (sample 0 always is one)
        return np.take_along_axis(kept, at, axis=1)


class CompactStore:
    """The trajectories of a large batch, kept as dense rows and departures from predictions (module docstring).

    Parameters
    ----------
    B, N : int
        Scenarios and samples.
    n_rec : int
        Per-sample rows (:data:`.loop.N_REC`, or :data:`.loop.N_REC_ENERGY` with the energies).
    Ts : float
        Sample time, s.
    precision : str
        One of :data:`PRECISIONS`.
    """

    def __init__(self, B: int, N: int, n_rec: int, Ts: float, precision: str = "float64"):
        self.B, self.N, self.n_rec, self.Ts, self.precision = B, N, n_rec, float(Ts), precision
        self._dtype = np.dtype(precision)
        self._how = [_CODING.get(r, _DENSE) for r in range(n_rec)], [_CODING1[r] for r in range(loop.N_REC1)]
        assert all(isinstance(c, str) or c < r for how in self._how for r, c in enumerate(how))  # decode order
        k_type = next(t for t in (np.uint8, np.uint16, np.int64) if N + 1 <= np.iinfo(t).max)  # sample indices
        self._dense_rows, self._dense, self._coded = [], [], []
        for how, n in zip(self._how, (N, N + 1), strict=True):
            dense = [r for r, c in enumerate(how) if c == _DENSE]
            coded = [r for r, c in enumerate(how) if c != _DENSE]
            self._dense_rows.append(dense)
            self._dense.append(np.empty((B, len(dense), n), self._dtype))
            external = [r for r in coded if how[r] in (_DEMAND, _SPEED)]
            codes = [-1 if how[r] == _PREV else -2 - external.index(r) if r in external else how[r] for r in coded]
            self._coded.append(_Departures(B, coded, codes, n, k_type, self._dtype))
        self._ramp = np.empty((B, 3))  # T_dem0, rate, T_dem_max (the first columns of the loop's DRV)
        self._ratio = np.empty(B)

    def _demand(self, j0: int, j1: int) -> np.ndarray:
        t = np.arange(self.N, dtype=np.float64) * self.Ts  # the loop's t = k T_s
        T0, rate, dmax = (self._ramp[j0:j1, i, None] for i in range(3))
        d = T0 + rate * t
        return np.where(dmax < d, dmax, d)  # the loop's min(d, dmax)

    def _predict(self, how: str | int, j0: int, j1: int, rows: np.ndarray, rows1: np.ndarray, out: np.ndarray
                 ) -> None:
        """Prediction ``how`` (not the previous sample) of scenarios ``j0 <= j < j1`` into ``out``, from their rows
        ``rows`` (b, n_rec, N) and ``rows1`` (b, N_REC1, N + 1) of the same table (those it reads already there)."""
        if how == _DEMAND:
            out[...] = self._demand(j0, j1)
        elif how == _SPEED:
            np.multiply(rows1[:, loop.R1_WM], self._ratio[j0:j1, None], out=out)
        else:
            out[...] = (rows if out.shape[-1] == self.N else rows1)[:, how]

    def add(self, j0: int, rec: np.ndarray, rec1: np.ndarray, DRV: np.ndarray, speed_ratio: np.ndarray) -> None:
        """Code the rows the loop wrote for scenarios ``j0 <= j < j0 + len(rec)``.

        Parameters
        ----------
        j0 : int
            The chunk's first scenario.
        rec : ndarray, shape (b, n_rec, N)
            Its per-sample rows.
        rec1 : ndarray, shape (b, N_REC1, N + 1)
            Its per-instant rows.
        DRV : ndarray, shape (b, N_DRV)
            Its scenarios' constants in the loop (the driver's ramp predicts ``T_dem_Nm``).
        speed_ratio : ndarray, shape (b,)
            ``R / i`` of each rigid driveline, m (predicts ``v_m_s`` from ``omega_m_rad_s``; NaN: none).
        """
        j1 = j0 + rec.shape[0]
        self._ramp[j0:j1] = DRV[:, :3]
        self._ratio[j0:j1] = speed_ratio
        if self._dtype != np.float64:  # the values rounded first: the predictions see what is kept
            rec, rec1 = (a.astype(self._dtype).astype(np.float64) for a in (rec, rec1))
        for t, (table, how) in enumerate(zip((rec, rec1), self._how, strict=True)):
            for i, r in enumerate(self._dense_rows[t]):
                self._dense[t][j0:j1, i] = table[:, r]
            dep = self._coded[t]
            external = [r for r in dep.rows if how[r] in (_DEMAND, _SPEED)]
            ext = np.empty((table.shape[0], len(external), table.shape[2]))
            for e, r in enumerate(external):
                self._predict(how[r], j0, j1, rec, rec1, ext[:, e])
            dep.add(j0, np.ascontiguousarray(table), ext)

    def finish(self) -> None:
        """Give back the departures' unused reserve (after the last :meth:`add`)."""
        for dep in self._coded:
            dep.finish()

    def _rows(self, j0: int, j1: int) -> tuple[np.ndarray, np.ndarray]:
        tables = np.empty((j1 - j0, self.n_rec, self.N)), np.empty((j1 - j0, loop.N_REC1, self.N + 1))
        for t, table in enumerate(tables):
            table[:, self._dense_rows[t]] = self._dense[t][j0:j1]
        for t, table in enumerate(tables):  # in row order: a row's prediction is decoded before it
            dep, how = self._coded[t], self._how[t]
            for i, r in enumerate(dep.rows):
                pred = None
                if how[r] != _PREV:
                    pred = table[:, r]
                    self._predict(how[r], j0, j1, *tables, out=pred)
                table[:, r] = dep.decode(i, j0, j1, pred)
        return tables

    def _row(self, t: int, r: int) -> np.ndarray:
        how = self._how[t][r]
        if how == _DENSE:
            return self._dense[t][:, self._dense_rows[t].index(r)].astype(np.float64, copy=False)
        pred = None
        if how == _DEMAND:
            pred = self._demand(0, self.B)
        elif how == _SPEED:
            pred = self._row(1, loop.R1_WM) * self._ratio[:, None]
        elif how != _PREV:
            pred = self._row(t, how)
        dep = self._coded[t]
        return dep.decode(dep.rows.index(r), 0, self.B, pred)

    def row(self, r: int) -> np.ndarray:
        """Per-sample row ``r`` of every scenario, (B, N) float64.

        Parameters
        ----------
        r : int
            A row of :mod:`.loop` (``R_*``).
        """
        return self._row(0, r)

    def row1(self, r: int) -> np.ndarray:
        """Per-instant row ``r`` of every scenario, (B, N + 1) float64.

        Parameters
        ----------
        r : int
            A row of :mod:`.loop` (``R1_*``).
        """
        return self._row(1, r)

    def scenario(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Scenario ``j``'s rows, ``(n_rec, N)`` and ``(N_REC1, N + 1)`` float64.

        Parameters
        ----------
        j : int
            Scenario index.
        """
        rec, rec1 = self._rows(j, j + 1)
        return rec[0], rec1[0]

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole table the loop wrote, ``(B, n_rec, N)`` and ``(B, N_REC1, N + 1)`` float64."""
        return self._rows(0, self.B)

    @property
    def nbytes(self) -> int:
        """Bytes the store holds."""
        parts = [*self._dense, self._ramp, self._ratio]
        for dep in self._coded:
            parts += [dep.offsets, dep.k, dep.val]
        return sum(a.nbytes for a in parts)
