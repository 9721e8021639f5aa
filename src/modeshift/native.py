"""The compiled core (``modeshift._core``, built at install from ``src/modeshift/csrc``) as Python sees it.

* :data:`ffi`, :data:`lib`: the core's cffi module: its types and ``from_buffer``, its functions and integer
  constants, called from Python (cffi releases the interpreter's lock during a call);
* :func:`struct_dtype`: a C struct of the core as a numpy structured dtype (field names, C types, offsets
  and size from the compiled module's ``ffi``), so that each struct is defined once, in its header;

Everything that runs is this C, called through cffi; nothing is compiled at run time.

In a checkout (not in an installed copy) the module must have been built from the C sources beside it: the
build compiles a digest of them into the module, and importing a module built from other sources raises
:class:`StaleCoreError`
(rebuild with ``pip install -e .`` or ``python src/modeshift/csrc/build_core.py``).
"""

from __future__ import annotations

import importlib.util
import threading
from pathlib import Path
from typing import Any

import numpy as np

from . import _core

__all__ = ["struct_dtype", "ffi", "lib", "StaleCoreError", "check_sources", "run_split"]

ffi = _core.ffi
"""The core's cffi ``FFI`` (types, ``from_buffer``)."""
lib = _core.lib
"""The core's functions and integer constants, callable from Python."""



class StaleCoreError(ImportError):
    """The compiled core was built from other C sources than those of this checkout."""


def check_sources(built_digest: str, build_script: Path) -> None:
    """Raise :class:`StaleCoreError` unless ``built_digest`` is the digest of the C sources beside ``build_script``.

    Parameters
    ----------
    built_digest : str
        The digest compiled into the module (``lib.ms_sources_digest()``).
    build_script : Path
        The checkout's ``csrc/build_core.py``; where it is absent (no sources to compare) nothing is checked.
    """
    if not build_script.is_file():
        return
    spec = importlib.util.spec_from_file_location("_modeshift_build_core", build_script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    if mod.sources_digest() != built_digest:
        raise StaleCoreError(f"modeshift._core ({_core.__file__}) was built from other C sources than "
                             f"{build_script.parent}; rebuild it: pip install -e . (or python {build_script})")


_HERE = Path(__file__).resolve().parent
if (_HERE.parents[1] / "pyproject.toml").is_file():  # a checkout (src layout, editable or on PYTHONPATH)
    check_sources(ffi.string(lib.ms_sources_digest()).decode("ascii"), _HERE / "csrc" / "build_core.py")

_C_TYPES = {"double": np.float64, "int32_t": np.int32, "int64_t": np.int64, "uint8_t": np.uint8}


def struct_dtype(cname: str) -> np.dtype:
    """The numpy structured dtype of the C struct ``cname`` (same field names, types, offsets and size).

    Nested structs become nested dtypes, arrays sub-array fields.

    Parameters
    ----------
    cname : str
        A struct type of the compiled module, e.g. ``"ms_plant_state"``.

    Returns
    -------
    numpy.dtype

    Examples
    --------
    >>> struct_dtype("ms_plant_state")["omega_m_rad_s"]
    dtype('float64')
    """
    names, formats, offsets = [], [], []
    for name, field in ffi.typeof(cname).fields:
        names.append(name)
        offsets.append(field.offset)
        formats.append(_field_format(field.type))
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": ffi.sizeof(cname)},
                    align=True)


def _field_format(t):  # type: ignore[no-untyped-def]
    if t.kind == "array":
        return (_field_format(t.item), (t.length,))
    if t.kind == "struct":
        return struct_dtype(t.cname)
    return _C_TYPES[t.cname]


SPLIT_CHUNKS_PER_THREAD = 16
"""The ranges :func:`run_split` cuts a batch into, per thread (at most; a range has one scenario at least)."""


def run_split(fn: Any, b: Any, B: int, threads: int) -> None:
    """``fn(b, j0, j1)`` over the scenarios ``0 <= j < B``, on ``threads`` threads at once (the first is the
    caller's): a C loop of the core over a batch (cffi releases the interpreter's lock during each call, and the
    loops' ranges share nothing they write).  The batch is cut into contiguous ranges
    (:data:`SPLIT_CHUNKS_PER_THREAD` per thread), each thread taking the next range left when it is done with its
    own, so that a thread slowed down by the machine's other work leaves its ranges to the others; every scenario
    is run whole by one thread, so the results do not depend on the split.

    Parameters
    ----------
    fn : cffi function
        The loop, ``fn(batch, j0, j1)`` (``lib.ms_loop_run``, ``lib.ms_cycle_run``).
    b : cffi pointer
        Its batch struct.
    B : int
        Scenarios in the batch.
    threads : int
        Threads (at least 1, at most ``B`` are used).
    """
    B = int(B)
    threads = max(1, min(int(threads), B))
    if threads == 1:
        fn(b, 0, B)
        return
    n = min(B, threads * SPLIT_CHUNKS_PER_THREAD)
    cuts = iter([(B * i // n, B * (i + 1) // n) for i in range(n)])
    lock = threading.Lock()

    def work() -> None:
        while True:
            with lock:
                r = next(cuts, None)
            if r is None:
                return
            fn(b, r[0], r[1])

    workers = [threading.Thread(target=work, daemon=True) for _ in range(1, threads)]
    for w in workers:
        w.start()
    work()  # the caller's thread takes ranges too
    for w in workers:
        w.join()
