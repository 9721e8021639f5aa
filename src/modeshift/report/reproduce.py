"""``modeshift reproduce``: run every study, write results, CSVs, figures and the page.

Output folder layout::

    DIR/results.json        {experiment name: [row, ...]}, rows as in modeshift.experiments
    DIR/<experiment>.csv    one per experiment, one row per run
    DIR/figures/figNN_*.png and .svg
    DIR/meta.json           versions, command, wall time, the claims checked
    DIR/index.html          the report (figures embedded); it links DIR/bench/leaderboard.html where that
                            exists (``modeshift bench --out DIR/bench``, which ``make run`` runs first)
"""

from __future__ import annotations

import json
import math
import platform
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..experiments import Experiment, ExperimentResult, list_experiments, load_experiment, run_experiments, write_csv
from ..fileio import check_output_dir, check_output_entries, make_dir, write_text
from ..jsonio import dump_json
from ..paper import TABLE1_TOLERANCE
from .figures import FigureFile, make_figures
from .html import write_html

__all__ = ["ReproduceOutput", "reproduce", "check_claims", "versions", "BENCH_PAGE"]

BENCH_PAGE = "bench/leaderboard.html"
"""Where the benchmark's page is linked from, relative to the report's folder."""


@dataclass
class ReproduceOutput:
    """What :func:`reproduce` wrote and computed."""

    out: Path
    results: dict[str, ExperimentResult]
    figures: list[FigureFile]
    claims: list[tuple[str, str, bool]]
    wall_time_s: float


