"""What generated C may contain of user text and numbers: a whitelist, never an escape list.

A scenario's name, a controller's name, a field's documentation or any other string that reaches generated C
(a comment, an identifier) or an FMU's XML passes through one of these functions first.  They keep the text
readable -- "mode 1 -> 2", "the MPC's own clutch", "|slip|" stay as written -- and change only what could
act, so that no input, whatever the loader let through, can close a comment (``*/``), open a nested one, start
a preprocessor line (``#include``), continue a line (``\\``), form a trigraph (``??/``) or put code after a
comment:

* :func:`comment_text` keeps printable ASCII but ``#`` and ``\\`` (each becomes ``_``), breaks ``*/`` and
  ``/*`` apart (``* /``, ``/ *``) and ``??`` (``?_?``), turns line breaks and tabs into spaces and any other
  character into ``_``; at most ``limit`` characters (none: the whole text);
* :func:`xml_text` keeps every character XML 1.0 allows (the text is then escaped by
  :func:`xml.sax.saxutils.quoteattr` where it is written) and replaces the others by ``_``;
* :func:`c_identifier` keeps ``[A-Za-z0-9_]`` (others become ``_``), never starts with a
  digit and is at most 48 characters;
* :func:`c_real` writes a finite float as a C literal that reads back bit-identically in
  double (``repr``'s shortest round trip) and refuses NaN and infinities.
"""

from __future__ import annotations

import math
import re

__all__ = ["comment_text", "xml_text", "c_identifier", "c_real", "c_array", "c_init"]

_COMMENT_DROP = re.compile(r"[^ -~]|[#\\]")
_IDENT_KEEP = re.compile(r"[^A-Za-z0-9_]")
_XML_DROP = re.compile("[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def comment_text(text: object, limit: int | None = 80) -> str:
    """``text`` made harmless inside a C block comment, its words kept (module docstring).

    Parameters
    ----------
    text : object
        Any value; its ``str`` is filtered.
    limit : int or None
        Longest result, characters (None: no limit).

    Examples
    --------
    >>> comment_text('demo */ int x; /* ')
    'demo * / int x; / * '
    >>> comment_text("vehicle speed that starts the transition (mode 1 -> 2), the MPC's own |slip|")
    "vehicle speed that starts the transition (mode 1 -> 2), the MPC's own |slip|"
    """
    s = re.sub(r"[\r\n\t]", " ", str(text))
    s = _COMMENT_DROP.sub("_", s)
    while "*/" in s or "/*" in s or "??" in s:
        s = s.replace("*/", "* /").replace("/*", "/ *").replace("??", "?_?")
    if limit is not None and len(s) > limit:
        s = s[:limit]
        if s.endswith("*") or s.endswith("/") or s.endswith("?"):
            s = s[:-1] + "_"  # the comment's own "*/" follows
    return s


def xml_text(text: object) -> str:
    """``text`` with only the characters XML 1.0 allows (others become ``_``), for an escaped attribute.

    Parameters
    ----------
    text : object
        Any value; its ``str`` is filtered.

    Examples
    --------
    >>> from xml.sax.saxutils import quoteattr
    >>> print(quoteattr(xml_text("mode 1 -> 2 & the MPC's <clutch>")))
    "mode 1 -&gt; 2 &amp; the MPC's &lt;clutch&gt;"
    """
    return _XML_DROP.sub("_", str(text))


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
