"""C99 code of a whole controller for a control unit: supervisor, reference model, law, limiter, estimator.

:func:`generate_controller` builds the Python strategy of one scenario
(:func:`modeshift.control.make_strategy`) and writes its compiled per-sample code as C:
the supervisor of section 3 with its epsilon switch, the armed lock-up hand-over and
the EMS after lock-up, the reference model (27), the law (one emitter per law,
:mod:`.claws`), the output limiter and the disturbance observer, in the order of
:mod:`modeshift.control.pipeline`.  The constants are the strategy's packed rows
(``Strategy.params``, ``law.params``) written bit-exactly; the indices into them are
the Python layout's.  The generated interface (``ms_controller.h``)::

    ms_params p;  ms_controller c;  ms_input in;  ms_output out;
    ms_default_params(&p);            /* the scenario's tunable values */
    ms_init(&c, &p);                  /* once: 0, or the number of a bad parameter */
    ms_reset(&c);                     /* before a transition (ms_init resets too) */
    ms_step(&c, &in, &out);           /* once per sample T_s: measurement in, command out */

No heap, a fixed-size state struct, no libm (``math.h`` only for ``NAN``); the
constrained MPCs add OSQP's generated solver (:mod:`.cqp`, which needs ``sqrt``).
Scenario text reaches the files only through :func:`~.csafe.comment_text`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import physics
from ..control import layout as C
from ..control.registry import STRATEGY_SPECS
from ..errors import InputError
from ..fileio import make_dir, write_text
from ..scenario import Scenario, ScenarioBatch
from ..scenario.fields import SPECS
from ..signals import Mode
from .ccore import CORE_C
from .claws import LawEmitter
from .csafe import c_array, c_real, comment_text
from .emitters import emitter_for

__all__ = ["Tunable", "ControllerCode", "generate_controller", "tunables_for", "CFLAGS", "TYPES"]

TYPES = ("double", "float")
"""Floating-point types of the generated code."""

CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-ffp-contract=off"]
"""Flags the generated controller compiles cleanly under (OSQP's own sources get ``-std=c99 -O2 -w``)."""


@dataclass(frozen=True)
class Tunable:
    """A value of the generated controller that may change without regenerating it (an FMU parameter).

    Attributes
    ----------
    key : str
        Dotted scenario name (``supervisor.epsilon_rad_s``), or ``fmu.transition_by_speed``.
    c_name : str
        Member of ``ms_params``.
    unit : str
        SI unit (``-`` for none).
    doc : str
        Meaning.
    boolean : bool
        A switch (0/1) rather than a number.
    apply : str
        C statements that write it into the controller (``p->NAME`` is the value).
    styles : tuple of str
        The supervisor styles it acts in (``section3``, ``direct``) or ``baseline`` (the baseline law's own).
    value : float
        Its value in the scenario.
    lo, hi : float or None
        Allowed range (the scenario field's).
    """

    key: str
    c_name: str
    unit: str
    doc: str
    boolean: bool
    apply: str
    styles: tuple[str, ...]
    value: float = 0.0
    lo: float | None = None
    hi: float | None = None


_T = [
    ("supervisor.v_switch_kmh", "v_switch_kmh",
     "c->sp[SP_VSWITCH] = (ms_real)(p->v_switch_kmh / 3.6 * (1.0 - 1e-12));", ("section3", "direct")),
    ("supervisor.epsilon_rad_s", "epsilon_rad_s", "c->sp[SP_EPS] = p->epsilon_rad_s;", ("section3",)),
    ("supervisor.lock_tol_rad_s", "lock_tol_rad_s",
     "c->sp[SP_LOCKTOL] = p->lock_tol_rad_s;\n    c->sp[SP_DEADBAND] = p->lock_tol_rad_s;", ("section3", "direct")),
    ("supervisor.mode2_T_e0_Nm", "mode2_T_e0_Nm", "c->sp[SP_TE0] = p->mode2_T_e0_Nm;", ("section3",)),
    ("supervisor.mode2_engine_rate_Nm_s", "mode2_engine_rate_Nm_s", "c->sp[SP_TERATE] = p->mode2_engine_rate_Nm_s;",
     ("section3",)),
    ("supervisor.arm_lockup", "arm_lockup", "c->sp[SP_ARM] = p->arm_lockup ? 1 : 0;", ("section3",)),
    ("ems.handover_s", "ems_handover_s",
     "c->sp[SP_EMS_FADING] = p->ems_handover_s > 0 ? 1 : 0;\n"
     "    c->sp[SP_EMS_HANDOVER] = p->ems_handover_s > 0 ? p->ems_handover_s : 1;", ("section3",)),
    ("ems.engine_share", "ems_engine_share", "c->sp[SP_EMS_SHARE] = p->ems_engine_share;", ("section3",)),
    ("ems.engine_rate_Nm_s", "ems_engine_rate_Nm_s",
     "c->sp[SP_EMS_STEP] = p->ems_engine_rate_Nm_s * MS_SAMPLE_TIME_S;", ("section3",)),
    ("baseline.clutch_rate_Nm_s", "baseline_clutch_rate_Nm_s", "c->lp[BL_K_C] = p->baseline_clutch_rate_Nm_s;",
     ("baseline",)),
    ("baseline.engine_rate_Nm_s", "baseline_engine_rate_Nm_s", "c->lp[BL_K_E] = p->baseline_engine_rate_Nm_s;",
     ("baseline",)),
    ("baseline.T_e0_Nm", "baseline_T_e0_Nm", "c->lp[BL_T_E0] = p->baseline_T_e0_Nm;", ("baseline",)),
]

TRANSITION_BY_SPEED = Tunable(
    "fmu.transition_by_speed", "transition_by_speed", "-",
    "1: the switch speed starts the transition (as the Python controller); 0: only the transition request does",
    True, "c->by_speed = p->transition_by_speed ? 1 : 0;", ("section3", "direct"), 1.0)


def tunables_for(scenario: Scenario, style: str, baseline_law: bool) -> list[Tunable]:
    """The tunable values of a controller of ``scenario`` (module docstring of :class:`Tunable`).

    Parameters
    ----------
    scenario : Scenario
        Supplies the values.
    style : {"section3", "direct"}
        The supervisor's style.
    baseline_law : bool
        The law is the baseline's (its ramps are tunable).
    """
    out = []
    for key, c_name, apply, styles in _T:
        if style not in styles and not (baseline_law and "baseline" in styles):
            continue
        spec = SPECS[key]
        out.append(Tunable(key, c_name, spec.unit, spec.doc, spec.boolean, apply, styles,
                           float(scenario.get(key)), spec.lo, spec.hi))
    out.append(TRANSITION_BY_SPEED)
    return out


def _check_c(t: Tunable, number: int) -> str:
    if t.boolean:
        return ""
    v = f"p->{t.c_name}"
    conds = []
    spec = SPECS.get(t.key)
    if t.lo is not None:
        conds.append(f"{v} {'>' if spec is not None and spec.lo_open else '>='} {c_real(t.lo, 'double')}")
    if t.hi is not None:
        conds.append(f"{v} {'<' if spec is not None and spec.hi_open else '<='} {c_real(t.hi, 'double')}")
    if not conds:
        conds.append(f"{v} == {v}")
    test = " && ".join(conds)
    if spec is not None and spec.zero_off:
        test = f"{v} == 0 || ({test})"
    return f"    if (!({test})) return {number};  /* {comment_text(t.key)} */\n"


def _defines() -> str:
    names = [n for n in dir(C) if n.split("_")[0] in ("SP", "SS", "C", "W", "STYLE", "EST", "LIM")
             and isinstance(getattr(C, n), int)]
    lines = [f"#define {n} {int(getattr(C, n))}" for n in sorted(names, key=lambda n: (n.split('_')[0], getattr(C, n)))]
    lines += [f"#define MODE_{m.name} {int(m)}" for m in Mode]
    return "\n".join(lines)


@dataclass
class ControllerCode:
    """The generated controller of one scenario: files and what they contain.

    Attributes
    ----------
    controller : str
        Strategy name.
    scenario_name : str
        The scenario's name, as harmless comment text.
    ctype : str
        ``double`` or ``float``.
    header, source : str
        ``ms_controller.h`` and ``ms_controller.c``.
    emitter : LawEmitter
        The law's emitter (extra files: the QP solver).
    tunables : list of Tunable
        The ``ms_params`` members.
    limiter : bool
        The output limiter is part of the controller.
    estimator : bool
        The disturbance observer is part of the controller.
    sample_time_s : float
        The sample period the controller was designed for.
    warnings : list of str
        One line each (limits the law does not honour, the QP solver used).
    sizes : dict
        Lengths of the packed rows (``sp``, ``lp``, ``ss``, ``ls``, ``wk``).
    """

    controller: str
    scenario_name: str
    ctype: str
    header: str
    source: str
    emitter: LawEmitter
    tunables: list[Tunable]
    limiter: bool
    estimator: bool
    sample_time_s: float
    warnings: list[str] = field(default_factory=list)
    sizes: dict[str, int] = field(default_factory=dict)

    @property
    def sources(self) -> list[str]:
        """C files to compile, relative to the output folder."""
        return ["ms_controller.c", *self.emitter.extra_sources()]

    @property
    def include_dirs(self) -> list[str]:
        """Include folders, relative to the output folder."""
        qp = getattr(self.emitter, "qp", None)
        return ["."] + (qp.include_dirs() if qp is not None else [])

    @property
    def single_instance(self) -> bool:
        """True where the code holds a static solver workspace (one controller per program)."""
        return getattr(self.emitter, "qp", None) is not None

    @property
    def needs_libm(self) -> bool:
        """True where the code calls the C library's ``sqrt`` (OSQP)."""
        return getattr(self.emitter, "qp", None) is not None

    def write(self, out: Path) -> list[Path]:
        """Write every file into ``out`` (created); returns the files modeshift wrote.

        Parameters
        ----------
        out : Path
            Output folder.
        """
        out = make_dir(Path(out), named_by_user=True)
        write_text(out / "ms_controller.h", self.header)
        write_text(out / "ms_controller.c", self.source)
        written = [out / "ms_controller.h", out / "ms_controller.c"]
        written += self.emitter.write_extra(out)
        write_text(out / "Makefile", self.makefile())
        written.append(out / "Makefile")
        return written

    def makefile(self) -> str:
        """A POSIX Makefile building ``libms_controller.a`` from the sources."""
        ours = [s for s in self.sources if not s.startswith("osqp/")]
        theirs = [s for s in self.sources if s.startswith("osqp/")]
        inc = " ".join(f"-I{d}" for d in self.include_dirs)
        objs = " ".join(s[:-2] + ".o" for s in self.sources)
        rules = "".join(f"{s[:-2]}.o: {s}\n\t$(CC) $(CFLAGS) $(INC) -c {s} -o $@\n" for s in ours)
        rules += "".join(f"{s[:-2]}.o: {s}\n\t$(CC) $(THIRD_PARTY_CFLAGS) $(INC) -c {s} -o $@\n" for s in theirs)
        return (f"# Makefile - generated by modeshift: builds libms_controller.a ({comment_text(self.controller)})\n"
                f"CC ?= cc\nCFLAGS ?= {' '.join(CFLAGS)}\nTHIRD_PARTY_CFLAGS ?= -std=c99 -O2 -w\nINC = {inc}\n\n"
                f"libms_controller.a: {objs}\n\tar rcs $@ {objs}\n\n{rules}\n"
                f"clean:\n\trm -f libms_controller.a {objs}\n")


def _check_defaults(tun: list[Tunable], sp: np.ndarray, lp: np.ndarray, Ts: float) -> None:
    """The C's derivation of the packed entries from the tunable values must give the packed values exactly."""
    vals = {t.key: t.value for t in tun}
    checks: list[tuple[float, float]] = []
    if "supervisor.v_switch_kmh" in vals:
        checks.append((vals["supervisor.v_switch_kmh"] / 3.6 * (1.0 - 1e-12), sp[C.SP_VSWITCH]))
    if "ems.engine_rate_Nm_s" in vals:
        checks.append((vals["ems.engine_rate_Nm_s"] * Ts, sp[C.SP_EMS_STEP]))
    if "supervisor.lock_tol_rad_s" in vals:
        checks.append((vals["supervisor.lock_tol_rad_s"], sp[C.SP_DEADBAND]))
    for a, b in checks:
        if not (a == b):
            raise RuntimeError(f"generated parameter derivation drifted from the Python packing: {a!r} != {b!r}")


def generate_controller(scenario: Scenario, controller: str = "paper-mpc", ctype: str = "double",
                        limiter: bool = False) -> ControllerCode:
    """Generate C99 code of the whole controller ``controller`` for ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        The (tuned) scenario: design model, weights, horizons, thresholds, limits.
    controller : str
        A strategy with a C emitter (:func:`~.emitters.generated_strategies`: every built-in one).
    ctype : {"double", "float"}
        Floating-point type of the generated code.
    limiter : bool
        Add the output limiter to a strategy that has none (its commands then differ from
        the Python strategy's wherever a bound acts).

    Returns
    -------
    ControllerCode

    Raises
    ------
    ValueError
        Bad ``ctype`` or a controller without a C emitter (one line each).

    Examples
    --------
    >>> import modeshift
    >>> code = generate_controller(modeshift.load_scenario("paper-2014"), "paper-mpc")
    >>> "void ms_step(ms_controller *c, const ms_input *in, ms_output *out);" in code.header
    True
    """
    from ..control import make_strategy

    if ctype not in TYPES:
        raise ValueError(f"--type: got {ctype!r}; allowed: double, float")
    if controller not in STRATEGY_SPECS:
        raise ValueError(f"--controller: got {controller!r}; allowed: {', '.join(STRATEGY_SPECS)}")
    spec = STRATEGY_SPECS[controller]
    if scenario.engine.start_through_clutch:
        # the generated supervisor is section 3's: no cranking through the clutch (mode 5), no drive-cycle
        # energy manager; generating it anyway would silently skip the engine start
        raise InputError("engine.start_through_clutch: got true; allowed: false (the generated controller starts "
                         "the transition with the engine running on its own starter; the start through the clutch "
                         "and the drive-cycle supervisor run in modeshift only)", field="engine.start_through_clutch")
    batch = ScenarioBatch.from_scenarios([scenario])
    strat = make_strategy(controller, batch)
    try:
        emitter = emitter_for(strat, ctype)
    except ValueError:
        strat.close()
        raise
    warnings: list[str] = []
    limits_on = bool(scenario.actuators.limits)
    with_limiter = spec.limiter or limiter
    sname = comment_text(scenario.name)
    cname = comment_text(controller)
    if limits_on and not spec.limiter:
        if limiter:
            warnings.append(f"{cname} ignores the actuator limits of scenario {sname}: the generated controller adds "
                            "the output limiter (its commands differ from the Python controller's where a bound acts)")
        else:
            warnings.append(f"{cname} ignores the actuator limits of scenario {sname} (actuators.limits = true): the "
                            "generated controller, like the Python one, does not limit its commands; --limiter adds "
                            "the output limiter")
    if hasattr(emitter, "qp") and str(scenario.controller.qp_solver) != "osqp":
        warnings.append(f"controller.qp_solver = {comment_text(scenario.controller.qp_solver)}: the generated C "
                        "solves the QP with OSQP's generated code (the same QP); its commands match the Python "
                        "controller's under --set controller.qp_solver=osqp, and DAQP's to OSQP's tolerance")
    sp = np.asarray(strat.params[0], dtype=float)
    lp = emitter.lp
    Ts = float(scenario.sim.sample_time_s)
    style = "direct" if strat.law.direct else "section3"
    tun = tunables_for(scenario, style, controller == "baseline")
    _check_defaults(tun, sp, lp, Ts)
    T = ctype
    sizes = {"sp": C.N_SP, "lp": int(lp.size), "ss": C.N_SS, "ls": emitter.n_ls, "wk": C.N_WORK, "cmd": C.N_CMD}
    header = _header(scenario, controller, emitter, tun, T, Ts, sizes, with_limiter, spec.estimator)
    source = _source(sname, cname, emitter, tun, T, Ts, sp, lp, with_limiter, spec.estimator, style)
    strat.close()
    return ControllerCode(controller, sname, ctype, header, source, emitter, tun, with_limiter, spec.estimator, Ts,
                          warnings, sizes)


def _header(scenario: Scenario, controller: str, emitter: LawEmitter, tun: list[Tunable], T: str, Ts: float,
            sizes: dict[str, int], with_limiter: bool, estimator: bool) -> str:
    sname = comment_text(scenario.name)
    notes = "".join(f" * {comment_text(n, 200)}\n" for n in emitter.header_notes())
    params = "".join(
        f"    {'int' if t.boolean else 'ms_real'} {t.c_name};"
        f"{' ' * max(1, 34 - len(t.c_name))}/* {comment_text(t.unit)}: {comment_text(t.doc, 160)} */\n"
        for t in tun)
    lp_member = ("    ms_real lp[MS_N_LP];              /* the law's constants (tunable entries set by ms_init) */\n"
                 if emitter.tunable_lp else "")
    from .. import __version__

    return f"""/* ms_controller.h - generated by modeshift {comment_text(__version__)}; do not edit.
 * Controller: {comment_text(controller)} ({comment_text(emitter.title)}), scenario: {sname}.
 * Supervisor (section 3), reference model (27), law, {'output limiter, ' if with_limiter else ''}\
{'disturbance observer, ' if estimator else ''}in the order of modeshift.control.pipeline.
 * Sample period T_s = {c_real(Ts, 'double')} s (call ms_step once per sample).  Floating-point type: {T}.
 * Units: rad/s, N m, s.  u = [T_m, T_c, T_e]; T_c acts +T_c on the motor side (eq. (5)),
 * negative while the engine is slower; the clutch realises its magnitude as capacity.
{notes} */
#ifndef MS_CONTROLLER_H
#define MS_CONTROLLER_H

typedef {T} ms_real;

#define MS_SAMPLE_TIME_S {c_real(Ts, T)}
#define MS_N_SP {sizes['sp']}
#define MS_N_LP {sizes['lp']}
#define MS_N_SS {sizes['ss']}
#define MS_N_LS {sizes['ls']}
#define MS_N_WORK {sizes['wk']}
#define MS_N_CMD {sizes['cmd']}

/* tunable values (ms_default_params: the scenario's); the MPC weights, horizons and T_s are built in */
typedef struct {{
{params}}} ms_params;

/* what the control unit reads at the start of a sample */
typedef struct {{
    ms_real omega_m_rad_s;   /* motor speed (clutch secondary), rad/s */
    ms_real omega_e_rad_s;   /* engine speed (clutch primary), rad/s */
    ms_real T_dem_Nm;        /* driver's demand at the gearbox input, N m */
    int transition_request;  /* != 0: the host's energy manager asks for the EV -> hybrid transition */
}} ms_input;

/* the command held over the sample */
typedef struct {{
    ms_real T_m_Nm;          /* motor torque, N m */
    ms_real T_c_Nm;          /* clutch torque on the motor side (eq. (5) sign), N m */
    ms_real T_e_Nm;          /* engine + ISG torque, N m */
    int engine_on;           /* 1: run the engine */
    int mode;                /* supervisor mode 1-4 (EV, speed-up, slip, locked) */
    ms_real omega_ref_rad_s; /* set-point of the reference model (27), rad/s (NaN: none) */
    int lock_armed;          /* 1: clutch lock command armed: from a synchronisation inside the sample on, */
    ms_real T_m_lock_Nm;     /*    apply these (the clutch clamps, T_m + T_e = T_dem); NaN when not armed */
    ms_real T_c_lock_Nm;
    ms_real T_e_lock_Nm;
}} ms_output;

/* the controller: constants and memory, fixed size, no heap */
typedef struct {{
    ms_real sp[MS_N_SP];              /* supervisor, limiter, estimator constants (modeshift.control.layout) */
{lp_member}    ms_real ss[MS_N_SS];              /* supervisor, limiter, estimator memory */
    ms_real ls[MS_N_LS];              /* the law's memory */
    ms_real wk[MS_N_WORK];            /* scratch of one sample */
    ms_real cmd[MS_N_CMD];            /* the last command (modeshift.control.layout C_*) */
    long k;                           /* samples since the reset: t = k T_s */
    int by_speed;                     /* the switch speed starts the transition */
{emitter.struct_fields()}}} ms_controller;

/* the scenario's tunable values */
void ms_default_params(ms_params *p);

/* constants from p, then ms_reset; returns 0, or the 1-based number of the first parameter out of range */
int ms_init(ms_controller *c, const ms_params *p);

/* back to mode 1 with no memory (a new transition) */
void ms_reset(ms_controller *c);

/* one sample: measurement in, command out (t = k T_s since the reset) */
void ms_step(ms_controller *c, const ms_input *in, ms_output *out);

/* sizeof(ms_controller), for hosts that allocate it through a foreign-function interface */
unsigned long ms_sizeof_controller(void);

#endif
"""


def _source(sname: str, cname: str, emitter: LawEmitter, tun: list[Tunable], T: str, Ts: float, sp: np.ndarray,
            lp: np.ndarray, with_limiter: bool, estimator: bool, style: str) -> str:
    lp_ptr = "c->lp" if emitter.tunable_lp else "MS_LP0"
    defaults = "".join(
        f"    p->{t.c_name} = {int(t.value) if t.boolean else c_real(t.value, T)};\n" for t in tun)
    applies = "".join(f"    {t.apply}\n" for t in tun)
    checks = "".join(_check_c(t, i + 1) for i, t in enumerate(tun))
    if style == "section3" and any(t.key == "supervisor.epsilon_rad_s" for t in tun):
        n = len(tun) + 1
        checks += (f"    if (!(p->lock_tol_rad_s < p->epsilon_rad_s)) return {n};  "
                   "/* supervisor.lock_tol_rad_s < supervisor.epsilon_rad_s */\n")
    lp_copy = ("    for (i = 0; i < MS_N_LP; ++i) c->lp[i] = MS_LP0[i];\n" if emitter.tunable_lp else "")
    qp_include = '#include "ms_qp.h"\n' if getattr(emitter, "qp", None) is not None else ""
    return f"""/* ms_controller.c - generated by modeshift; do not edit.
 * Controller: {cname}, scenario: {sname}.  The C twin of the compiled Python controller
 * (modeshift.control), constants written bit-exactly: in double its commands agree with it to rounding. */
#include <math.h> /* NAN only */
#include "ms_controller.h"
{qp_include}
#define MS_NAN ((ms_real)NAN)
#define MS_EST_KIND {C.EST_KALMAN if estimator else C.EST_NONE}
#define MS_LIM_KIND {C.LIM_BOUNDS if with_limiter else C.LIM_NONE}

/* packed-row layout: modeshift.control.layout */
{_defines()}

/* full-load curve of the engine: modeshift.physics */
#define FULL_LOAD_N {physics.FULL_LOAD_RPM.size}
#define RPM_PER_RAD_S {c_real(physics.RPM_PER_RAD_S, T)}
{c_array("FULL_LOAD_RPM", physics.FULL_LOAD_RPM, T)}
{c_array("FULL_LOAD_SHAPE", physics.FULL_LOAD_SHAPE, T)}

/* the strategy's constants (Strategy.params) and the law's (law.params) of this scenario */
{c_array("MS_SP0", sp, T)}
{c_array("MS_LP0", lp, T)}

/* the law (defined below) */
static void law_step(ms_controller *c, const ms_real *sp, const ms_real *lp, ms_real wm, ms_real we, ms_real t,
                     ms_real tau, ms_real Td, int mode, int est_on);
static void law_reset(ms_controller *c, const ms_real *lp);
static void law_commit(ms_controller *c, const ms_real *lp);
static int law_design_means(ms_controller *c, const ms_real *lp);
{CORE_C}
/* ---- the law: {comment_text(emitter.title)} ---- */
{emitter.c_code()}
/* ---- interface ------------------------------------------------------------------------------ */
void ms_default_params(ms_params *p)
{{
{defaults}}}

int ms_init(ms_controller *c, const ms_params *p)
{{
    int i;
{checks}    for (i = 0; i < MS_N_SP; ++i) c->sp[i] = MS_SP0[i];
{lp_copy}{applies}    ms_reset(c);
    return 0;
}}

void ms_reset(ms_controller *c)
{{
    c->k = 0;
    strategy_reset(c, c->sp, {lp_ptr});
}}

void ms_step(ms_controller *c, const ms_input *in, ms_output *out)
{{
    const ms_real *cmd = c->cmd;
    ms_real t = (ms_real)c->k * MS_SAMPLE_TIME_S;
    strategy_step(c, c->sp, {lp_ptr}, t, in->omega_m_rad_s, in->omega_e_rad_s, in->T_dem_Nm,
                  in->transition_request != 0);
    c->k += 1;
    out->T_m_Nm = cmd[C_TM];
    out->T_c_Nm = cmd[C_TC];
    out->T_e_Nm = cmd[C_TE];
    out->engine_on = cmd[C_ENG] != 0;
    out->mode = (int)cmd[C_MODE];
    out->omega_ref_rad_s = cmd[C_WREF];
    out->lock_armed = !ms_isnan(cmd[C_LKC]);
    out->T_m_lock_Nm = cmd[C_LKM];
    out->T_c_lock_Nm = cmd[C_LKC];
    out->T_e_lock_Nm = cmd[C_LKE];
}}

unsigned long ms_sizeof_controller(void)
{{
    return (unsigned long)sizeof(ms_controller);
}}
"""

