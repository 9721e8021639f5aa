"""The literature's rival laws in C: ``sync-compensation``, ``mrc``, ``two-mpc``, ``smc``, ``lurch-free``.

Each is the C twin of its module in :mod:`modeshift.control` (the compiled ``*_step`` and ``*_commit``), a file
of the package (``modeshift/csrc/control/law_<name>.c``) over the shared pieces of
:mod:`modeshift.control.coordination` (``ms_coordination.h``: the clutch torque estimate and its actuator
model; design constants ``P_*`` at the start of the law's row, memory ``L_*``).  Column indices are read from
the law modules into the generated ``ms_config.h``, so that the C follows their layout.
"""

from __future__ import annotations

from typing import ClassVar

from ..control import coordination as K
from ..control import lurch_free as LF
from ..control import mrc as MR
from ..control import registry as R
from ..control import smc as SM
from ..control import sync_compensation as SY
from ..control import two_mpc as TM
from .claws import LawEmitter
from .csafe import c_real

__all__ = ["SyncEmitter", "MRCEmitter", "TwoMPCEmitter", "SMCEmitter", "LurchFreeEmitter", "LITERATURE_EMITTERS"]

_COMMON = ("P_JM", "P_JE", "P_BM", "P_BE", "P_LOAD", "P_TS", "P_CAP", "P_CE", "P_CPHI", "P_DEAD", "L_CALLED",
           "L_CLAG", "L_CAPCMD")


class _LiteratureEmitter(LawEmitter):
    module: ClassVar[object] = None
    names: ClassVar[tuple[str, ...]] = ()
    prefix: ClassVar[str] = ""
    headers = ("ms_coordination.h",)
    honours_limits = True

    def constants(self) -> dict[str, float]:
        """Named constants of the law's module the C reads."""
        return {}

    def defines(self) -> list[tuple[str, str]]:  # noqa: D102
        d = self._offsets(K, _COMMON) + self._offsets(self.module, self.names, self.prefix)
        return d + [(k, c_real(v, self.ctype)) for k, v in self.constants().items()]


class SyncEmitter(_LiteratureEmitter):
    """``sync-compensation`` (:mod:`modeshift.control.sync_compensation`)."""

    law_id = R.LAW_SYNC
    title = "sync-compensation: engine speed PI, slip-scheduled clutch, motor compensation"
    source = "law_sync_compensation.c"
    module = SY
    prefix = "SY"
    names = ("_KP", "_KI", "_KAW", "_CS", "_EB", "_LI", "_LV", "_LE")


class MRCEmitter(_LiteratureEmitter):
    """``mrc`` (:mod:`modeshift.control.mrc`)."""

    law_id = R.LAW_MRC
    title = "mrc: model matching of both speeds to the reference model (26)-(27)"
    source = "law_mrc.c"
    module = MR
    prefix = "MR"
    names = ("_AM", "_AE", "_GM", "_GE", "_DM", "_K1M", "_K2M", "_K1E", "_K2E", "_RATE", "_ZM", "_ZE", "_CNT", "_EM",
             "_EE", "_FFM", "_FFE", "_THAT", "_TM", "_TE")

    def constants(self) -> dict[str, float]:  # noqa: D102
        return {"MR_TOL": MR._TOL}


class TwoMPCEmitter(_LiteratureEmitter):
    """``two-mpc`` (:mod:`modeshift.control.two_mpc`)."""

    law_id = R.LAW_TWO_MPC
    title = "two-mpc: one single-input MPC per shaft, prescribed clutch ramp"
    source = "law_two_mpc.c"
    module = TM
    prefix = "TM"
    names = ("_KE", "_KM", "_RATE", "_CNT")


class SMCEmitter(_LiteratureEmitter):
    """``smc`` (:mod:`modeshift.control.smc`)."""

    law_id = R.LAW_SMC
    title = "smc: sliding-mode slip control with a boundary layer"
    source = "law_smc.c"
    module = SM
    prefix = "SM"
    names = ("_ETA", "_PHI", "_CS", "_KV", "_SIGN0")

    def constants(self) -> dict[str, float]:  # noqa: D102
        return {"CROSSING_MARGIN_RAD_S": K.CROSSING_MARGIN_RAD_S}


class LurchFreeEmitter(_LiteratureEmitter):
    """``lurch-free`` (:mod:`modeshift.control.lurch_free`)."""

    law_id = R.LAW_LURCH_FREE
    title = "lurch-free: planned slip to zero with zero slip rate"
    source = "law_lurch_free.c"
    module = LF
    prefix = "LF"
    names = ("_TSYNC", "_KEPS", "_CS", "_KV", "_PLANNED", "_T0", "_E0", "_ED0", "_T", "_EEND")

    def constants(self) -> dict[str, float]:  # noqa: D102
        return {"DELTA_RAD_S": LF.DELTA_RAD_S}


LITERATURE_EMITTERS: dict[int, type[LawEmitter]] = {
    R.LAW_SYNC: SyncEmitter, R.LAW_MRC: MRCEmitter, R.LAW_TWO_MPC: TwoMPCEmitter, R.LAW_SMC: SMCEmitter,
    R.LAW_LURCH_FREE: LurchFreeEmitter,
}
"""Emitters of the literature laws by the registry's law number."""
