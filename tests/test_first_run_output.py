"""What a first run prints: compile time kept apart from the entries' times, counts as integers, labels people read."""

from __future__ import annotations

import importlib
import json
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from modeshift.bench import load_suite, load_tuned, run_bench
from modeshift.cli import app
from modeshift.metrics import EXTENDED_KEYS, METRIC_KEYS
from modeshift.metrics.labels import COUNT_KEYS, METRIC_LABELS

HERE = Path(__file__).resolve().parent
DEFAULTS = HERE / "data" / "bench-tuned-defaults.toml"
runner = CliRunner()
simulate_module = importlib.import_module("modeshift.simulate")  # the package, not its function
COMPILE_S = 1.5


def test_the_first_entry_is_not_charged_with_compiling(monkeypatch):
    real = simulate_module.simulate_metrics
    calls = []

    def first_call_compiles(*args, **kwargs):
        if not calls:
            time.sleep(COMPILE_S)  # what the first call of a fresh installation spends compiling
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(simulate_module, "simulate_metrics", first_call_compiles)
    suite = load_suite("v1")
    entries = [e for e in load_tuned(path=DEFAULTS) if e.name in ("baseline", "paper-mpc")]
    res = run_bench(suite, entries, families=suite.select(["nominal"]))
    assert res.warm_up_s >= COMPILE_S
    assert [r.entry.name for r in res.runs] == ["baseline", "paper-mpc"]
    assert res.runs[0].wall_time_s < COMPILE_S / 2, res.runs[0].wall_time_s
    assert res.wall_time_s >= res.warm_up_s + sum(r.wall_time_s for r in res.runs) - 1e-6
    assert res.to_dict()["warm_up_s"] == res.warm_up_s


def test_run_prints_counts_as_integers_and_labels_beside_the_keys():
    js = runner.invoke(app, ["run", "--controller", "baseline", "--format", "json"])
    assert js.exit_code == 0, js.output
    doc = json.loads(js.stdout)
    assert doc["bound_violations"] > 0  # the baseline leaves the rated envelope: a count to print
    r = runner.invoke(app, ["run", "--controller", "baseline"], terminal_width=200)
    assert r.exit_code == 0, r.output
    lines = {line.split("│")[2].strip(): line for line in r.stdout.splitlines() if line.count("│") == 4}
    for k in (*METRIC_KEYS, *EXTENDED_KEYS):
        line = lines[k]
        label, _, value = (c.strip() for c in line.split("│")[1:4])
        assert label == METRIC_LABELS[k]
        if k in COUNT_KEYS and doc[k] is not None:
            assert value == str(int(doc[k])), (k, value)
    assert "VDV, unweighted (m/s^1.75)" in r.stdout and "VDV, ISO 2631 W_d (m/s^1.75)" in r.stdout


def test_every_metric_key_has_a_label_with_its_unit():
    for k in (*METRIC_KEYS, *EXTENDED_KEYS):
        assert k in METRIC_LABELS, k
        label = METRIC_LABELS[k]
        assert label != k and "_" not in label.replace("W_sl", "").replace("W_d", ""), label
        assert len(set(METRIC_LABELS.values())) == len(METRIC_LABELS)


@pytest.mark.parametrize(("key", "value", "text"), [
    ("actuators.limits", False, "off"),
    ("actuators.limits", True, "on"),
    ("actuators.engine_delay_samples", 1, "1 sample"),
    ("actuators.engine_delay_samples", 3, "3 samples"),
    ("vehicle.mass_kg", 2300.0, "2300 kg"),
    ("road.f_r", 0.015, "0.015"),
])
def test_the_reports_value_column_reads_as_words_and_units(key, value, text):
    from modeshift.report.html import value_text
    from modeshift.scenario import field_specs

    assert value_text(field_specs()[key], value) == text


def test_the_reports_parameter_table_shows_labels_and_no_placeholder_units(tmp_path):
    from modeshift.report.html import _provenance_html
    from modeshift.scenario import field_specs, load_scenario

    sc = load_scenario("realistic")
    html = _provenance_html(sc)
    for bad in ("True -", "False -", "held -", " 1 samples", "> -<", " - </td>"):
        assert bad not in html, bad
    specs = field_specs()
    shown = [k for k in sc.provenance if k in sc.to_flat()]
    assert shown
    for k in shown:
        assert specs[k].doc.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace(
            "'", "&#x27;").replace('"', "&quot;") in html, k
