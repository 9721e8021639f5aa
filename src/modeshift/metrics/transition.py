"""Transition metrics of the paper's section 4, in SI units, batched.

Definitions (sample ``k`` starts at ``t_k = k T_s``):

* vehicle speed ``v = w_m R / i`` (with a compliant half-shaft ``v = w_wheel R``);
  acceleration ``a_k = (v_{k+1} - v_k) / T_s``
  (the exact mean of dv/dt over sample ``k``); jerk
  ``j_k = (a_k - a_{k-1}) / T_s`` (finite difference at the controller period;
  a torque step at lock-up therefore reads as ``delta a / T_s``, which is how the
  baseline's lock-up shows as tens of m/s^3);
* transition start ``t_0``: first sample in mode 2 or above (the strategy starts
  the transition);
* ``slip_start_s``: start of the first sample in mode 3, i.e. from when the
  clutch is commanded to engage (the baseline's eq. (32) ramp starts at ``t_0``);
* ``lock_time_s``: the instant, located inside its sample, of the last lock-up
  after which the clutch stays locked to the end of the run (NaN: never locks);
* ``transition_duration_s = lock_time_s - t_0``;
  ``slip_duration_s = lock_time_s - slip_start_s``;
* transition window: samples with ``t_0 <= t_k <= lock_time_s + post_lock_s``
  (``post_lock_s`` = 5 samples by default, so the lock-up's jerk is inside);
  ``max_abs_jerk_m_s3``, ``accel_min_m_s2`` and ``accel_max_m_s2`` are taken
  over it; ``max_abs_jerk_horizon_m_s3`` over the whole run;
* ``clutch_friction_work_J``: eq. (31), ``W_sl = int |T_c| |w_e - w_m| dt`` over the
  whole run, integrated exactly by the plant (the paper's ``T_c`` is negative
  while it slips, the work is counted positive).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError
from ..signals import ClutchPhase, Mode
from ..validate import check_array, check_sample_time

__all__ = ["Metrics", "METRIC_KEYS", "compute_metrics"]

METRIC_KEYS = (
    "transition_duration_s",
    "slip_start_s",
    "lock_time_s",
    "slip_duration_s",
    "max_abs_jerk_m_s3",
    "max_abs_jerk_horizon_m_s3",
    "accel_min_m_s2",
    "accel_max_m_s2",
    "clutch_friction_work_J",
)


@dataclass(frozen=True)
class Metrics:
    """Metrics of one transition (see module docstring for each definition).

    NaN means undefined (for example no lock-up); :meth:`to_dict` gives ``None``.
    """

    transition_duration_s: float
    """Transition start to lock-up, s."""
    slip_start_s: float
    """Start of the clutch engagement (first mode-3 sample), s."""
    lock_time_s: float
    """Lock-up instant, s."""
    slip_duration_s: float
    """Engagement start to lock-up, s."""
    max_abs_jerk_m_s3: float
    """Largest |jerk| over the transition window, m/s^3."""
    max_abs_jerk_horizon_m_s3: float
    """Largest |jerk| over the whole run, m/s^3."""
    accel_min_m_s2: float
    """Smallest acceleration over the transition window, m/s^2."""
    accel_max_m_s2: float
    """Largest acceleration over the transition window, m/s^2."""
    clutch_friction_work_J: float
    """Clutch friction work W_sl of eq. (31), J."""

    def to_dict(self) -> dict[str, float | None]:
        """Metric keys to floats (``None`` where undefined)."""
        return {k: (None if (v is None or math.isnan(v)) else float(v)) for k, v in asdict(self).items()}


def compute_metrics(
    *,
    t_s: np.ndarray,
    Ts: float,
    mode: np.ndarray,
    phase: np.ndarray,
    t_lock_in_sample: np.ndarray,
    a: np.ndarray,
    jerk: np.ndarray,
    W_fric: np.ndarray,
    post_lock_s: float | None = None,
) -> dict[str, np.ndarray]:
    """Metrics for a batch from arrays of shape ``(N, B)``.

    Parameters
    ----------
    t_s : ndarray, shape (N,)
        Sample start times, s.
    Ts : float
        Sample time, s.
    mode : ndarray, shape (N, B)
        Strategy mode held over each sample.
    phase : ndarray, shape (N, B)
        Clutch phase at the end of each sample (2 = locked).
    t_lock_in_sample : ndarray, shape (N, B)
        Lock-up instant inside each sample from its start (NaN: none), s.
    a, jerk : ndarray, shape (N, B)
        Acceleration (m/s^2) and jerk (m/s^3) per sample.
    W_fric : ndarray, shape (N, B)
        Friction work per sample, J.
    post_lock_s : float, optional
        Part of the window after lock-up; default ``5 Ts``.

    Returns
    -------
    dict of str to ndarray of shape (B,)
        Keys :data:`METRIC_KEYS`.

    Raises
    ------
    InputError
        An array not of its shape (``mode`` 2-D, the others as documented), no samples, a mode or phase that is not
        one, a time that is not finite, ``Ts`` not a finite number > 0: one line naming it.
    """
    mode = check_array(mode, "mode", shape=(None, None), kind="int", lo=min(Mode), hi=max(Mode),
                       what="samples by scenarios, each a mode (modeshift.signals.Mode)")
    N, B = mode.shape
    if N == 0:
        raise InputError("mode: got no samples; allowed: an array of shape (N, B) with N >= 1 samples",
                         field="mode")
    t_s = check_array(t_s, "t_s", shape=(N,), finite=True, what="one per sample (mode's first axis)")
    Ts = check_sample_time(Ts)
    phase = check_array(phase, "phase", shape=(N, B), kind="int", lo=min(ClutchPhase), hi=max(ClutchPhase),
                        what="as mode, each a clutch phase (modeshift.signals.ClutchPhase)")
    t_lock_in_sample, a, jerk, W_fric = (check_array(x, k, shape=(N, B), what="as mode") for x, k in (
        (t_lock_in_sample, "t_lock_in_sample"), (a, "a"), (jerk, "jerk"), (W_fric, "W_fric")))
    if post_lock_s is None:
        post_lock_s = 5 * Ts
    post_lock_s = float(check_array(post_lock_s, "post_lock_s", shape=(), finite=True, lo=0.0))
    cols = np.arange(B)
    started = mode >= Mode.SPEEDUP
    has_start = started.any(axis=0)
    t0 = np.where(has_start, t_s[np.argmax(started, axis=0)], np.nan)
    in3 = mode >= Mode.SLIP
    has3 = in3.any(axis=0)
    slip_start = np.where(has3, t_s[np.argmax(in3, axis=0)], np.nan)
    # last lock-up after which the phase stays locked to the end
    locked = phase == ClutchPhase.LOCKED
    not_locked_rev = ~locked[::-1]
    # index of the last sample that ended unlocked (or -1)
    any_unlocked = not_locked_rev.any(axis=0)
    last_unlocked = np.where(any_unlocked, N - 1 - np.argmax(not_locked_rev, axis=0), -1)
    k_lock = last_unlocked + 1  # first sample of the final locked stretch
    stays = locked[-1]
    k_idx = np.clip(k_lock, 0, N - 1)
    tl = t_lock_in_sample[k_idx, cols]
    lock_time = np.where(stays & np.isfinite(tl), t_s[k_idx] + tl, np.nan)
    # locked from the start with no recorded event (e.g. clamped from t = 0)
    lock_time = np.where(stays & ~np.isfinite(tl) & (k_lock == 0), t_s[0], lock_time)
    tt = t_s[:, None]
    t_end = np.where(np.isfinite(lock_time), lock_time + post_lock_s, np.inf)  # no lock-up: to the end
    win = (tt >= t0[None, :]) & (tt <= t_end[None, :])
    with np.errstate(invalid="ignore"):
        jw = np.where(win & np.isfinite(jerk), np.abs(jerk), -np.inf)
        aw_min = np.where(win, a, np.inf)
        aw_max = np.where(win, a, -np.inf)
    has_win = win.any(axis=0)
    max_jerk = np.where(has_win, jw.max(axis=0), np.nan)
    max_jerk = np.where(np.isfinite(max_jerk), max_jerk, np.nan)
    jh = np.where(np.isfinite(jerk), np.abs(jerk), -np.inf).max(axis=0)
    return {
        "transition_duration_s": lock_time - t0,
        "slip_start_s": slip_start,
        "lock_time_s": lock_time,
        "slip_duration_s": lock_time - slip_start,
        "max_abs_jerk_m_s3": max_jerk,
        "max_abs_jerk_horizon_m_s3": np.where(np.isfinite(jh), jh, np.nan),
        "accel_min_m_s2": np.where(has_win, aw_min.min(axis=0), np.nan),
        "accel_max_m_s2": np.where(has_win, aw_max.max(axis=0), np.nan),
        # summed sample after sample: a running sum is strictly sequential (numpy's sum of a contiguous axis,
        # which the time axis of a batch of one is, would be pairwise)
        "clutch_friction_work_J": np.cumsum(W_fric, axis=0)[-1] if len(W_fric) else np.zeros(np.shape(W_fric)[1:]),
    }
