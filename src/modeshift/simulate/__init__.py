"""The closed loop: plant and strategy stepped together, one compiled engine for any batch size.

Data flows one way: scenario -> closed loop -> trajectory arrays -> metrics.
:func:`simulate_batch` runs a :class:`~modeshift.scenario.ScenarioBatch` of any
size and keeps the trajectories; :func:`simulate_metrics` keeps only the metrics
(for large sweeps); :func:`simulate` is a batch of one that returns a pandas
trajectory.  All three run the closed loop in the core's C (:mod:`.native_loop`, ``csrc/loop/transition.c``): a
built-in strategy's batch end to end, a strategy written in Python sample by sample through the same C, its
``step`` called once per sample.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from ..control import Strategy
from ..control import layout as C
from ..control.constrained_layout import NATIVE_SOLVER
from ..control.constrained_mpc import ConstrainedMPCLaw
from ..control.limiter import pack_bounds
from ..control.pycall import PythonCallbacks
from ..control.qp_callback import raise_solver_error
from ..errors import InputError, SimulationError
from ..metrics import COMFORT_POST_LOCK_S, EXTENDED_KEYS, METRIC_KEYS
from ..metrics import stream as MS
from ..plant import layout as PL
from ..scenario import Scenario, ScenarioBatch
from ..signals import Measurement, check_command
from ..validate import check_array, check_int, check_type
from . import loop
from .native_loop import run_native, run_python
from .prepare import Prepared, prepared
from .results import (
    INCOMPLETE_STATUSES,
    STATUS_MEANING,
    STATUSES,
    TRAJECTORY_COLUMNS,
    BatchResult,
    MetricsResult,
    Result,
    status_meaning,
)
from .store import CHUNK_SCENARIOS, COMPACT_MIN_BATCH, PRECISIONS, CompactStore, DenseStore

__all__ = [
    "BatchResult", "MetricsResult", "Result", "SimulationError", "simulate", "simulate_batch", "simulate_metrics",
    "demand_torque", "TRAJECTORY_COLUMNS", "STATUSES", "STATUS_MEANING", "INCOMPLETE_STATUSES", "status_meaning",
    "PARALLEL_MIN_BATCH", "LOOP_THREADS",
]

PARALLEL_MIN_BATCH = 64
"""Batches at least this large are spread over :data:`LOOP_THREADS` threads; smaller ones run on one."""
LOOP_THREADS = 2
"""Threads a large batch of a built-in strategy is split over (:func:`.native_loop.run_native`)."""


def demand_torque(batch: ScenarioBatch, t_s: float) -> np.ndarray:
    """Driver demand at the gearbox input, ``min(T_dem0 + rate t, T_dem_max)``, N m.

    Parameters
    ----------
    batch : ScenarioBatch
        Scenario values (``driver.*``).
    t_s : float
        Time, s.

    Returns
    -------
    ndarray, shape (B,)
    """
    check_type(batch, "batch", ScenarioBatch, "a modeshift.scenario.ScenarioBatch")
    t_s = float(check_array(t_s, "t_s", shape=(), finite=True))
    v = batch.values
    return np.minimum(v["driver.T_dem0_Nm"] + v["driver.demand_rate_Nm_s"] * t_s, v["driver.T_dem_max_Nm"])


def _horizon(batch: ScenarioBatch) -> tuple[float, int]:
    Ts = float(batch["sim.sample_time_s"])
    return Ts, int(round(float(batch["sim.duration_s"]) / Ts))


class _PythonStrategy:
    """Adapter: a strategy object written in Python, stepped between the C loop's sample functions once per sample.

    Its command is checked (:func:`~modeshift.signals.check_command`) before a single
    entry reaches the C loop, and every column of the command rows is written
    each sample: a command of the wrong type, shape or kind raises :class:`InputError`
    naming the field (a defect of the strategy, for the whole batch).
    """

    def __init__(self, strategy: Any):
        self.strategy = strategy
        self.name = f"{type(strategy).__name__}.step(...)"

    def __call__(self, t: float, ym: np.ndarray, ye: np.ndarray, Td: np.ndarray, cmd: np.ndarray) -> None:
        n = ym.shape[0]
        c = check_command(self.strategy.step(Measurement(float(t), ym.copy(), ye.copy(), Td.copy())), n, self.name)
        cmd[:, C.C_TM] = c.T_m_Nm
        cmd[:, C.C_TC] = c.T_c_Nm
        cmd[:, C.C_TE] = c.T_e_Nm
        cmd[:, C.C_ENG] = c.engine_on
        cmd[:, C.C_MODE] = c.mode
        cmd[:, C.C_WREF] = c.omega_ref_rad_s
        if c.lockup is None:
            cmd[:, C.C_LKM: C.C_LKE + 1] = np.nan
        else:
            for i, a in enumerate(c.lockup):
                cmd[:, C.C_LKM + i] = a


def _check_run(batch: Any, controller: Any, strategy: Any, seed: Any) -> int | None:
    """The arguments of a run, checked before any compiled code sees them; returns the seed."""
    check_type(batch, "batch", ScenarioBatch, "a modeshift.scenario.ScenarioBatch")
    batch.check()
    seed = check_int(seed, "seed", lo=0, hi=2**31 - 1, none_ok=True)
    if strategy is None:
        check_type(controller, "controller", str, "a strategy name (modeshift.control.STRATEGIES)")
    elif isinstance(strategy, Strategy):
        if strategy.batch.size != batch.size:
            raise InputError(f"strategy: built for a batch of {strategy.batch.size}; allowed: a strategy built for "
                             f"this batch of {batch.size} (make_strategy(name, batch))", field="strategy")
    elif not (callable(getattr(strategy, "reset", None)) and callable(getattr(strategy, "step", None))):
        raise InputError(f"strategy: got a {type(strategy).__name__}; allowed: a modeshift.control.Strategy or an "
                         "object with reset(seed) and step(Measurement) -> Command", field="strategy")
    return seed


@functools.cache
def _memory_checks() -> Any:
    """The module that says how much memory the machine has (imported on first use)."""
    from ..cycle import checks

    return checks


def _check_memory(B: int, N: int, n_signals: int) -> None:
    """Refuse, before allocating, a batch whose kept samples (and their table) need more than half the memory."""
    # the samples and the trajectory table made of them; a compact store's worst case (every predicted sample
    # missed: an index and a value each) is as large
    need = 2 * 8 * B * n_signals * (N + 1)
    have = _memory_checks().physical_memory_bytes()
    if have and need > have // 2:
        raise InputError(f"batch: {B:,} scenarios x {N:,} samples x {n_signals} signals kept need "
                         f"{need / 2**30:.1f} GiB, this machine has {have / 2**30:.1f} GiB; allowed: at most half of "
                         "the memory (fewer scenarios per batch, a longer sim.sample_time_s or a shorter "
                         "sim.duration_s, or simulate_metrics, which keeps no samples)", field="batch")


_RES_COLUMN = {k: i for i, k in enumerate(MS.RESULT_DTYPE.names)}
"""Each metric's column in a ``ms_metrics_result`` record."""
_RES_FLOAT_COLUMNS = MS.RESULT_DTYPE.itemsize == 8 * len(_RES_COLUMN) and all(
    MS.RESULT_DTYPE.fields[k][:2] == (np.dtype(np.float64), 8 * i) for k, i in _RES_COLUMN.items())
