"""``modeshift sweep-report``: quantiles, worst cases, heat maps and histograms of a sweep.

Worst cases come with the ``modeshift run`` command line that reproduces each
one (the base scenario, the controller, the sweep's ``[set]`` values and the
row's varied values, written with ``repr`` so that they read back to the same
float).  The figures are PNG files drawn with matplotlib's Agg backend.

Two different things are reported and labelled apart: the *run status* of a
row (``ok``, ``no_lockup``, ``failed: ...``, ``invalid: ...``: whether the
simulation ran and locked up) and, for the jerk metrics, a *comfort verdict*
against the limits the paper quotes (section 4): 10 m/s³, the German
recommendation, and 17.64 m/s³, the Chinese one (:data:`JERK_LIMITS_M_S3`;
"within" means below the limit).  The jerk histograms draw both limits.

Only the manifest's listed chunks that pass verification are read
(:func:`modeshift.sweep.read_rows`); a chunk left out or a file the manifest
does not list is named in a one-line notice, and the head line says the sweep
is incomplete.
"""

from __future__ import annotations

import math
import shlex
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import make_dir, save_figure
from ..metrics import JERK_LIMITS_M_S3, METRIC_KEYS
from ..scenario import ScenarioError, field_specs
from ..sweep import store

__all__ = ["sweep_report", "repro_command", "quantile_table", "comfort_verdict", "comfort_counts", "histogram_figure",
           "histograms", "WORST", "UNITS", "JERK_LIMITS_M_S3", "JERK_METRICS"]

JERK_METRICS = ("max_abs_jerk_m_s3", "max_abs_jerk_horizon_m_s3")
"""Metrics judged against :data:`JERK_LIMITS_M_S3`."""

WORST = {
    "transition_duration_s": "max",
    "slip_start_s": "max",
    "lock_time_s": "max",
    "slip_duration_s": "max",
    "max_abs_jerk_m_s3": "max",
    "max_abs_jerk_horizon_m_s3": "max",
    "accel_min_m_s2": "min",
    "accel_max_m_s2": "max",
    "clutch_friction_work_J": "max",
}
"""Which end of each metric is the bad one."""

UNITS = {
    "transition_duration_s": "s", "slip_start_s": "s", "lock_time_s": "s", "slip_duration_s": "s",
    "max_abs_jerk_m_s3": "m/s^3", "max_abs_jerk_horizon_m_s3": "m/s^3", "accel_min_m_s2": "m/s^2",
    "accel_max_m_s2": "m/s^2", "clutch_friction_work_J": "J",
}

DEFAULT_METRICS = ("max_abs_jerk_m_s3", "clutch_friction_work_J", "transition_duration_s")
QUANTILES = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)


def _set_value(name: str, v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v + '"'
    fs = field_specs().get(name)
    if fs is not None and fs.integer and float(v) == int(v):
        return str(int(v))
    return repr(float(v))


def repro_command(manifest: dict[str, Any], row: Any) -> str:
    """The ``modeshift run`` command that reproduces one row of the sweep.

    Parameters
    ----------
    manifest : dict
        The sweep's manifest (base scenario, controller, ``[set]``, varied names).
    row : mapping
        One row of the sweep (its varied values by name).
    """
    spec = manifest["spec"]
    parts = ["modeshift", "run", "--scenario", spec["scenario"], "--controller", spec["controller"]]
    for k, v in spec["set"].items():
        parts += ["--set", f"{k}={_set_value(k, v)}"]
    for k in manifest["varied"]:
        parts += ["--set", f"{k}={_set_value(k, row[k])}"]
    return " ".join(shlex.quote(p) for p in parts)


def comfort_verdict(jerk_m_s3: float) -> str:
    """The comfort verdict on a maximum |jerk| against :data:`JERK_LIMITS_M_S3` (one short phrase).

    Parameters
    ----------
    jerk_m_s3 : float
        Maximum absolute jerk [m/s^3].

    Examples
    --------
    >>> comfort_verdict(16.8)
    'comfort: over 10 m/s^3 (Germany), within 17.64 m/s^3 (China)'
    """
    if not math.isfinite(jerk_m_s3):
        return "comfort: undefined"
    parts = [f"{'within' if jerk_m_s3 < lim else 'over'} {lim:g} m/s^3 ({where})"
             for where, lim in JERK_LIMITS_M_S3.items()]
    return "comfort: " + ", ".join(parts)


def comfort_counts(df: Any, metric: str) -> dict[str, int]:
    """Rows with a defined ``metric`` and, per limit of :data:`JERK_LIMITS_M_S3`, how many are within it.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of a sweep.
    metric : str
        A jerk metric of :data:`JERK_METRICS`.
    """
    v = df[metric].to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    return {"n": int(v.size), **{where: int((v < lim).sum()) for where, lim in JERK_LIMITS_M_S3.items()}}


def quantile_table(df: Any) -> list[dict[str, Any]]:
    """Per metric: number of defined values and the quantiles of :data:`QUANTILES`.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of a sweep.
    """
    rows = []
    for k in METRIC_KEYS:
        v = df[k].to_numpy(dtype=float)
        v = v[np.isfinite(v)]
        q = np.quantile(v, QUANTILES) if v.size else np.full(len(QUANTILES), np.nan)
        qs = {f"q{round(100 * p):02d}": float(x) for p, x in zip(QUANTILES, q, strict=True)}
        rows.append({"metric": k, "n": int(v.size), **qs})
    return rows


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "-"
    return f"{v:.4g}"


def _bins(values: np.ndarray, max_levels: int = 25, n_bins: int = 12) -> tuple[np.ndarray, list[str], bool]:
    """Cell index per value, cell labels, and whether the axis is discrete (grid values)."""
    u = np.unique(values)
    if u.size <= max_levels:
        return np.searchsorted(u, values), [f"{x:.4g}" for x in u], True
    edges = np.linspace(u[0], u[-1], n_bins + 1)
    idx = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, n_bins - 1)
    return idx, [f"{0.5 * (a + b):.4g}" for a, b in zip(edges[:-1], edges[1:], strict=True)], False


