"""Every command's help reads as typed: flags without a value type, arguments by name, what ships listed."""

from __future__ import annotations

import re

import pytest
import typer
from typer.testing import CliRunner

from modeshift.cli import app
from modeshift.control import STRATEGIES
from modeshift.scenario import list_scenarios

runner = CliRunner()
COMMANDS = sorted(typer.main.get_command(app).commands)


def _help(*args: str) -> str:
    r = runner.invoke(app, [*args, "--help"], terminal_width=200)
    assert r.exit_code == 0, r.output
    return r.output


def test_every_command_is_listed():
    assert {"run", "sweep", "sweep-report", "bench", "cycle", "calibrate", "gains"} <= set(COMMANDS)


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_help_shows_no_value_type_for_flags_and_no_braces(command):
    text = _help(*([command] if command else []))
    assert "<bool>" not in text
    usage = next(line for line in text.splitlines() if "Usage:" in line)
    assert "{" not in usage and "}" not in usage, usage
    assert "{strategies}" not in text and "{scenarios}" not in text


def test_root_help_shows_version_as_a_flag():
    text = _help()
    assert re.search(r"--version\s+Print the package version", text), text


def test_sweep_usage_names_the_file_and_the_workers_range():
    text = " ".join(_help("sweep").replace("│", " ").split())
    assert "sweep [OPTIONS] SPEC" in text
    assert "at least 2" not in text
    assert "Allowed: 1 to the number of cores" in text


@pytest.mark.parametrize("command", ["run", "gains", "compare", "params", "codegen", "fmu"])
def test_scenario_help_lists_every_shipped_scenario(command):
    text = " ".join(_help(command).replace("│", " ").split())
    m = re.search(r"Shipped scenario name \(([^)]*)\)", text)
    assert m, text
    assert [s.strip() for s in m.group(1).split(",")] == list_scenarios()


def test_run_help_lists_every_strategy():
    text = " ".join(_help("run").replace("│", " ").split())
    for name in STRATEGIES:
        assert name in text, name
