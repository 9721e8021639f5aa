"""Calibration: fit chosen scenario values to target metrics by bounded least squares.

The residual of target ``i`` is the normalised error ``(ours_i - target_i) / scale_i``
(``scale_i`` defaults to ``|target_i|``; for a zero target, one sample time
(0.01 s) for a time and 1 otherwise).  :func:`calibrate` minimises
``sum_i r_i^2`` over the free values inside their bounds with
:func:`scipy.optimize.least_squares` (trust-region reflective).  The free values
are mapped to ``[0, 1]`` and the Jacobian is taken by forward differences, with
all perturbed scenarios of one Jacobian run as ONE batch through
:func:`modeshift.simulate_batch` (the package's single engine).

Targets are Table 1 of the paper (``"table1"``) or a TOML file of a user's own
measured transition::

    # metric key = value, per controller (see modeshift.metrics.METRIC_KEYS)
    [paper-mpc]
    lock_time_s = 0.91
    clutch_friction_work_J = 7.47

    [scale]            # optional: normalisation per metric key
    lock_time_s = 0.05

A run that does not lock up has undefined metrics; during the search such a
point gets the residual :data:`UNDEFINED_RESIDUAL` for each undefined target so
that the optimiser moves away from it, and a fit that ends at such a point is
reported as a failure, never as a number.

A fitted value that ends on a bound of its range (within :data:`AT_BOUND_TOL` of
the range) is flagged (:attr:`CalibrationResult.at_bound`, ``at_bound`` in
:meth:`CalibrationResult.to_dict`): the best value may lie outside the range, and
:func:`widened_range` proposes a wider one.

Tuning by a cost (:func:`tune`, ``modeshift calibrate --cost bench-v1``): instead of
targets, a strategy's free gains minimise the benchmark's cost
(:mod:`modeshift.bench.cost`) on its nominal case.  The free values default to the
strategy's ``StrategySpec.tunable`` fields over their whole allowed ranges
(:func:`tunable_free`).  Each value is searched in a box coordinate ``z`` in ``[0, 1]``
(:func:`search_scale`): logarithmic for a positive range spanning at least a factor
100, ``log(1 + x)`` for a range from 0 to at least 100 (in the value's unit), linear
otherwise, so that a weight from 1e-9 to 1e9 or a capacity from 0 to 2000 N m gets as
many trial points per factor of 10 as per step of its useful region.  The procedure
(settings :data:`modeshift.bench.cost.TUNING`):

1. the scenario's own values and ``starts`` scrambled Sobol points (seeded) of the box,
   run as ONE batch;
2. from each of the ``refine`` cheapest distinct start points, Nelder-Mead in the box
   with bounds (:func:`scipy.optimize.minimize`, fixed tolerances and run budget);
3. the cheapest point of all runs, rounded to 6 significant digits (what the tuned file
   holds) and run once more: its cost and metrics are the result.

Every run is deterministic (the nominal case has no sensor noise and the batch engine
gives each scenario bit for bit the metrics of a single run), so the same command
gives the same values.

The modules: :mod:`.free` (the free values and their ranges), :mod:`.targets` (what a fit aims at),
:mod:`.fit` (least squares), :mod:`.tuning` (by the benchmark cost); everything is re-exported here.
"""

from __future__ import annotations

from .fit import UNDEFINED_RESIDUAL, CalibrationError, CalibrationResult, calibrate, evaluate, fitted_scenario
from .free import AT_BOUND_TOL, FreeParameter, bound_reached, parse_free, widened_range
from .targets import TABLE1_TARGET_KEYS, Target, load_targets
from .tuning import TUNED_DIGITS, TuningResult, check_tunable, evaluate_cost, search_scale, tunable_free, tune
from .tuning import _to_x as _to_x  # the box coordinates of the tuning's search, for tests
from .tuning import _to_z as _to_z

__all__ = [
    "FreeParameter",
    "Target",
    "CalibrationResult",
    "CalibrationError",
    "UNDEFINED_RESIDUAL",
    "AT_BOUND_TOL",
    "TABLE1_TARGET_KEYS",
    "parse_free",
    "load_targets",
    "evaluate",
    "calibrate",
    "fitted_scenario",
    "bound_reached",
    "widened_range",
    "TUNED_DIGITS",
    "search_scale",
    "tunable_free",
    "check_tunable",
    "TuningResult",
    "evaluate_cost",
    "tune",
]