def heatmap(df: Any, metric: str, x: str, y: str, path: Path, title: str) -> None:
    """Mean of ``metric`` per cell of ``x`` by ``y`` (grid values or equal bins), as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xi, xl, _ = _bins(df[x].to_numpy(dtype=float))
    yi, yl, _ = _bins(df[y].to_numpy(dtype=float))
    v = df[metric].to_numpy(dtype=float)
    ok = np.isfinite(v)
    S = np.zeros((len(yl), len(xl)))
    C = np.zeros((len(yl), len(xl)))
    np.add.at(S, (yi[ok], xi[ok]), v[ok])
    np.add.at(C, (yi[ok], xi[ok]), 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        M = np.where(C > 0, S / C, np.nan)
    fig, ax = plt.subplots(figsize=(1.6 + 0.75 * max(len(xl), 5), 1.6 + 0.5 * max(len(yl), 5)), dpi=110)
    im = ax.imshow(np.ma.masked_invalid(M), origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xl)), xl, rotation=45 if len(xl) > 6 else 0, ha="right" if len(xl) > 6 else "center")
    ax.set_yticks(range(len(yl)), yl)
    ax.set_xlabel(f"{x} [{field_specs()[x].unit}]")
    ax.set_ylabel(f"{y} [{field_specs()[y].unit}]")
    cb = fig.colorbar(im, ax=ax)
    cb.set_label(f"mean {metric} [{UNITS[metric]}]")
    ax.set_title(title, fontsize=9)
    if len(xl) * len(yl) <= 120:
        finite = M[np.isfinite(M)]
        mid = 0.5 * (finite.min() + finite.max()) if finite.size else 0.0
        for (r, c), val in np.ndenumerate(M):
            if math.isfinite(val):
                ax.text(c, r, f"{val:.3g}", ha="center", va="center", fontsize=7,
                        color="black" if val > mid else "white")
            else:
                ax.text(c, r, "n/a", ha="center", va="center", fontsize=7, color="0.4")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def _on_a_lattice(u: np.ndarray) -> bool:
    """Sorted distinct values spaced by whole multiples of one step (sample instants, not measured values).

    The step is the smallest gap divided by 1 to 20, and no finer than a 200th of the range.
    """
    d = np.diff(u)
    for k in range(1, 21):
        step = d.min() / k
        if step < (u[-1] - u[0]) / 200:
            return False
        m = d / step
        if np.allclose(m, np.round(m), rtol=0, atol=1e-6):
            return True
    return False


def histogram_figure(df: Any, title: str) -> Any:
    """Histogram of every metric (defined values), 3 x 3 panels; the jerk panels draw both comfort limits.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of a sweep.
    title : str
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        Close it with ``matplotlib.pyplot.close``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 3, figsize=(12, 9), dpi=100)
    n = len(df)
    for ax, k in zip(axes.flat, METRIC_KEYS, strict=True):
        v = df[k].to_numpy(dtype=float)
        v = v[np.isfinite(v)]
        if v.size:
            u = np.unique(v)
            if u.size == 1:
                bins: Any = 1
            elif u.size <= 60 and _on_a_lattice(u):  # a quantised metric (sample instants): one bar per value
                mids = 0.5 * (u[1:] + u[:-1])
                bins = np.concatenate([[u[0] - (mids[0] - u[0])], mids, [u[-1] + (u[-1] - mids[-1])]])
            else:
                bins = 40
            ax.hist(v, bins=bins, color="tab:blue", edgecolor="white", linewidth=0.3)
        else:
            ax.text(0.5, 0.5, "no defined values", ha="center", va="center", transform=ax.transAxes)
        if k in JERK_METRICS:
            for (where, lim), style in zip(JERK_LIMITS_M_S3.items(), ("--", ":"), strict=True):
                ax.axvline(lim, color="tab:red", linestyle=style, linewidth=1.2,
                           label=f"{lim:g} m/s^3 comfort limit ({where})")
            lo, hi = ax.get_xlim()
            top = max(JERK_LIMITS_M_S3.values())
            ax.set_xlim(min(lo, 0.0), max(hi, 1.05 * top))  # both limits in view
            ax.legend(fontsize=6, loc="center right")
        ax.set_title(k, fontsize=9)
        ax.set_xlabel(UNITS[k], fontsize=8)
        ax.set_ylabel("transitions", fontsize=8)
        ax.tick_params(labelsize=7)
        if v.size < n:
            ax.text(0.98, 0.95, f"{n - v.size} undefined", ha="right", va="top", fontsize=7, transform=ax.transAxes,
                    color="tab:red")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def histograms(df: Any, path: Path, title: str) -> None:
    """Write :func:`histogram_figure` as PNG.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of a sweep.
    path : Path
        The PNG file.
    title : str
        The figure's title.
    """
    import matplotlib.pyplot as plt

    fig = histogram_figure(df, title)
    save_figure(fig, path)
    plt.close(fig)


