"""The plant of a batch with the Gymnasium-like contract: ``reset(seed) -> Observation``, ``step(command)``.

:class:`Plant` steps the C plant (``src/modeshift/csrc/plant``, :mod:`.native`) for a batch;
the closed loop (:mod:`modeshift.simulate`) calls the same C functions inside its loop.
Physics: paper section 2 (:mod:`.native`), optional actuators (:mod:`.actuators`) and
compliant half-shaft.  ``params`` and ``state`` are arrays of the C structs
(:data:`~modeshift.plant.layout.PARAMS_DTYPE`, :data:`~modeshift.plant.layout.STATE_DTYPE`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import native
from ..errors import InputError
from ..scenario import ScenarioBatch
from ..scenario import limits as LIM
from ..signals import Command, Mode, Observation, StepInfo, check_command
from ..validate import check_int, check_type
from . import layout as L

__all__ = ["Plant", "PlantTruth"]


@dataclass(frozen=True)
class PlantTruth:
    """The true state of a batch (copies, arrays of shape (B,)): what no controller sees."""

    omega_m_rad_s: np.ndarray
    """Motor speed, rad/s."""
    omega_e_rad_s: np.ndarray
    """Engine speed, rad/s."""
    phase: np.ndarray
    """Clutch phase (:class:`~modeshift.signals.ClutchPhase`)."""
    v_m_s: np.ndarray
    """Vehicle speed, m/s."""
    twist_rad: np.ndarray
    """Half-shaft twist at the wheel (compliant shaft; 0 when rigid), rad."""
    omega_wheel_rad_s: np.ndarray
    """Wheel speed, rad/s."""
    clutch_force_N: np.ndarray
    """Clutch normal force of the actuator model (0 with ideal actuators), N."""
    stalled: np.ndarray
    """True where a running engine fell below the stall speed (sticky)."""


_ffi, _lib = native.ffi, native.lib


def _ptr(a: np.ndarray, ctype: str):  # type: ignore[no-untyped-def]
    return _ffi.from_buffer(ctype, a, require_writable=False)


def _batch_read(P: np.ndarray, S: np.ndarray, seed: int, ym: np.ndarray, ye: np.ndarray, v: np.ndarray) -> None:
    _lib.ms_plant_read_batch(P.shape[0], _ptr(P, "ms_plant_params[]"), _ptr(S, "ms_plant_state[]"), seed,
                             _ptr(ym, "double[]"), _ptr(ye, "double[]"), _ptr(v, "double[]"))


class Plant:
    """Batched hybrid driveline, integrated exactly between samples.

    Parameters
    ----------
    batch : ScenarioBatch
        Scenario values (vehicle, road, driveline, engine, clutch, actuators, sensors, sim).
    energies : bool
        Integrate the energies of each sample (motor, engine, viscous, road); off for
        runs that need only the metrics.

    Notes
    -----
    What it is given is checked before any compiled code sees it (:mod:`modeshift.validate`),
    and bad input raises :class:`~modeshift.errors.InputError` with one line naming the
    argument: ``batch`` must be a :class:`~modeshift.scenario.ScenarioBatch`; every array of a
    command must have shape ``(B,)`` exactly (:func:`~modeshift.signals.check_command`; no
    broadcasting); ``seed`` an integer from 0 to 2**31 - 1; and :meth:`step`, :meth:`hold` and
    :attr:`true` need a :meth:`reset` first.  A non-finite torque is not refused: it ends
    the scenarios it reaches (``terminated``).

    The plant starts at ``sim.v0_kmh`` with the clutch open and the engine idling if
    ``sim.engine_idle_at_start``; otherwise the engine is off (``w_e = 0``) until a
    command requests it, when the ISG brings it to idle at once (the paper gives the
    ISG no dynamics; the energy this takes is booked in ``StepInfo.E_isg_J``, see
    :mod:`.native`) or, with ``actuators.isg_start``, cranks it at its torque limit.

    Examples
    --------
    >>> import numpy as np, modeshift
    >>> from modeshift.scenario import ScenarioBatch
    >>> from modeshift.signals import Command
    >>> p = Plant(ScenarioBatch.from_scenarios([modeshift.load_scenario("paper-2014")]))
    >>> obs = p.reset(seed=0)
    >>> one = np.ones(1)
    >>> obs2 = p.step(Command(60 * one, 0 * one, 0 * one, one > 0, 2 * one, np.nan * one))
    >>> bool(obs2.omega_m_rad_s[0] > obs.omega_m_rad_s[0]), bool(obs2.terminated[0])
    (True, False)
    """

    def __init__(self, batch: ScenarioBatch, energies: bool = True):
        check_type(batch, "batch", ScenarioBatch, "a modeshift.scenario.ScenarioBatch")
        check_type(energies, "energies", (bool, np.bool_), "True or False")
        batch.check()
        self.batch = batch
        self.params = L.plant_parameters(batch)
        self.h = float(batch["sim.sample_time_s"])
        self.energies = bool(energies)
        self.state = np.zeros(batch.size, L.STATE_DTYPE)
        self.seed = int(batch["sensors.seed"])
        self._k = 0
        self._ready = False
        self._limits = LIM.physical_limits(batch)
        self._gone = np.zeros(batch.size, dtype=bool)

    @property
    def compliant(self) -> bool:
        """True with a compliant half-shaft (``driveline.shaft_stiffness_Nm_rad > 0``)."""
        return bool(self.params["k_s_Nm_rad"][0] > 0)

    def reset(self, seed: int | None = None) -> Observation:
        """Initial state; returns the first observation.

        Parameters
        ----------
        seed : int, optional
            Seeds the speed-sensor noise (``None``: ``sensors.seed``), so a run is
            reproducible; with ideal sensors the plant is deterministic.

        Returns
        -------
        Observation
        """
        seed = check_int(seed, "seed", lo=0, hi=2**31 - 1, none_ok=True)
        self.seed = int(self.batch["sensors.seed"]) if seed is None else seed
        _lib.ms_plant_reset_batch(self.batch.size, _ptr(self.params, "ms_plant_params[]"),
                                  _ptr(self.state, "ms_plant_state[]"))
        self._k = 0
        self._ready = True
        self._gone[:] = False
        return self._observe(None)

    def _require_reset(self, what: str) -> None:
        if not self._ready:
            raise InputError(f"Plant.{what}: called before reset(); allowed: after Plant.reset(seed), which sets "
                             "the initial state", field=f"Plant.{what}")

    @property
    def true(self) -> PlantTruth:
        """The true state now (:class:`PlantTruth`; after :meth:`reset`)."""
        self._require_reset("true")
        n = self.batch.size
        ym, ye, v = np.empty(n), np.empty(n), np.empty(n)
        _batch_read(self.params, self.state, self.seed, ym, ye, v)
        s = self.state
        return PlantTruth(s["omega_m_rad_s"].copy(), s["omega_e_rad_s"].copy(), s["phase"].astype(np.int64), v,
                          s["twist_rad"].copy(), s["omega_wheel_rad_s"].copy(), s["F_c_N"].copy(), s["stalled"] != 0)

    def _observe(self, info: StepInfo | None) -> Observation:
        n = self.batch.size
        ym, ye, v = np.empty(n), np.empty(n), np.empty(n)
        _batch_read(self.params, self.state, self.seed, ym, ye, v)
        s = self.state
        lim = self._limits
        with np.errstate(invalid="ignore"):
            self._gone |= ((np.abs(s["omega_m_rad_s"]) > lim[:, LIM.LIM_OMEGA_RAD_S])
                           | (np.abs(s["omega_e_rad_s"]) > lim[:, LIM.LIM_OMEGA_RAD_S])
                           | (np.abs(v) > lim[:, LIM.LIM_V_M_S]))
        terminated = ~(np.isfinite(s["omega_m_rad_s"]) & np.isfinite(s["omega_e_rad_s"])) | self._gone
        extra = {"omega_m_rad_s": s["omega_m_rad_s"].copy(), "omega_e_rad_s": s["omega_e_rad_s"].copy(), "v_m_s": v,
                 "phase": s["phase"].astype(np.int64), "stalled": s["stalled"] != 0}
        return Observation(self._k * self.h, ym, ye, terminated, info, extra)

    def hold(self, T_m_Nm: np.ndarray, T_c_Nm: np.ndarray, T_e_Nm: np.ndarray, engine_on: np.ndarray,
             lockup: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> StepInfo:
        """Hold torques for one sample (open loop, e.g. to replay commands); returns what happened in it.

        Parameters
        ----------
        T_m_Nm, T_c_Nm, T_e_Nm : ndarray, shape (B,)
            Motor, clutch (magnitude: the capacity request) and engine torques, N m.
        engine_on : ndarray of bool, shape (B,)
            Engine run request.
        lockup : tuple of ndarray, optional
            Armed lock-up commands ``(T_m, T_c, T_e)`` (NaN ``T_c``: not armed).

        Returns
        -------
        StepInfo
        """
        n = self.batch.size
        cmd = Command(T_m_Nm, T_c_Nm, T_e_Nm, engine_on, np.full(n, int(Mode.SLIP)), np.full(n, np.nan),
                      lockup=lockup)
        info = self._step(cmd, "Plant.hold", "hold").info
        assert info is not None
        return info

    def step(self, command: Command) -> Observation:
        """Hold ``command`` for one sample and integrate exactly.

        Parameters
        ----------
        command : Command
            Torques (``T_c``'s magnitude is the capacity request, the slip sets its
            sign), the engine request and the optional armed lock-up commands.

        Returns
        -------
        Observation
            The next observation; ``info`` says what happened inside the sample, and
            ``terminated`` marks scenarios whose state became non-finite or whose event
            budget ran out, and (until the next :meth:`reset`) those given an absurd
            command or whose state overflowed (:mod:`modeshift.scenario.limits`: a torque
            beyond 100 times the vehicle's torque scale, a shaft or the vehicle beyond its
            speed limit).

        Raises
        ------
        InputError
            Before :meth:`reset`, or a command whose arrays are not of shape ``(B,)``
            and of their kind (:func:`~modeshift.signals.check_command`).
        """
        return self._step(command, "command", "step")

    def _step(self, command: Command, name: str, what: str) -> Observation:
        self._require_reset(what)
        n = self.batch.size
        command = check_command(command, n, name)
        nan = np.full(n, np.nan)
        lk = command.lockup if command.lockup is not None else (nan, nan, nan)
        out = np.zeros(n, L.OUT_DTYPE)
        with np.errstate(invalid="ignore"):
            torques = np.stack([command.T_m_Nm, command.T_c_Nm, command.T_e_Nm, *lk])
            self._gone |= np.any(np.abs(torques) > self._limits[:, LIM.LIM_T_NM], axis=0)

        def f(a, dtype):  # type: ignore[no-untyped-def]
            return _ptr(np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=dtype), (n,))),
                        "uint8_t[]" if dtype is np.uint8 else "double[]")

        _lib.ms_plant_step_batch(n, _ptr(self.params, "ms_plant_params[]"), _ptr(self.state, "ms_plant_state[]"),
                                 f(command.T_m_Nm, float), f(command.T_c_Nm, float), f(command.T_e_Nm, float),
                                 f(np.asarray(command.engine_on, dtype=bool), np.uint8), f(lk[0], float),
                                 f(lk[1], float), f(lk[2], float), self.h, int(self.energies),
                                 _ptr(out, "ms_plant_out[]"))
        self._k += 1
        info = StepInfo(
            T_m_Nm=out["T_m_Nm"].copy(), T_e_Nm=out["T_e_Nm"].copy(), T_c_Nm=out["T_c_Nm"].copy(),
            W_fric_J=out["W_fric_J"].copy(), t_lock_s=out["t_lock_s"].copy(), t_break_s=out["t_break_s"].copy(),
            E_motor_J=out["E_motor_J"].copy(), E_engine_J=out["E_engine_J"].copy(),
            E_viscous_J=out["E_viscous_J"].copy(), E_road_J=out["E_road_J"].copy(), E_isg_J=out["E_isg_J"].copy(),
            event_budget=out["event_budget"] != 0,
        )
        obs = self._observe(info)
        return Observation(obs.t_s, obs.omega_m_rad_s, obs.omega_e_rad_s, obs.terminated | info.event_budget, info,
                           obs.extra)
