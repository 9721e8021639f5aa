"""``modeshift codegen`` and ``modeshift fmu`` (registered in :mod:`modeshift.cli.app`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from .common import (
    CONTROLLER_OPT,
    SCENARIO_OPT,
    SET_OPT,
    UsageError,
    check_controller,
    console,
    err_console,
    scenario_from_options,
)

__all__ = ["codegen_command", "fmu_command", "CODEGEN_HELP", "FMU_HELP"]

CODEGEN_HELP = ("Write C99 code of the whole controller (supervisor, reference model, law, limiter, observer) for a "
                "control unit: ms_controller.h/.c (init, reset, step), a Makefile, and for the constrained MPCs "
                "OSQP's generated QP solver. See docs/deploy.md.")
FMU_HELP = ("Build an FMI 2.0 co-simulation FMU of the whole controller for this platform (needs a C compiler). "
            "Inputs: measured speeds, demand, transition request; outputs: the three torque commands, mode, clutch "
            "lock command; parameters: the tunable thresholds, ramps and EMS values. See docs/deploy.md.")

_TYPE_OPT = typer.Option("double", "--type", help="Floating-point type of the generated code: double or float.")
_LIMITER_OPT = typer.Option(
    False, "--limiter", help="Add the output limiter to a strategy that has none (paper-mpc, baseline): its "
    "commands then respect the actuator bounds and differ from the Python strategy's where a bound acts.")


def _prepare(controller: str, ctype: str, out: Path, scenario: str, set_: list[str]) -> Any:
    """Check the options of ``codegen`` and ``fmu``, then read the scenario.

    Parameters
    ----------
    controller : str
        Strategy with a C generator.
    ctype : str
        ``double`` or ``float``.
    out : Path
        Output folder (checked, not created).
    scenario : str
        Shipped scenario name or TOML path.
    set_ : list of str
        ``section.key=value`` overrides.

    Returns
    -------
    Scenario
    """
    from ..export.emitters import generated_strategies
    from ..fileio import check_output_dir

    if ctype not in ("double", "float"):
        raise UsageError(f"--type: got {ctype!r}; allowed: double, float")
    check_controller(controller)
    if controller not in generated_strategies():
        raise UsageError(f"--controller: {controller!r} has no C generator; allowed: "
                         f"{', '.join(generated_strategies())}")
    check_output_dir(out, "--out")
    return scenario_from_options(scenario, set_)


def _warn(lines: list[str]) -> None:
    for w in lines:
        err_console.print(f"warning: {w}", markup=False, highlight=False, soft_wrap=True)


def codegen_command(
    controller: str = CONTROLLER_OPT,
    scenario: str = SCENARIO_OPT,
    set_: list[str] = SET_OPT,
    ctype: str = _TYPE_OPT,
    limiter: bool = _LIMITER_OPT,
    out: Path = typer.Option(Path("modeshift-c"), "--out", "-o", help="Output folder (created)."),
) -> None:
    """Write C99 code of the whole controller (supervisor, reference model, law, limiter, observer) for a control unit.

    Files: ms_controller.h / .c (init, reset, step), a Makefile, and for the constrained MPCs ms_qp.c with
    OSQP's generated solver in osqp/.  See docs/deploy.md.

    Parameters
    ----------
    controller : str
        Strategy with a C generator.
    scenario : str
        Shipped scenario name or TOML path.
    set_ : list of str
        ``section.key=value`` overrides.
    ctype : str
        ``double`` or ``float``.
    limiter : bool
        Add the output limiter to a strategy that has none.
    out : Path
        Output folder.
    """
    from ..export.codegen import generate_controller

    sc = _prepare(controller, ctype, out, scenario, set_)
    code = generate_controller(sc, controller, ctype, limiter)
    _warn(code.warnings)
    written = code.write(out)
    extra = " and OSQP's solver in " + str(out / "osqp") if code.needs_libm else ""
    console.print(f"wrote {len(written)} files to {out}{extra}: {', '.join(p.name for p in written)}",
                  markup=False, highlight=False)


def fmu_command(
    controller: str = CONTROLLER_OPT,
    scenario: str = SCENARIO_OPT,
    set_: list[str] = SET_OPT,
    ctype: str = _TYPE_OPT,
    limiter: bool = _LIMITER_OPT,
    out: Path = typer.Option(Path("modeshift-fmu"), "--out", "-o", help="Output folder (created)."),
) -> None:
    """Build an FMI 2.0 co-simulation FMU of the whole controller for this platform (needs a C compiler).

    Inputs: the measured speeds, the demand and the transition request; outputs: the three torque commands,
    the mode, the clutch lock command (and the armed lock-up torques); parameters: the tunable thresholds,
    ramps and EMS values.  See docs/deploy.md.

    Parameters
    ----------
    controller : str
        Strategy with a C generator.
    scenario : str
        Shipped scenario name or TOML path.
    set_ : list of str
        ``section.key=value`` overrides.
    ctype : str
        ``double`` or ``float``.
    limiter : bool
        Add the output limiter to a strategy that has none.
    out : Path
        Output folder.
    """
    from ..export.cbuild import find_compiler
    from ..export.fmu import BuildError, build_fmu

    sc = _prepare(controller, ctype, out, scenario, set_)
    if find_compiler() is None:
        raise UsageError("fmu: no C compiler found (set CC, or install cc/gcc); the FMU's binary is built here")
    try:
        b = build_fmu(sc, controller, out, ctype, limiter)
    except BuildError as exc:
        raise UsageError(f"fmu: {exc.summary} (the C compiler is $CC, or cc/gcc)") from None
    _warn(b.code.warnings)
    console.print(f"wrote {b.path} (FMI 2.0 co-simulation, model identifier {b.model_identifier})", markup=False,
                  highlight=False)