def sweep_report(out: str | Path, *, metrics: list[str] | None = None, top: int = 3, x: str | None = None,
                 y: str | None = None, png_dir: str | Path | None = None, console: Any = None,
                 notice: Any = None) -> dict[str, Any]:
    """Print the report of the sweep in ``out`` and write its PNGs.

    Parameters
    ----------
    out : str or Path
        Directory written by :func:`~modeshift.sweep.run_sweep`.
    metrics : list of str, optional
        Metrics to rank and draw (default :data:`DEFAULT_METRICS`).
    top : int
        Worst cases per metric.
    x, y : str, optional
        Varied names of the heat maps' axes (default: the first two varied names).
    png_dir : str or Path, optional
        Directory of the PNGs (default ``out/_report``: a name starting with ``_``,
        so ``pandas.read_parquet(out)`` still reads exactly the rows).
    console : rich.console.Console, optional
    notice : callable, optional
        ``notice(line)`` for each chunk left out and files the manifest does not list
        (default: :class:`~modeshift.sweep.SweepWarning` warnings).

    Returns
    -------
    dict
        ``quantiles`` (rows of :func:`quantile_table`), ``worst`` (metric ->
        list of ``{row, value, status, comfort, command}``; ``status`` is the
        run's status, ``comfort`` the verdict of :func:`comfort_verdict` for
        the jerk metrics, else None), ``status`` (counts of run status),
        ``comfort`` (jerk metric -> :func:`comfort_counts`) and ``figures``
        (paths written).
    """
    from ..cli.common import make_console
    from ..cli.tables import Col, print_fitted
    from ..sweep.runner import read_rows

    out = Path(out)
    manifest = store.read_manifest(out) if out.is_dir() else None
    if manifest is None:
        raise ScenarioError(f"sweep-report: {out} holds no sweep ({store.MANIFEST} not found); allowed: a directory "
                            "written by modeshift sweep")
    con = console or make_console()
    metrics = list(metrics or DEFAULT_METRICS)
    for m in metrics:
        if m not in METRIC_KEYS:
            raise ScenarioError(f"--metric: got {m!r}; allowed: {', '.join(METRIC_KEYS)}")
    if top < 0:
        raise ScenarioError(f"--top: got {top}; allowed: an integer >= 0")
    varied = manifest["varied"]
    for opt, name in (("--x", x), ("--y", y)):
        if name is not None and name not in varied:
            raise ScenarioError(f"{opt}: got {name!r}; allowed: one of the varied names {', '.join(varied)}")
    df = read_rows(out, notice=notice)
    spec = manifest["spec"]
    total = manifest["total_rows"]
    head = f"{spec['controller']} on {spec['scenario']}: {len(df)} of {total} transitions"
    con.print(head + ("" if len(df) == total else " (incomplete: finish with modeshift sweep --resume)"), markup=False)
    if df.empty:
        return {"quantiles": [], "worst": {}, "status": {}, "comfort": {}, "figures": []}
    kinds = df["status"].str.split(":", n=1).str[0].value_counts().to_dict()
    con.print("run status (did the simulation run and lock up): "
              + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())), markup=False)
    comfort: dict[str, dict[str, int]] = {}
    for m in JERK_METRICS:
        c = comfort_counts(df, m)
        comfort[m] = c
        con.print(f"comfort, {m}: " + ", ".join(
            f"{c[where]} of {c['n']} within {lim:g} m/s^3 ({where})" for where, lim in JERK_LIMITS_M_S3.items()),
            markup=False, highlight=False)

    qrows = quantile_table(df)
    cols = [Col("metric", numeric=False), Col("unit", numeric=False), Col("n"),
            *(Col({0.0: "min", 1.0: "max"}.get(p, f"p{round(100 * p)}")) for p in QUANTILES)]
    print_fitted(con, "metrics over the sweep (defined values)", cols,
                 [[r["metric"], UNITS[r["metric"]], str(r["n"]), *(_fmt(r[f"q{round(100 * p):02d}"])
                                                                   for p in QUANTILES)] for r in qrows])

    worst: dict[str, list[dict[str, Any]]] = {}
    for m in metrics:
        v = df[m].to_numpy(dtype=float)
        ok = np.flatnonzero(np.isfinite(v))
        order = ok[np.argsort(v[ok], kind="stable")]
        if WORST[m] == "max":
            order = order[::-1]
        picks = []
        for j in order[:top]:
            row = df.iloc[int(j)]
            value = float(row[m])
            picks.append({"row": int(row["row"]), "value": value, "status": row["status"],
                          "comfort": comfort_verdict(value) if m in JERK_METRICS else None,
                          "command": repro_command(manifest, row)})
        worst[m] = picks
        if picks:
            con.print(f"\nworst {m} ({WORST[m]}imum) [{UNITS[m]}]:", markup=False)
            for p in picks:
                verdict = f"; {p['comfort']}" if p["comfort"] else ""
                con.print(f"  row {p['row']}: {p['value']:.6g} {UNITS[m]} (run status {p['status']}{verdict})\n"
                          f"    {p['command']}", markup=False, highlight=False, soft_wrap=True)
    bad = df[~df["status"].isin(["ok"])]
    if len(bad):
        con.print(f"\nrows whose run status is not ok ({len(bad)}), first {min(top, len(bad))}:", markup=False)
        for _, row in bad.head(top).iterrows():
            con.print(f"  row {int(row['row'])}: {row['status']}\n    {repro_command(manifest, row)}",
                      markup=False, highlight=False, soft_wrap=True)

    pdir = Path(png_dir) if png_dir is not None else out / "_report"
    make_dir(pdir, named_by_user=png_dir is not None)
    figures = []
    hist = pdir / "histograms.png"
    histograms(df, hist, f"{head}; {', '.join(varied)} varied")
    figures.append(hist)
    if len(varied) >= 2 or (x is not None and y is not None):
        xa = x or next(n for n in varied if n != y)
        ya = y or next(n for n in varied if n != xa)
        for m in metrics:
            p = pdir / f"heatmap_{m}.png"
            heatmap(df, m, xa, ya, p, f"{spec['controller']} on {spec['scenario']}: mean {m} per cell\n"
                    f"({len(df)} transitions; other varied values averaged; n/a: no defined value)")
            figures.append(p)
    else:
        con.print("one varied value: no heat map (needs two)", markup=False)
    con.print("\nwrote " + ", ".join(str(f) for f in figures), markup=False, highlight=False, soft_wrap=True)
    return {"quantiles": qrows, "worst": worst, "status": kinds, "comfort": comfort, "figures": figures}
