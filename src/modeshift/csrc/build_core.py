"""The cffi build of ``modeshift._core``: the package's C sources, compiled when the package is installed.

``setup.py`` names this file in ``cffi_modules``; setuptools' ``build_ext`` (run by ``pip install`` and
``pip install -e .``) then compiles every ``*.c`` of the concept folders listed in :data:`CONCEPTS` into
one extension module.  The binding's declarations are the headers in ``include/`` themselves (their
struct definitions, integer ``#define`` constants and prototypes), so each struct is written once, and the
controller's layout ``control/ms_layout.h`` (its integer constants and its numeric constants), so that
:mod:`modeshift.control.layout` and the law modules read the one definition of the packed rows.

``simctl/`` compiles the controller's own C (``control/``, the files ``modeshift codegen`` ships) once per law
in double under ``control/ms_sim_config.h``: the simulation's strategies (``ms_sim.h``).  The laws are the files
``control/law_<name>.c`` (:func:`law_files`): for each the build writes, into the build folder (:data:`GENERATED`),
its unit (``sim_<name>.c``: the law under ``simctl/ms_sim_unit.h``, with the simulation's QP solver where the law
includes ``ms_qp.h``; a hand-written ``simctl/sim_<name>.c`` takes its place), the table of the laws
(``ms_sim_law_table.c``, ``simctl/ms_sim_laws.h``) and ``ms_sim_law_ids.h``: each law's number ``MS_LAW_<NAME>``
(its place in name order, from 1) and the offsets and constants its file declares (``#define NAME 3``,
``#define NAME ((ms_real)0.5)``), which the binding exposes like ``ms_layout.h``'s.  A new law is its file: nothing
here, in ``simctl/`` or in ``ms_layout.h`` names it.
The C is compiled with ``-ffp-contract=off`` and without ``-ffast-math``: every floating-point
operation happens in the order the source writes it.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

from cffi import FFI

HERE = Path(__file__).resolve().parent
CONCEPTS = ("physics", "plant", "metrics", "qp", "simctl", "cycle", "loop")
"""The folders of C sources compiled into ``modeshift._core``."""
HEADERS = ("ms_physics.h", "ms_plant.h", "ms_metrics.h", "ms_qp_sim.h", "ms_sim.h", "ms_loop.h", "ms_cycle.h")
"""The public headers in ``include/`` whose declarations the binding exposes."""
CFLAGS = ["-O2", "-g", "-std=c11", "-ffp-contract=off", "-fno-fast-math", "-D_DEFAULT_SOURCE"]

_DEFINE = re.compile(r"^#define\s+[A-Za-z_]\w*\s+-?\d+\s*(?:/\*.*\*/)?\s*$")
_LAYOUT_INT = re.compile(r"^#define\s+([A-Za-z_]\w*)\s+(-?\d+)\s*(?:/\*.*\*/)?\s*$")
_LAYOUT_REAL = re.compile(r"^#define\s+([A-Za-z_]\w*)\s+(?:\(\(ms_real\)[-+0-9.eE]+\)|[A-Z_][A-Z0-9_]*)"
                          r"\s*(?:/\*.*\*/)?\s*$")
LAYOUT = "ms_layout.h"
"""The controller's layout header in ``control/``: its constants are the binding's too."""
GENERATED = HERE.parents[2] / "build" / "core-gen"
"""The build folder of the generated C (the laws' units, their table and numbers): not part of the sources."""
_LAW_FILE = re.compile(r"^law_([a-z][a-z0-9_]*)\.c$")
_QP_INCLUDE = re.compile(r'^\s*#include\s+"ms_qp\.h"', re.M)


def law_files(control: Path | None = None) -> dict[str, Path]:
    """The laws of the build by name: every ``law_<name>.c`` of ``control/`` (name: lower case, digits, ``_``), sorted.

    Parameters
    ----------
    control : Path, optional
        The folder of the controller's C (default: this package's ``control/``).
    """
    folder = HERE / "control" if control is None else control
    out = {}
    for p in sorted(folder.glob("law_*.c")):
        m = _LAW_FILE.match(p.name)
        if m is None:
            raise ValueError(f"{p.name}: a law file is named law_<name>.c, <name> lower-case letters, digits and _")
        out[m.group(1)] = p
    return out


def law_constants(path: Path) -> list[tuple[str, str]]:
    """The offsets and numeric constants a law file declares: ``(name, definition)`` of its top-level ``#define``
    lines of an integer or of a number of the controller's type (the forms :func:`layout_declarations` reads)."""
    out = []
    for line in path.read_text().splitlines():
        stripped = line.strip()
        m = _LAYOUT_INT.match(stripped) or _LAYOUT_REAL.match(stripped)
        if m:
            out.append((m.group(1), stripped.split(None, 2)[2].split("/*")[0].strip()))
    return out


def _law_ids_header(laws: dict[str, Path]) -> str:
    reserved = set(re.findall(r"^#define\s+(\w+)", (HERE / "control" / LAYOUT).read_text(), re.M))
    seen: dict[str, str] = {}
    lines = ["/* ms_sim_law_ids.h - written by csrc/build_core.py: the laws' numbers and their files' offsets. */",
             "#ifndef MS_SIM_LAW_IDS_H", "#define MS_SIM_LAW_IDS_H"]
    for i, name in enumerate(laws, start=1):
        lines.append(f"#define MS_LAW_{name.upper()} {i}")
    for name, path in laws.items():
        lines.append(f"/* {path.name} */")
        for const, value in law_constants(path):
            if const in reserved or const in seen:
                where = LAYOUT if const in reserved else f"law_{seen[const]}.c"
                raise ValueError(f"{path.name}: {const} is declared in {where} too; a law's offsets need names of "
                                 "their own (a prefix of the law's)")
            seen[const] = name
            lines.append(f"#define {const} {value}")
    lines.append("#endif")
    return "\n".join(lines) + "\n"


def generate_laws(out: Path = GENERATED, control: Path | None = None) -> list[Path]:
    """Write the laws' units, their table and ``ms_sim_law_ids.h`` into ``out``; returns the C files to compile.

    A file is rewritten only where its text changed (a rebuild recompiles only what changed).

    Parameters
    ----------
    out : Path
        The build folder of the generated C.
    control : Path, optional
        The folder of the law files (default: this package's ``control/``).
    """
    laws = law_files(control)
    out.mkdir(parents=True, exist_ok=True)
    texts: dict[str, str] = {"ms_sim_law_ids.h": _law_ids_header(laws)}
    units = []
    for name, path in laws.items():
        own = HERE / "simctl" / f"sim_{name}.c"
        if own.exists():  # a hand-written unit, compiled with the concept folder's sources
            continue
        qp = "#define MS_SIM_QP 1\n" if _QP_INCLUDE.search(path.read_text()) else ""
        texts[f"sim_{name}.c"] = (f"/* sim_{name}.c - written by csrc/build_core.py: the simulation's controller with "
                                  f"the law {path.name} (ms_sim_unit.h). */\n#define MS_SIM_NAME {name}\n"
                                  f'#define MS_SIM_LAW_SOURCE "{path.name}"\n{qp}#include "ms_sim_unit.h"\n')
        units.append(f"sim_{name}.c")
    body = "".join(f"MS_SIM_DECLARE({n})\n" for n in laws)
    table = ",\n    ".join(f"MS_SIM_ENTRY({n})" for n in laws)
    texts["ms_sim_law_table.c"] = (
        "/* ms_sim_law_table.c - written by csrc/build_core.py: the table of the laws (ms_sim_laws.h), in the order of "
        "their numbers. */\n#include \"ms_sim_laws.h\"\n\n" + body
        + f"\nconst ms_sim_law_entry ms_sim_law_table[] = {{\n    {table}\n}};\n"
        + f"const int ms_sim_law_table_size = {len(laws)};\n")
    for fname, text in texts.items():
        p = out / fname
        if not p.exists() or p.read_text() != text:
            p.write_text(text)
    return [out / u for u in (*units, "ms_sim_law_table.c")]


def declarations(header: Path) -> str:
    """The text of ``header`` that cffi's declaration parser takes: without preprocessor lines, except integer
    ``#define`` constants (with or without a comment after the value)."""
    lines = []
    for line in header.read_text().splitlines():
        stripped = line.strip()
        if stripped.startswith("#") and not _DEFINE.match(stripped):
            continue
        lines.append(line)
    return "\n".join(lines)


def layout_declarations(header: Path) -> str:
    """The constants of the layout header as cffi declarations: ``#define NAME ...`` for an integer, ``static
    const double NAME;`` for a numeric constant of the controller's type."""
    lines = []
    for line in header.read_text().splitlines():
        m = _LAYOUT_INT.match(line.strip())
        if m:
            lines.append(f"#define {m.group(1)} ...")
            continue
        m = _LAYOUT_REAL.match(line.strip())
        if m and m.group(1) not in ("MS_LAYOUT_H",):
            lines.append(f"static const double {m.group(1)};")
    return "\n".join(lines)


def source_files() -> list[Path]:
    """Every C source and header the module is built from (the concept folders and ``include/``), sorted."""
    files = [p for c in (*CONCEPTS, "control") for p in (HERE / c).glob("*.[ch]")]
    files += list((HERE / "include").glob("*.h"))
    return sorted(files)


def sources_digest() -> str:
    """A SHA-256 digest of the contents of :func:`source_files` (and of this build's flags), compiled into
    the module as ``ms_sources_digest()`` so that a module built from other sources is noticed."""
    h = hashlib.sha256(" ".join(CFLAGS).encode())
    for p in source_files():
        h.update(f"{p.relative_to(HERE).as_posix()}\0".encode() + p.read_bytes() + b"\0")
    return h.hexdigest()


def make_builder(absolute: bool = False) -> FFI:
    """The cffi builder of ``modeshift._core``.

    Parameters
    ----------
    absolute : bool
        Name the sources by absolute paths (a build outside setuptools, which wants them relative to the
        project root).
    """
    root = HERE.parents[2]

    def name(p: Path) -> str:
        return str(p if absolute else p.relative_to(root))

    generated = generate_laws()
    ffi = FFI()
    ffi.cdef("\n".join(declarations(HERE / "include" / h) for h in HEADERS)
             + "\n" + layout_declarations(HERE / "control" / LAYOUT)
             + "\n" + layout_declarations(GENERATED / "ms_sim_law_ids.h")
             + "\nconst char *ms_sources_digest(void);")
    ffi.set_source(
        "modeshift._core",
        "\n".join(f'#include "{h}"' for h in HEADERS)
        + '\n#include "ms_sim_config.h"\n#include "ms_sim_law_ids.h"'
        + f'\nconst char *ms_sources_digest(void) {{ return "{sources_digest()}"; }}\n',
        sources=sorted(name(p) for c in CONCEPTS for p in (HERE / c).glob("*.c")) + [name(p) for p in generated],
        include_dirs=[name(HERE / "include")] + [name(HERE / c) for c in (*CONCEPTS, "control")] + [name(GENERATED)],
        extra_compile_args=CFLAGS,
        extra_link_args=CFLAGS,
        libraries=["m", "dl", "pthread"],  # dl: OSQP opened at run time (qp/ms_qp_sim.c)
    )
    return ffi


def build_in_place() -> Path:
    """Compile the module next to the package's sources (a checkout used through ``PYTHONPATH``); returns its path.

    The same build as the install's, without setuptools' project configuration: ``python
    src/modeshift/csrc/build_core.py`` from the project root.
    """
    import os
    import shutil

    built = Path(make_builder(absolute=True).compile(tmpdir=str(HERE.parents[2] / "build" / "core")))
    target = HERE.parent / built.name
    for old in HERE.parent.glob("_core.*"):  # another build's module (e.g. pip's) would shadow or be shadowed
        if old.suffix in (".so", ".pyd") and old.name != built.name:
            old.unlink()
    # a new file renamed over the old one: a process that has the old module loaded keeps its own copy
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    shutil.copy2(built, tmp)
    os.replace(tmp, target)
    return target


if __name__ == "__main__":
    print(build_in_place())
