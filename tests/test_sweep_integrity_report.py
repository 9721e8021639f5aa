"""``sweep-report`` labels a run's status and its comfort verdict apart and draws both jerk limits.

The comfort verdict against the German (10 m/s^3) and Chinese (17.64 m/s^3) limits, exactly at and around them;
a sweep of ``paper-mpc`` that locks up (run status ok) with jerks between the two limits, its report's lines,
counts and histograms (both limits drawn in view on the jerk panels, none on the others, the bins).
"""

from __future__ import annotations

import importlib.util
import tomllib
from pathlib import Path

from modeshift.report.sweep import JERK_LIMITS_M_S3, comfort_verdict, histogram_figure, sweep_report
from modeshift.sweep import parse_spec, read_rows, run_sweep

_spec = importlib.util.spec_from_file_location("_sweep_fixtures", Path(__file__).with_name("_sweep_fixtures.py"))
sf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sf)  # the sweep file, its reference runs and the one-line check the modules share
_quiet = sf.quiet_console


# --- 6. sweep-report: run status and comfort verdict are labelled apart, limits drawn ------------------------------




def test_comfort_verdicts_against_both_limits():
    assert JERK_LIMITS_M_S3 == {"Germany": 10.0, "China": 17.64}
    assert comfort_verdict(9.99) == "comfort: within 10 m/s^3 (Germany), within 17.64 m/s^3 (China)"
    assert comfort_verdict(10.0) == "comfort: over 10 m/s^3 (Germany), within 17.64 m/s^3 (China)"
    assert comfort_verdict(16.8) == "comfort: over 10 m/s^3 (Germany), within 17.64 m/s^3 (China)"
    assert comfort_verdict(17.64) == "comfort: over 10 m/s^3 (Germany), over 17.64 m/s^3 (China)"
    assert comfort_verdict(float("nan")) == "comfort: undefined"


def test_report_labels_run_status_and_comfort_apart_and_draws_both_limits(tmp_path):
    # paper-mpc at small r_w2 and large epsilon locks up (run status ok) with jerks between 10 and 17.64 m/s^3
    text = ('controller = "paper-mpc"\n[grid]\n"controller.r_w2" = [1, 4, 10]\n'
            '"supervisor.epsilon_rad_s" = { linspace = [5, 25, 3] }\n')
    out = tmp_path / "out"
    run_sweep(parse_spec(tomllib.loads(text), text=text), out)
    df = read_rows(out)
    jerk = df["max_abs_jerk_m_s3"]
    assert (df["status"] == "ok").all() and 10 <= jerk.max() < 17.64
    con = _quiet(tmp_path)
    rep = sweep_report(out, top=2, png_dir=tmp_path / "png", console=con)
    con.file.close()
    text_out = (tmp_path / "report.txt").read_text()
    worst = rep["worst"]["max_abs_jerk_m_s3"][0]
    assert worst["status"] == "ok" and worst["comfort"] == comfort_verdict(jerk.max())
    line = f"  row {worst['row']}: {worst['value']:.6g} m/s^3 (run status ok; comfort: over 10 m/s^3 (Germany), " \
           "within 17.64 m/s^3 (China))"
    assert line in text_out.splitlines(), text_out
    assert "(ok)" not in text_out
    assert rep["worst"]["clutch_friction_work_J"][0]["comfort"] is None
    n_ok = int((jerk < 10).sum())
    assert rep["comfort"]["max_abs_jerk_m_s3"] == {"n": len(df), "Germany": n_ok, "China": len(df)}
    assert f"{n_ok} of {len(df)} within 10 m/s^3 (Germany)" in text_out
    # the jerk histograms draw both limits, in view; the others none
    fig = histogram_figure(df, "t")
    for ax in fig.axes:
        xs = sorted(float(ln.get_xdata()[0]) for ln in ax.lines)
        if ax.get_title() in ("max_abs_jerk_m_s3", "max_abs_jerk_horizon_m_s3"):
            assert xs == [10.0, 17.64]
            assert ax.get_xlim()[1] > 17.64
        else:
            assert xs == []
    # a measured metric with few distinct values gets equal bins; sample instants one bar per value
    panels = {ax.get_title(): ax for ax in fig.axes}
    assert len(panels["accel_max_m_s2"].patches) == 40
    assert len(panels["slip_start_s"].patches) == df["slip_start_s"].nunique()
    import matplotlib.pyplot as plt

    plt.close(fig)
