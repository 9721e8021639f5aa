"""``modeshift sweep`` and ``modeshift sweep-report`` (registered in :mod:`modeshift.cli`).

Only typer is imported at module level, so ``modeshift --help`` stays fast.

``modeshift sweep`` checks every option, the sweep file and the scheduler
(connected within ``--connect-timeout``, answering within ``--answer-timeout``)
before it touches ``--out``; then :func:`modeshift.sweep.run_sweep` locks the
folder, writes or verifies the manifest and runs the chunks.  Refusals are one
line on stderr with exit code 2; notices (a chunk that failed verification and
runs again, files the manifest does not list, a lock taken over from a run that
died) are lines starting with ``notice:``.  ``sweep-report`` prints its
``warning:`` lines for the chunks and files it leaves out.  The defaults of
``--max-rows``, ``--connect-timeout`` and ``--answer-timeout`` are
:data:`~modeshift.sweep.DEFAULT_MAX_ROWS`,
:data:`~modeshift.sweep.DEFAULT_CONNECT_TIMEOUT_S` and
:data:`~modeshift.sweep.DEFAULT_ANSWER_TIMEOUT_S`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

__all__ = ["sweep_command", "sweep_report_command", "SweepClock", "format_rate", "sweep_progress"]


def format_rate(rows: int, seconds: float) -> str:
    """The sweep's speed as the bar and the summary print it: rows run per second of wall time.

    Parameters
    ----------
    rows : int
        Rows (transitions or cycle runs) run by this call, not those finished before a resume.
    seconds : float
        Wall time since the sweep started running (compiling, starting workers and writing included).

    Examples
    --------
    >>> format_rate(12000, 2.0), format_rate(0, 0.0)
    ('6,000/s', '--/s')
    """
    if seconds <= 0 or rows <= 0:
        return "--/s"
    return f"{rows / seconds:,.0f}/s"


class SweepClock:
    """When the sweep started running and how many rows were done before it (a resume), for :func:`format_rate`.

    Parameters
    ----------
    get_time : callable, optional
        The clock (default :func:`time.perf_counter`, the one :func:`modeshift.sweep.run_sweep` times with).
    """

    def __init__(self, get_time: Any = None) -> None:
        import time

        self.get_time = get_time or time.perf_counter
        self.t0: float | None = None
        self.done_before = 0

    def start(self, done_before: int) -> None:
        """Start the clock.

        Parameters
        ----------
        done_before : int
            Rows already finished (resume).
        """
        self.t0 = self.get_time()
        self.done_before = done_before

    def rate(self, completed: float) -> str:
        """The rate at ``completed`` rows finished in all.

        Parameters
        ----------
        completed : float
            Rows finished, those before the resume included.
        """
        if self.t0 is None:
            return "--/s"
        return format_rate(int(completed) - self.done_before, self.get_time() - self.t0)


def sweep_progress(console: Any, rows: str, clock: SweepClock, *, disable: bool = False) -> Any:
    """The sweep's progress bar; its rate is :meth:`SweepClock.rate`, the summary's measure.

    rich's own speed column averages over the last 30 s only, so it disagrees with the summary
    (compiling and starting workers left out); this one is rows per second of wall time since
    the sweep started, as the summary line gives it.

    Parameters
    ----------
    console : rich.console.Console
        Where the bar is drawn.
    rows : str
        What a row is ("transitions", "udds cycle runs").
    clock : SweepClock
        The sweep's clock.
    disable : bool
        No bar.
    """
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    class LiteralColumn(ProgressColumn):  # a file name such as a[/bold].csv or {x}.csv, shown as written
        def __init__(self, text: str):
            super().__init__()
            self.text = text

        def render(self, task: Any) -> Text:
            return Text(self.text)

    class RateColumn(ProgressColumn):
        def render(self, task: Any) -> Text:
            return Text(clock.rate(task.completed))

    return Progress(LiteralColumn("sweep"), BarColumn(), MofNCompleteColumn(), LiteralColumn(rows),
                    RateColumn(), TimeElapsedColumn(), LiteralColumn("eta"), TimeRemainingColumn(), console=console,
                    disable=disable, transient=False, get_time=clock.get_time)


def sweep_command(
    spec: Annotated[Path, typer.Argument(help="Sweep file (TOML).")],
    out: Annotated[str, typer.Option("--out", "-o", help="Output directory (Parquet chunks + manifest); locked "
                                     "while the sweep runs.")] = "sweep-out",
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Dask scheduler address tcp://host:port or tls://host:port (default: run in this "
        "process).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Finish the sweep in --out: verify every finished chunk, "
                                         "compute the missing and failing ones.")] = False,
    chunk: Annotated[int | None, typer.Option("--chunk", help="Transitions per chunk (default 5000; at most "
                                              "100000, and at most 10000 chunks).")] = None,
    workers: Annotated[int, typer.Option(
        "--workers", help="Without --scheduler: 1 runs in this process; N > 1 starts a Dask LocalCluster of N "
        "worker processes on this machine. Allowed: 1 to the number of cores (2 on a one-core machine).")] = 1,
    max_rows: Annotated[int, typer.Option(
        "--max-rows", help="Most transitions the sweep may have (up to 1000000000).")] = 5_000_000,
    connect_timeout: Annotated[float, typer.Option(
        "--connect-timeout", help="Seconds to connect to --scheduler.")] = 10.0,
    answer_timeout: Annotated[float, typer.Option(
        "--answer-timeout", help="Seconds for --scheduler to answer once connected.")] = 10.0,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bar.")] = False,
) -> None:
    """Run a sweep of batched transitions into a Parquet dataset (one row per transition).

    Parameters
    ----------
    spec : Path
        Sweep file.
    out : str
        Output directory (not empty: ``.`` is the current directory).
    scheduler : str, optional
        Dask scheduler address; None: in this process.
    resume : bool
        Finish the sweep in ``out``.
    chunk : int, optional
        Transitions per chunk.
    workers : int
        Without ``scheduler``: 1 runs in this process, N > 1 on a local Dask cluster of N processes.
    max_rows : int
        Most transitions the sweep may have.
    connect_timeout : float
        Seconds to connect to the scheduler.
    answer_timeout : float
        Seconds for the scheduler to answer once connected.
    no_progress : bool
        No progress bar.
    """
    import os

    from rich.console import Console

    from ..errors import InputError
    from ..sweep.runner import (
        check_chunk,
        check_out,
        check_timeout,
        connect_scheduler,
        parse_scheduler_address,
        run_sweep,
    )
    from ..sweep.spec import check_max_rows, load_spec

    err = Console(stderr=True, soft_wrap=True, markup=False)
    max_workers = max(2, os.cpu_count() or 1)
    if workers < 1 or workers > max_workers:
        raise InputError(f"--workers: got {workers}; allowed: an integer from 1 to {max_workers} (the cores of this "
                         "machine)")
    if workers > 1 and scheduler is not None:
        raise InputError("--workers: allowed only without --scheduler (the cluster sets its own workers)")
    connect_timeout = check_timeout(connect_timeout, "--connect-timeout")
    answer_timeout = check_timeout(answer_timeout, "--answer-timeout")
    if scheduler is not None:
        parse_scheduler_address(scheduler)
    out_dir = check_out(out)
    sp = load_spec(spec, max_rows=check_max_rows(max_rows))
    if chunk is not None:
        check_chunk(chunk, sp.size)

    def notice(line: str) -> None:
        err.print(f"notice: {line}", markup=False, highlight=False)

    rows = "transitions" if sp.cycle is None else f"{sp.cycle} cycle runs"
    clock = SweepClock()
    bar = sweep_progress(err, rows, clock, disable=no_progress)
    task = bar.add_task("sweep", total=sp.size)

    started = []

    def progress(done: int, total: int) -> None:
        if not started:  # the first call comes once --out is locked and checked: a refusal stays one line
            started.append(True)
            clock.start(done)
            err.print(f"sweep: {sp.size} {rows} of {sp.controller} on {sp.scenario}, varied "
                      f"{', '.join(sp.varied)}; running {where}" + (f"; {done} done before" if done else ""),
                      markup=False, highlight=False)
        bar.update(task, completed=done, total=total)

    where = "in this process" if scheduler is None else f"on {scheduler}"
    cluster = client = None
    if scheduler is not None:  # connected and checked before anything is written to --out
        client = connect_scheduler(scheduler, connect_timeout_s=connect_timeout, answer_timeout_s=answer_timeout,
                                   notice=notice)
    elif workers > 1:
        from distributed import Client, LocalCluster

        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               host="127.0.0.1")
        client = Client(cluster, set_as_default=False)
        where = f"on a local Dask cluster of {workers} worker processes"
    try:
        with bar:
            summary = run_sweep(sp, out_dir, scheduler=client, resume=resume, chunk=chunk, progress=progress,
                                notice=notice)
    except KeyboardInterrupt:
        err.print(f"interrupted; finished chunks are saved in {out_dir}; finish with: modeshift sweep {spec} "
                  f"--out {out_dir} --resume", markup=False, highlight=False)
        raise typer.Exit(130) from None
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    counts = ", ".join(f"{k} {v}" for k, v in sorted(summary.status_counts.items()))
    again = f"; {len(summary.rejected)} failed verification and ran again" if summary.rejected else ""
    err.print(f"ran {summary.ran_rows} {rows} in {summary.ran_chunks} chunks in {summary.seconds:.2f} s "
              f"({format_rate(summary.ran_rows, summary.seconds)} of wall time){again}; {summary.done_chunks}/"
              f"{summary.n_chunks} chunks in {out_dir} (run status: {counts})", markup=False, highlight=False)
    if summary.lost:
        first = next(iter(summary.lost.items()))
        err.print(f"error: {len(summary.lost)} chunks did not finish (chunk {first[0]}: {first[1]}); "
                  f"rerun with --resume", markup=False, highlight=False)
        raise typer.Exit(1)


def sweep_report_command(
    out: Annotated[Path, typer.Argument(help="Directory written by modeshift sweep.")],
    metric: Annotated[list[str] | None, typer.Option(
        "--metric", "-m", help="Metric to rank worst cases and draw a heat map of (repeatable; default: "
        "max_abs_jerk_m_s3, clutch_friction_work_J, transition_duration_s).")] = None,
    top: Annotated[int, typer.Option("--top", help="Worst cases listed per metric.")] = 3,
    x: Annotated[str | None, typer.Option("--x", help="Heat maps' x axis (a varied name).")] = None,
    y: Annotated[str | None, typer.Option("--y", help="Heat maps' y axis (a varied name).")] = None,
    png: Annotated[Path | None, typer.Option(
        "--png-dir", help="PNG directory (default OUT/_report, which Parquet readers of OUT skip).")] = None,
) -> None:
    """Quantiles, worst cases with the command that reproduces each, heat maps and histograms (PNG).

    Parameters
    ----------
    out : Path
        Sweep directory.
    metric : list of str, optional
        Metrics to rank and draw.
    top : int
        Worst cases per metric.
    x, y : str, optional
        Varied names of the heat maps' axes.
    png : Path, optional
        PNG directory.
    """
    from rich.console import Console

    from ..report.sweep import sweep_report

    err = Console(stderr=True, soft_wrap=True, markup=False)

    def notice(line: str) -> None:
        err.print(f"warning: {line}", markup=False, highlight=False)

    import json

    from ..errors import InputError
    from ..sweep.store import MANIFEST, MAX_MANIFEST_BYTES

    if png is not None:
        from ..fileio import check_output_dir

        check_output_dir(png, "--png-dir")
    mf = Path(out) / MANIFEST
    try:  # a manifest too large for read_manifest is left to the report's own checks
        small = mf.is_file() and mf.stat().st_size <= MAX_MANIFEST_BYTES
        spec = json.loads(mf.read_text(encoding="utf-8")).get("spec", {}) if small else {}
    except (OSError, ValueError, AttributeError):
        spec = {}  # the report's own checks say what is wrong with it
    if isinstance(spec, dict) and "cycle" in spec:
        raise InputError(f"{out}: a drive-cycle sweep (cycle = {spec['cycle']!r}); allowed: the sweeps of single "
                         "transitions (read a cycle sweep's rows with modeshift.sweep.read_rows)")
    sweep_report(out, metrics=metric or None, top=top, x=x, y=y, png_dir=png, notice=notice)