"""The record is its metrics as consecutive float64 (it is read as a ``(B, metrics)`` table)."""
_METRIC_ROWS = tuple((k, _RES_COLUMN[k]) for k in METRIC_KEYS)
_EXTENDED_ROWS = tuple((k, _RES_COLUMN[k]) for k in EXTENDED_KEYS if k in _RES_COLUMN)
"""Each metric and extended metric of the record with its column."""


@functools.lru_cache(maxsize=32)
def _sample_times(N: int, Ts: float) -> np.ndarray:
    """``arange(N) Ts``, the sample start times (read-only: a result takes a copy)."""
    t = np.arange(N) * Ts
    t.flags.writeable = False
    return t


def _nan(shape: tuple[int, ...]) -> np.ndarray:
    """A float64 array of NaN (``np.full``'s, without its Python wrapper)."""
    a = np.empty(shape)
    a.fill(np.nan)
    return a


def _chunks(B: int, most: int) -> list[tuple[int, int]]:
    """The scenarios ``0 <= j < B`` as contiguous chunks ``(j0, j1)`` of nearly equal sizes, at most ``most``."""
    n = max(1, -(-B // most))
    cuts = [B * i // n for i in range(n + 1)]
    return list(zip(cuts[:-1], cuts[1:], strict=True))


def _chunk_design(batch: ScenarioBatch, controller: str, j0: int, j1: int) -> tuple[Prepared, Strategy]:
    """The constants and the built-in strategy of scenarios ``j0 <= j < j1``, designed for them alone: the rows of
    the whole batch's design (every design is per scenario: ``tests/test_trajectory_store.py``).  A design error
    is raised as the whole batch's design raises it (a bad value named by its index in the whole batch)."""
    sub = ScenarioBatch._of_checked({k: v[j0:j1] for k, v in batch.values.items()}, batch.structural,
                                    batch.names[j0:j1])
    try:
        pre = prepared(sub, controller)
        return pre, pre.strategy(controller, sub)
    except Exception:
        prepared(batch, controller).strategy(controller, batch).close()  # raises the whole batch's error
        raise


def _speed_ratio(PP: np.ndarray) -> np.ndarray:
    """``R / i`` of each rigid driveline (NaN for a compliant one), m: ``v = omega_m R / i`` (``ms_vehicle_speed``)."""
    return np.where(PP["k_s_Nm_rad"] > 0.0, np.nan, PP["wheel_radius_m"] / PP["gear_ratio"])


def _run(batch: ScenarioBatch, controller: str, strategy: Any, record: bool, energies: bool, seed: int | None,
         precision: str = "float64") -> tuple[str, DenseStore | CompactStore | None, dict[str, np.ndarray],
                                              dict[str, np.ndarray], list[str], np.ndarray, tuple[float, int]]:
    seed = _check_run(batch, controller, strategy, seed)
    Ts, N = _horizon(batch)
    B = batch.size
    if record:
        _check_memory(B, N, (loop.N_REC_ENERGY if energies else loop.N_REC) + loop.N_REC1)  # before any allocation
    seed_ = int(batch["sensors.seed"]) if seed is None else int(seed)
    nrec = loop.N_REC_ENERGY if energies else loop.N_REC
    # a large batch's trajectories kept compactly (.store), a compiled strategy's run in chunks of scenarios, a
    # built-in one designed chunk by chunk; a strategy written in Python steps the whole batch at once: its table
    # is kept as it is (coded after the run for float32)
    native = strategy is None or isinstance(strategy, Strategy)
    compact = record and (precision != "float64" or (native and B >= COMPACT_MIN_BATCH))
    parts = _chunks(B, CHUNK_SCENARIOS) if compact and native else [(0, B)]
    rows = -(-B // len(parts))  # scenarios the loop's table holds at once: the largest chunk
    pre = None if strategy is None and len(parts) > 1 else prepared(batch, controller if strategy is None else None)
    post, post_x = 5 * Ts, COMFORT_POST_LOCK_S
    if (strategy is None and len(parts) == 1 and pre.template is not None and _small_dense(compact, B)
            and not _python_solver(pre.template.law)):
        # a small batch of a kept design: its run planned once for these values (one block, one struct)
        out = pre.plan(energies, record, post, post_x).run(seed_)
        t = pre.template
        cnt = getattr(t.law, "counters", None)
        counters = {} if cnt is None else {k: np.concatenate([v]) for k, v in cnt(out["LS"]).items()}
        return _outcome(t.name, DenseStore(out["REC"], out["REC1"]) if record else None, out["INFO"], out["RES"],
                        counters, B, Ts, N)
    REC = _nan((rows, nrec, N)) if record else np.zeros((1, nrec, 1))
    REC1 = _nan((rows, loop.N_REC1, N + 1)) if record else np.zeros((1, loop.N_REC1, 1))
    store = CompactStore(B, N, nrec, Ts, precision) if compact else None
    # the plant states and metrics accumulators, read by nothing after the run: one chunk's, reused (the loop
    # resets both at each scenario's start)
    PS, MSt = np.zeros(rows, PL.STATE_DTYPE), np.zeros(rows, MS.STATE_DTYPE)
    scratch = (PS, MSt, REC, REC1)
    INFO = np.zeros((B, loop.N_INFO))
    RES = np.zeros(B, MS.RESULT_DTYPE)
    counters: dict[str, np.ndarray] = {}
    with PythonCallbacks() as calls:
        if native:
            shared = strategy if (strategy is not None or pre is None) else pre.strategy(controller, batch)
            if strategy is not None:
                strategy.reset(seed)  # a fresh strategy built here is already reset
            counted = []
            for j0, j1 in parts:
                own = shared is None  # a strategy designed for this chunk alone, else the batch's sliced
                pre_c, strat = _chunk_design(batch, controller, j0, j1) if own else (pre, shared)
                name = strat.name
                law = strat.law
                python_solver = _python_solver(law)
                if python_solver and (own or j0 == 0):
                    for j in range(strat.law_int.shape[0]):
                        strat.law_int[j, 0] = calls.add(law.python_solver(j))
                threads = LOOP_THREADS if (B >= PARALLEL_MIN_BATCH and not python_solver) else 1
                rows_of = (strat.params, strat.state, law.params, strat.law_state, strat.law_int, pre_c.PP, pre_c.DRV)
                SP_, SS_, LP_, LS_, LI_, PP_, DRV_ = (rows_of if own or len(parts) == 1
                                                      else (a[j0:j1] for a in rows_of))
                INFO_, RES_ = (INFO, RES) if len(parts) == 1 else (INFO[j0:j1], RES[j0:j1])
                PS_, MSt_, rec, rec1 = scratch if rows == j1 - j0 else (a[:j1 - j0] for a in scratch)
                if j0:
                    rec.fill(np.nan)
                    rec1.fill(np.nan)
                run_native(strat.kinds, SP_, SS_, LP_, LS_, LI_, PP_, PS_, DRV_, seed_, N, Ts, energies, record, post,
                           post_x, pre_c.sos, rec, rec1, MSt_, INFO_, RES_, None, threads=threads)
                if store is not None:
                    store.add(j0, rec, rec1, DRV_, _speed_ratio(PP_))
                if python_solver:
                    raise_solver_error()
                if own or j1 == B:
                    cnt = getattr(law, "counters", None)
                    if cnt is not None:
                        counted.append(cnt(strat.law_state))
                    strat.close()
            if counted:
                counters = {k: np.concatenate([c[k] for c in counted]) for k in counted[0]}
        else:
            strat = strategy
            name = getattr(strat, "name", controller)
            strat.reset(seed)
            SP = np.zeros((B, C.N_SP))
            pack_bounds(batch, SP)  # the command checks' bounds
            run_python(_PythonStrategy(strat), SP, pre.PP, PS, pre.DRV, seed_, N, Ts, energies, record, post, post_x,
                       pre.sos, REC, REC1, MSt, INFO, RES, None)
            if store is not None:
                store.add(0, REC, REC1, pre.DRV, _speed_ratio(pre.PP))
    if store is not None:
        store.finish()
        REC = REC1 = None  # the scratch table freed before the results are read
    elif record:
        store = DenseStore(REC, REC1)
    return _outcome(name, store, INFO, RES, counters, B, Ts, N)


def _python_solver(law: Any) -> bool:
    """Whether the law's QP is solved in Python (called back from the C loop, on the caller's thread)."""
    return isinstance(law, ConstrainedMPCLaw) and law.solver_name != NATIVE_SOLVER


def _small_dense(compact: bool, B: int) -> bool:
    """Whether a run keeps its table as the loop writes it, on one thread (a small batch)."""
    return not compact and B < PARALLEL_MIN_BATCH


def _outcome(name: str, store: DenseStore | CompactStore | None, INFO: np.ndarray, RES: np.ndarray,
             counters: dict[str, np.ndarray], B: int, Ts: float, N: int) -> tuple:
    """What :func:`_run` returns, from the run's info and result rows (``_run``'s tuple)."""
    if _RES_FLOAT_COLUMNS:  # every metric a row of one (metrics, B) copy, not one copy per field
        cols = RES.view(np.float64).reshape(B, len(_RES_COLUMN)).T.copy()
        metrics = {k: cols[i] for k, i in _METRIC_ROWS}
        ext = {k: cols[i] for k, i in _EXTENDED_ROWS}
    else:
        metrics = {k: RES[k].copy() for k in METRIC_KEYS}
        ext = {k: RES[k].copy() for k in EXTENDED_KEYS if k in RES.dtype.names}
    ext.update({
        "engine_stalled": INFO[:, loop.I_STALLED].copy(),
        "qp_fallbacks": counters["fallbacks"].astype(float) if "fallbacks" in counters else _nan((B,)),
    })
    assert tuple(ext) == EXTENDED_KEYS
    names = loop.STATUS_NAMES
    codes = INFO[:, loop.I_STATUS].astype(np.int64).tolist()  # Python ints at once, not one numpy scalar each
    status = [names[c] for c in codes]
    if B < PARALLEL_MIN_BATCH:  # a few scenarios: their statuses compared in Python, not through an array
        failed = [j for j, c in enumerate(codes) if c >= loop.ST_BAD_COMMAND]
    else:
        failed = np.flatnonzero(INFO[:, loop.I_STATUS] >= loop.ST_BAD_COMMAND).tolist()
    for j in failed:
        status[j] = f"{status[j]} at t = {INFO[j, loop.I_FAIL_T]:.4f} s"
    return name, store, metrics, ext, status, INFO[:, loop.I_FAIL_T], (Ts, N)


def simulate_batch(batch: ScenarioBatch, controller: str = "paper-mpc", strategy: Any = None, *,
                   energies: bool = False, seed: int | None = None,
                   trajectory_precision: str = "float64") -> BatchResult:
    """Run the closed loop for every scenario of the batch and keep the trajectories.

    Parameters
    ----------
    batch : ScenarioBatch
        The scenarios.
    controller : str
        Strategy name (see :data:`modeshift.control.STRATEGIES`).
    strategy : object, optional
        A strategy to use instead of the name: a :class:`~modeshift.control.Strategy`
        (runs compiled), or any object with ``reset(seed)`` / ``step(Measurement) ->
        Command`` written in Python (stepped from the same loop once per sample).
    energies : bool
        Also integrate and keep the energies of each sample (``E_*``; for energy balances).
    seed : int, optional
        Seed of the speed-sensor noise and of the strategy (``None``: ``sensors.seed``).
    trajectory_precision : str
        How the recorded values are kept: ``"float64"`` (the default: every value exactly as the loop computed
        it) or ``"float32"`` (each value rounded to float32 and kept in 4 bytes, for very large batches; read
        back as float64, the integer columns exact, the metrics and statuses unchanged: they are accumulated in
        the loop).  Either way a batch of at least :data:`~modeshift.simulate.store.COMPACT_MIN_BATCH`
        scenarios keeps its rows compactly (:mod:`modeshift.simulate.store`: dense rows and the samples where a
        row departs from a prediction), read back bit for bit.

    Returns
    -------
    BatchResult
        A scenario whose command became non-finite or absurd, whose state became
        non-finite or overflowed, or whose event budget ran out, has that status
        (``failed: ...``, ``event_budget``) and NaN metrics; it does not stop the others.

    Raises
    ------
    InputError
        Before anything runs: ``batch`` not a :class:`~modeshift.scenario.ScenarioBatch`
        (or with arrays not of shape ``(B,)``), an unknown ``controller``, a ``strategy``
        built for another batch size or without ``reset``/``step``, a ``seed`` outside 0 to
        2**31 - 1, a ``trajectory_precision`` not in :data:`~modeshift.simulate.store.PRECISIONS`,
        trajectories that would need more than half of the machine's memory
        (scenarios x samples x signals kept); while it runs: a Python strategy's :class:`~modeshift.signals.Command`
        with a field not of shape ``(B,)`` or not of its kind
        (:func:`~modeshift.signals.check_command`), one line naming the field.
    """
    check_type(energies, "energies", (bool, np.bool_), "True or False")
    if not (isinstance(trajectory_precision, str) and trajectory_precision in PRECISIONS):
        raise InputError(f"trajectory_precision: got {trajectory_precision!r}; allowed: one of "
                         f"{', '.join(map(repr, PRECISIONS))}", field="trajectory_precision")
    name, store, metrics, ext, status, fail_t, (Ts, N) = _run(batch, controller, strategy, True, bool(energies),
                                                               seed, trajectory_precision)
    return BatchResult(name, _sample_times(N, Ts).copy(), store, None, metrics, ext, status, fail_t, {"Ts": Ts})


def simulate_metrics(batch: ScenarioBatch, controller: str = "paper-mpc", strategy: Any = None, *,
                     seed: int | None = None) -> MetricsResult:
    """Run the closed loop for a batch and keep only the metrics (for large sweeps).

    The same closed loop as :func:`simulate_batch`, with the metrics accumulated sample by
    sample and no energy quadrature: the metrics and statuses are bit for bit those of
    :func:`simulate_batch`, and the memory is ``O(B)`` instead of ``O(N B)``.

    Parameters
    ----------
    batch : ScenarioBatch
        The scenarios.
    controller : str
        Strategy name.
    strategy : object, optional
        A strategy to use instead of the name (see :func:`simulate_batch`).
    seed : int, optional
        Seed of the speed-sensor noise (``None``: ``sensors.seed``).

    Returns
    -------
    MetricsResult

    Raises
    ------
    InputError
        As :func:`simulate_batch`.
    """
    name, _, metrics, ext, status, _, _ = _run(batch, controller, strategy, False, False, seed)
    return MetricsResult(name, metrics, status, ext)


def simulate(scenario: Scenario, controller: str = "paper-mpc", *, raise_on_failure: bool = True,
             seed: int | None = None) -> Result:
    """Simulate one transition.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    controller : str
        A strategy name (``"baseline"``, ``"paper-mpc"``, ...).
    raise_on_failure : bool
        Raise :class:`SimulationError` if the run fails numerically (``failed: ...`` or
        ``event_budget``).
    seed : int, optional
        Seed of the speed-sensor noise (``None``: ``sensors.seed``).

    Returns
    -------
    Result
        ``result.metrics`` (:class:`~modeshift.metrics.Metrics`), ``result.trajectory``
        (DataFrame with :data:`TRAJECTORY_COLUMNS`) and ``result.status``.

    Examples
    --------
    >>> import modeshift
    >>> res = modeshift.simulate(modeshift.load_scenario("paper-2014"), "paper-mpc")
    >>> res.status
    'ok'
    >>> list(res.trajectory.columns)[:3]
    ['t_s', 'mode', 'omega_m_rad_s']
    """
    check_type(scenario, "scenario", Scenario, "a modeshift.Scenario (modeshift.load_scenario)")
    batch = ScenarioBatch.from_scenarios([scenario])
    br = simulate_batch(batch, controller, energies=True, seed=seed)
    if raise_on_failure and (br.status[0].startswith("failed") or br.status[0] == "event_budget"):
        raise SimulationError(f"{scenario.name} / {controller}: {br.status[0]}")
    return Result(scenario, br.controller, None, br.metrics_of(0), br.status[0], br)  # the frame built when read
