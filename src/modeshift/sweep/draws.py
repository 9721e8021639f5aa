"""Monte Carlo draws of a sweep: the distributions and their sampling.

``truncnormal`` draws are exact in the far tail too: a window more than 30
standard deviations from the mean is sampled by inversion of the tail written
with the Mills ratio (:func:`truncnormal_from_uniform`); nearer windows keep the
plain inversion of the normal CDF, so their draws do not change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["DISTRIBUTIONS", "Draw", "truncnormal_from_uniform"]

DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "sd"),
    "truncnormal": ("mean", "sd", "low", "high"),
}
"""Monte Carlo distributions and their parameters, in order."""

_TAIL_SD = 30.0
"""Standardised distance of a truncnormal window beyond which the tail inversion is used."""

_SQRT_HALF_PI = math.sqrt(0.5 * math.pi)


def _mills(x: np.ndarray) -> np.ndarray:
    """Mills ratio ``R(x) = (1 - Phi(x)) / phi(x)``, accurate for large ``x``."""
    from scipy.special import erfcx

    return _SQRT_HALF_PI * erfcx(x / math.sqrt(2.0))


def _tail_offsets(u: np.ndarray, a: float, w: float) -> np.ndarray:
    """Offsets ``t = z - a`` of a standard normal truncated to ``[a, a + w]``, ``a > 0``, by inversion at ``u``.

    With ``G(t) = (1 - Phi(a + t)) / (1 - Phi(a)) = exp(-(a t + t^2/2)) R(a + t) / R(a)``
    (``R`` the Mills ratio) the draw solves ``-log G(t) = -log(1 - u (1 - G(w)))``;
    ``h(t) = -log G(t)`` is increasing and convex with ``h'(t) = 1 / R(a + t)``, so
    Newton's method started right of the root (from the quadratic part of ``h``)
    converges monotonically.  No difference of tail probabilities is formed, so
    nothing underflows or cancels however far out the window is.
    """
    log_ra = np.log(_mills(np.asarray(a, dtype=float)))
    with np.errstate(over="ignore", invalid="ignore"):
        log_gw = -(a * w + 0.5 * w * w) + np.log(_mills(np.asarray(a + w, dtype=float))) - log_ra
    c = -np.expm1(log_gw)  # 1 - G(w), the window's share of the tail
    e = -np.log1p(-u * c)
    t = 2.0 * e / (a * (1.0 + np.sqrt(1.0 + 2.0 * e / (a * a))))
    for _ in range(50):
        r = _mills(a + t)
        step = (a * t + 0.5 * t * t - np.log(r) + log_ra - e) * r
        t_new = np.clip(t - step, 0.0, w)
        done = np.all(np.abs(t_new - t) <= 1e-13 * np.abs(t_new))
        t = t_new
        if done:
            break
    return t


def truncnormal_from_uniform(u: np.ndarray, mean: float, sd: float, low: float, high: float) -> np.ndarray:
    """Normal ``(mean, sd)`` draws truncated to ``[low, high]``, by inversion of uniforms ``u`` in ``[0, 1)``.

    Within 30 standard deviations of the mean the normal CDF is inverted
    directly (on the side of the mean where the tail is the more accurate).
    A window farther out, where the normal CDF underflows, is inverted in the
    tail written with the Mills ratio (exact to a few units in the last place
    of the offset from the near bound), so the draws pile up against the near
    bound as they should.

    Parameters
    ----------
    u : ndarray
        Uniforms in ``[0, 1)``, one per draw.
    mean, sd : float
        Mean and standard deviation of the normal (``sd > 0``).
    low, high : float
        The window, ``low < high``.

    Returns
    -------
    ndarray
        One draw per uniform, in ``[low, high]``.

    Examples
    --------
    >>> x = truncnormal_from_uniform(np.array([0.0, 0.5]), 0.02, 0.0001, 0.5, 0.6)
    >>> bool(np.all((x >= 0.5) & (x < 0.5 + 1e-6)))
    True
    """
    from scipy.special import ndtr, ndtri

    a, b = (low - mean) / sd, (high - mean) / sd
    if a > _TAIL_SD:  # far in the upper tail: offsets above ``low``
        return np.clip(low + sd * _tail_offsets(u, a, b - a), low, high)
    if b < -_TAIL_SD:  # far in the lower tail: the mirror image, offsets below ``high``
        return np.clip(high - sd * _tail_offsets(u, -b, b - a), low, high)
    flip = a > 0  # both bounds in the upper tail: invert the mirrored lower tail
    if flip:
        a, b = -b, -a
    pa, pb = ndtr(a), ndtr(b)
    z = ndtri(pa + u * (pb - pa))
    x = mean + sd * (-z if flip else z)
    return np.clip(x, low, high)


@dataclass(frozen=True)
class Draw:
    """One Monte Carlo value: a ``--set`` name, a distribution and its parameters."""

    name: str
    dist: str
    params: tuple[float, ...]

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` draws from ``rng``.

        ``truncnormal`` draws by inversion (:func:`truncnormal_from_uniform`),
        so it uses exactly ``n`` uniforms.

        Parameters
        ----------
        rng : numpy.random.Generator
        n : int
            Number of draws.
        """
        p = self.params
        if self.dist == "uniform":
            return rng.uniform(p[0], p[1], n)
        if self.dist == "normal":
            return rng.normal(p[0], p[1], n)
        return truncnormal_from_uniform(rng.uniform(0.0, 1.0, n), *p)