def versions() -> dict[str, str]:
    """Versions of modeshift, Python and the numerical libraries."""
    from importlib.metadata import version

    import matplotlib
    import scipy

    return {
        "modeshift": version("modeshift"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "matplotlib": matplotlib.__version__,
        "platform": platform.platform(terse=True),
    }


def _accel_variation(res: ExperimentResult, controller: str) -> float:
    """Total variation of the acceleration over the transition, sum |a_k - a_{k-1}| (m/s^2).

    A smooth speed curve changes its slope little; this measures how much the
    slope of the vehicle speed changes from the transition start to 5 samples
    after the later of the two strategies' lock-ups.
    """
    br = res.runs[controller]
    t_end = max(float(np.nanmax(r.metrics["lock_time_s"])) for r in res.runs.values()) + 0.05
    a = br.a_m_s2[:, 0]
    k = int(np.searchsorted(br.t_s, t_end))
    return float(np.abs(np.diff(a[: k + 1])).sum())


def check_claims(results: Mapping[str, ExperimentResult]) -> list[tuple[str, str, bool]]:
    """The paper's qualitative claims of section 4, checked against our numbers.

    Parameters
    ----------
    results : mapping of str to ExperimentResult
        Experiment results by name (the shipped names are recognised).

    Returns
    -------
    list of (claim, evidence, holds)
        Only claims whose studies were run are checked.
    """
    out: list[tuple[str, str, bool]] = []

    def ok(x: Any) -> bool:
        return x is not None and not (isinstance(x, float) and math.isnan(x))

    if "table1" in results:
        res = results["table1"]
        by = {r["controller"]: r for r in res.rows}
        if {"paper-mpc", "baseline"} <= set(by):
            m, b = by["paper-mpc"], by["baseline"]
            keys = (
                "max_abs_jerk_m_s3",
                "clutch_friction_work_J",
                "accel_min_m_s2",
                "accel_max_m_s2",
                "slip_duration_s",
                "transition_duration_s",
            )
            if all(ok(m[k]) and ok(b[k]) for k in keys):
                out.append(
                    (
                        "Less vehicle jerk than the baseline (4.1, Fig. 5)",
                        f"max |jerk| {m['max_abs_jerk_m_s3']:.2f} vs {b['max_abs_jerk_m_s3']:.1f} m/s³",
                        m["max_abs_jerk_m_s3"] < b["max_abs_jerk_m_s3"],
                    )
                )
                out.append(
                    (
                        "Jerk below the German recommendation of 10 m/s³ (4.1)",
                        f"max |jerk| {m['max_abs_jerk_m_s3']:.2f} m/s³",
                        m["max_abs_jerk_m_s3"] < 10.0,
                    )
                )
                out.append(
                    (
                        "Less clutch friction work than the baseline (4.1, Fig. 8)",
                        f"W_sl {m['clutch_friction_work_J']:.2f} vs {b['clutch_friction_work_J']:.1f} J",
                        m["clutch_friction_work_J"] < b["clutch_friction_work_J"],
                    )
                )
                rm = m["accel_max_m_s2"] - m["accel_min_m_s2"]
                rb = b["accel_max_m_s2"] - b["accel_min_m_s2"]
                out.append(
                    (
                        "Narrower acceleration range, less torque interruption (4.1, Fig. 6)",
                        f"{m['accel_min_m_s2']:.3f}…{m['accel_max_m_s2']:.3f} (width {rm:.3f}) vs "
                        f"{b['accel_min_m_s2']:.3f}…{b['accel_max_m_s2']:.3f} (width {rb:.3f}) m/s²; "
                        f"min acceleration {'positive' if m['accel_min_m_s2'] > 0 else 'not positive'}",
                        rm < rb and m["accel_min_m_s2"] > b["accel_min_m_s2"],
                    )
                )
                vm, vb = _accel_variation(res, "paper-mpc"), _accel_variation(res, "baseline")
                out.append(
                    (
                        "Vehicle speed changes more smoothly (4.1, Fig. 7)",
                        f"total variation of the acceleration over the transition {vm:.3f} vs {vb:.3f} m/s²",
                        vm < vb,
                    )
                )
                out.append(
                    (
                        "Shorter slipping, longer transition than the baseline (4.1: 0.09 s shorter, 0.59 s longer)",
                        f"slip {m['slip_duration_s']:.3f} vs {b['slip_duration_s']:.3f} s "
                        f"({b['slip_duration_s'] - m['slip_duration_s']:+.3f} s shorter); transition "
                        f"{m['transition_duration_s'] - b['transition_duration_s']:+.3f} s longer",
                        m["slip_duration_s"] < b["slip_duration_s"]
                        and m["transition_duration_s"] > b["transition_duration_s"],
                    )
                )
    for name, key, what in (
        ("sensitivity_rw2", "controller.r_w2", "r_w2"),
        ("sensitivity_epsilon", "supervisor.epsilon_rad_s", "ε"),
    ):
        if name in results:
            rows = [r for r in results[name].rows if ok(r["clutch_friction_work_J"])]
            if len(rows) >= 2:
                w = [r["clutch_friction_work_J"] for r in rows]
                j = [r["max_abs_jerk_m_s3"] for r in rows]
                ev = "; ".join(
                    f"{what} = {r[key]:g}: W_sl {r['clutch_friction_work_J']:.2f} J, "
                    f"|jerk| {r['max_abs_jerk_m_s3']:.2f} m/s³, slip {r['slip_duration_s']:.3f} s"
                    for r in rows
                )
                out.append(
                    (
                        f"The strategy is sensitive to {what} (4.2): W_sl changes by more than a factor 2",
                        ev,
                        max(w) > 2 * min(w),
                    )
                )
                if name == "sensitivity_epsilon":
                    out.append(
                        (
                            "ε has a significant influence on vehicle jerk (4.2.2, Fig. 12): |jerk| changes by "
                            "more than a factor 2",
                            ev,
                            max(j) > 2 * min(j),
                        )
                    )
    base_w = None
    if "table1" in results:
        bw = [r["clutch_friction_work_J"] for r in results["table1"].rows if r["controller"] == "baseline"]
        base_w = bw[0] if bw and ok(bw[0]) else None
    for name, key, what in (
        ("adaptiveness_fr", "road.f_r", "f_r"),
        ("adaptiveness_driver", "driver.demand_rate_Nm_s", "pedal rate"),
    ):
        if name in results:
            rows = results[name].rows
            good = all(ok(r["max_abs_jerk_m_s3"]) and r["max_abs_jerk_m_s3"] < 10.0 for r in rows)
            limit = "" if base_w is None else f" and W_sl below 10 % of the baseline's {base_w:.0f} J"
            if base_w is not None:
                good = good and all(
                    ok(r["clutch_friction_work_J"]) and r["clutch_friction_work_J"] < 0.1 * base_w for r in rows
                )
            ev = "; ".join(
                f"{what} = {r[key]:g}: |jerk| {r['max_abs_jerk_m_s3']:.2f} m/s³, "
                f"W_sl {r['clutch_friction_work_J']:.2f} J ({r['status']})"
                for r in rows
            )
            out.append((f"Adaptive to {what} (4.3): |jerk| below 10 m/s³{limit} for every value", ev, good))
    return out


def _load(experiments: Sequence[str] | None, scenario: str | None) -> list[Experiment]:
    names = list(experiments) if experiments else list_experiments()
    return [load_experiment(n, scenario) for n in names]


def reproduce(
    out: Path,
    experiments: Sequence[str] | None = None,
    scenario: str | None = None,
    command: str = "modeshift reproduce",
) -> ReproduceOutput:
    """Run the experiments and write the report folder.

    Parameters
    ----------
    out : Path
        Output folder (created).
    experiments : sequence of str, optional
        Experiment names or TOML files; default every shipped experiment (the
        paper's section 4).
    scenario : str, optional
        Base scenario for every experiment instead of each file's own.
    command : str
        The command line recorded in the report.

    Returns
    -------
    ReproduceOutput
    """
    t0 = time.perf_counter()
    exps = _load(experiments, scenario)
    check_output_dir(out, "--out")
    check_output_entries(out, "--out", folders=("figures",), files=(
        "results.json", "index.html", "meta.json", *(f"{e.name}.csv" for e in exps)))
    make_dir(out, named_by_user=True)
    results = run_experiments(exps)
    used: set[str] = set()
    figs: list[FigureFile] = []
    for res in results.values():
        figs += make_figures(res, out / "figures", used)
    figs.sort(key=lambda f: f.number)
    for name, res in results.items():
        write_csv(res.rows, out / f"{name}.csv")
    write_text(out / "results.json", dump_json({n: r.rows for n, r in results.items()}, ensure_ascii=False) + "\n")
    claims = check_claims(results)
    wall = time.perf_counter() - t0
    vers = versions()
    write_html(
        out / "index.html",
        results,
        figs,
        claims=claims,
        tolerance=TABLE1_TOLERANCE,
        versions=vers,
        command=command,
        wall_time_s=wall,
        bench_page=BENCH_PAGE if (out / BENCH_PAGE).is_file() else None,
    )
    meta = {
        "command": command,
        "versions": vers,
        "wall_time_s": wall,
        "experiments": {n: r.experiment.source for n, r in results.items()},
        "claims": [{"claim": c, "evidence": e, "holds": h} for c, e, h in claims],
    }
    write_text(out / "meta.json", json.dumps(meta, indent=2, ensure_ascii=False) + "\n")
    return ReproduceOutput(out, results, figs, claims, time.perf_counter() - t0)
