"""What generated C may contain of user text and numbers: a whitelist, never an escape list.

A scenario's name, a controller's name or any other string that reaches generated C
(a comment, an identifier, an XML attribute of an FMU) passes through one of these
functions first.  They *keep* only what is known to be harmless and replace everything
else, so no input -- whatever the loader let through -- can close a comment (``*/``),
start a preprocessor line (``#include``), continue a line (``\\``), form a trigraph
(``??/``) or put code after a comment:

* :func:`comment_text` keeps letters, digits, space and ``- _ . , : ( ) = +``, at most
  80 characters, and replaces any other character by ``?``-free ``_``;
* :func:`c_identifier` keeps ``[A-Za-z0-9_]`` (others become ``_``), never starts with a
  digit and is at most 48 characters;
* :func:`c_real` writes a finite float as a C literal that reads back bit-identically in
  double (``repr``'s shortest round trip) and refuses NaN and infinities.
"""

from __future__ import annotations

import math
import re

__all__ = ["comment_text", "c_identifier", "c_real", "c_array", "c_init"]

_COMMENT_KEEP = re.compile(r"[^A-Za-z0-9 \-_.,:()=+]")
_IDENT_KEEP = re.compile(r"[^A-Za-z0-9_]")


def comment_text(text: object, limit: int = 80) -> str:
    """``text`` reduced to characters that are harmless inside a C block comment (module docstring).

    Parameters
    ----------
    text : object
        Any value; its ``str`` is filtered.
    limit : int
        Longest result, characters.

    Examples
    --------
    >>> comment_text('demo */ int x; /* ')
    'demo __ int x_ __ '
    """
    s = _COMMENT_KEEP.sub("_", str(text))
    return s[:limit]


def c_identifier(text: object, limit: int = 48) -> str:
    """``text`` as a C identifier: ``[A-Za-z_][A-Za-z0-9_]*``, at most ``limit`` characters.

    Parameters
    ----------
    text : object
        Any value; its ``str`` is filtered.
    limit : int
        Longest result, characters.

    Examples
    --------
    >>> c_identifier("constrained-mpc")
    'constrained_mpc'
    >>> c_identifier("9lives")
    '_9lives'
    """
    s = _IDENT_KEEP.sub("_", str(text))
    if not s or s[0].isdigit():
        s = "_" + s
    return s[:limit]


def c_real(x: float, ctype: str) -> str:
    """A finite float as a C literal of ``ctype`` (``double``: bit-identical round trip).

    Parameters
    ----------
    x : float
        The value.
    ctype : {"double", "float"}
        The literal's type (``float`` appends ``f``).

    Raises
    ------
    ValueError
        For NaN or an infinity (generated constants are finite).
    """
    v = float(x)
    if not math.isfinite(v):
        raise ValueError(f"generated constant: got {v!r}; allowed: a finite number")
    s = repr(v)
    if "e" not in s and "." not in s:
        s += ".0"
    return s + ("f" if ctype == "float" else "")


def c_array(name: str, values: object, ctype: str, per_line: int = 4) -> str:
    """``static const ctype name[n] = {...};`` of a flat sequence of finite floats.

    Parameters
    ----------
    name : str
        The array's name (filtered by :func:`c_identifier`).
    values : sequence of float
        The entries.
    ctype : {"double", "float"}
        Element type.
    per_line : int
        Entries per line.
    """
    vals = [c_real(v, ctype) for v in values]  # type: ignore[attr-defined]
    if not vals:
        vals = [c_real(0.0, ctype)]
    lines = [", ".join(vals[i: i + per_line]) for i in range(0, len(vals), per_line)]
    body = ",\n    ".join(lines)
    return f"static const {ctype} {c_identifier(name)}[{len(vals)}] = {{\n    {body}\n}};"


def c_init(values: object, ctype: str, per_line: int = 4) -> str:
    """A brace initializer ``{ a, b, ... }`` of finite floats as the body of a ``#define`` (continued lines).

    The entries are written as :func:`c_array` writes them (an empty sequence as one ``0``).

    Parameters
    ----------
    values : sequence of float
        The entries.
    ctype : {"double", "float"}
        Element type of the literals.
    per_line : int
        Entries per line.

    Examples
    --------
    >>> c_init([1.0, 0.5], "float")
    '{ \\\\\\n    1.0f, 0.5f \\\\\\n}'
    """
    vals = [c_real(v, ctype) for v in values]  # type: ignore[attr-defined]
    if not vals:
        vals = [c_real(0.0, ctype)]
    lines = [", ".join(vals[i: i + per_line]) for i in range(0, len(vals), per_line)]
    return "{ \\\n    " + ", \\\n    ".join(lines) + " \\\n}"
