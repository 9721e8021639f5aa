"""The sweep's speed: the progress bar and the summary give one rate, rows per second of wall time."""

from __future__ import annotations

import io
import re

from rich.console import Console

from modeshift.cli.sweep import SweepClock, format_rate, sweep_progress


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _bar_rate(bar, task) -> str:
    con = Console(width=200, file=io.StringIO(), record=True, color_system=None)
    con.print(bar.make_tasks_table([bar.tasks[task]]))
    m = re.search(r"(--|[\d,]+)/s", con.export_text())
    assert m, con.export_text()
    return m.group(0)


def test_bar_and_summary_give_the_same_rate_when_the_first_chunk_compiles():
    clock = FakeClock()
    sc = SweepClock(clock)
    bar = sweep_progress(Console(file=io.StringIO()), "transitions", sc)
    task = bar.add_task("sweep", total=3000)
    sc.start(0)
    bar.update(task, completed=0)
    clock.t = 100.0  # the first chunk: compiling, starting workers
    bar.update(task, completed=1000)
    clock.t = 101.0  # later chunks are fast
    bar.update(task, completed=2000)
    clock.t = 102.0
    bar.update(task, completed=3000)
    summary_seconds = 102.0  # what run_sweep measures from its start to its end
    expected = format_rate(3000, summary_seconds)
    assert expected == f"{3000 / 102:,.0f}/s" == "29/s"  # 3000 transitions in 102 s of wall time
    assert _bar_rate(bar, task) == expected


def test_a_resumed_sweep_counts_only_the_rows_it_ran():
    clock = FakeClock()
    sc = SweepClock(clock)
    bar = sweep_progress(Console(file=io.StringIO()), "transitions", sc)
    task = bar.add_task("sweep", total=10000)
    sc.start(8000)  # 8000 finished before the resume
    bar.update(task, completed=8000)
    clock.t = 4.0
    bar.update(task, completed=10000)
    assert _bar_rate(bar, task) == format_rate(2000, 4.0) == "500/s"


def test_format_rate_without_rows_or_time():
    assert format_rate(0, 5.0) == format_rate(10, 0.0) == "--/s"
