"""Tables that fit the terminal: columns split over several tables, never a cut number or name.

rich shrinks a table that is wider than the console by wrapping or cutting its cells (``5…``), or
by leaving narrow columns empty.  :func:`fitted_tables` instead keeps every cell whole: each
column is exactly as wide as its longest cell (or the longest word of its header), and where the
columns do not fit the width they are spread over several tables, each repeating the first (key)
column.  Headers wrap at spaces; a text cell longer than the window wraps (folds), a number never does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Col", "fitted_tables", "print_fitted"]

_EDGE = 1
"""Characters of a table's left edge."""
_PER_COLUMN = 3
"""Characters a column needs besides its content: one space each side and the border after it."""


@dataclass(frozen=True)
class Col:
    """A column of :func:`fitted_tables`.

    Attributes
    ----------
    header : str
        Column heading (wrapped at spaces where the cells are narrower).
    numeric : bool
        Right-justified; its cells are never wrapped.
    """

    header: str
    numeric: bool = True


def _need(col: Col, cells: Sequence[str]) -> int:
    cell_w = max((len(c) for c in cells), default=0)
    word_w = max((len(w) for w in col.header.split()), default=0)
    return max(cell_w, word_w, 1)


def fitted_tables(title: str, cols: Sequence[Col], rows: Sequence[Sequence[str]], width: int,
                  key_max: int | None = None) -> list[Any]:
    """Tables of ``rows`` that fit ``width`` characters with every cell whole.

    Parameters
    ----------
    title : str
        Title of the first table (later ones add "continued"); printed literally.
    cols : sequence of Col
        The columns; the first is the key, repeated in every table.
    rows : sequence of sequence of str
        The cells, printed literally (no rich markup).
    width : int
        Console width in characters.
    key_max : int, optional
        Widest the key column may be (default: half of ``width``); a longer key wraps
        (folds), it is never cut.

    Returns
    -------
    list of rich.table.Table
    """
    from rich.table import Table
    from rich.text import Text

    needs = [_need(c, [r[j] for r in rows]) for j, c in enumerate(cols)]
    key_w = min(needs[0], key_max if key_max is not None else max(8, width // 2))
    room = max(8, width - _EDGE - key_w - 2 * _PER_COLUMN)  # the most one column beside the key can have
    needs = [n if j == 0 or cols[j].numeric else min(n, room) for j, n in enumerate(needs)]  # long text wraps
    groups: list[list[int]] = [[]]
    used = _EDGE + key_w + _PER_COLUMN
    for j in range(1, len(cols)):
        w = needs[j] + _PER_COLUMN
        if groups[-1] and used + w > width:
            groups.append([])
            used = _EDGE + key_w + _PER_COLUMN
        groups[-1].append(j)
        used += w
    full = [max(n, len(c.header)) for n, c in zip(needs, cols, strict=True)]
    width_of: dict[int, int] = {}
    for idx in groups:  # room left in a table goes to headers that would otherwise wrap
        spare = width - (_EDGE + key_w + _PER_COLUMN) - sum(needs[j] + _PER_COLUMN for j in idx)
        for j in idx:
            extra = max(0, min(spare, full[j] - needs[j]))
            width_of[j] = needs[j] + extra
            spare -= extra
    tables = []
    for g, idx in enumerate(groups):
        t = Table(title=Text(title if g == 0 else f"{title} (continued)"), title_justify="left")
        t.add_column(Text(cols[0].header), justify="left", overflow="fold", width=key_w)
        for j in idx:
            c = cols[j]
            t.add_column(Text(c.header), justify="right" if c.numeric else "left", overflow="fold",
                         width=width_of[j])
        for r in rows:
            t.add_row(*(Text(r[j]) for j in [0, *idx]))
        tables.append(t)
    return tables


def print_fitted(console: Any, title: str, cols: Sequence[Col], rows: Sequence[Sequence[str]],
                 legend: str | None = None) -> None:
    """Print :func:`fitted_tables` at the console's width, then an optional legend (literally).

    Parameters
    ----------
    console : rich.console.Console
        Where to print.
    title : str
        Title of the first table.
    cols : sequence of Col
        The columns; the first is the key.
    rows : sequence of sequence of str
        The cells.
    legend : str, optional
        A line explaining abbreviated headers.
    """
    for t in fitted_tables(title, cols, rows, console.width):
        console.print(t)
    if legend:
        console.print(legend, markup=False, highlight=False)


def _gains_table(title: str, res: Any, specs: Any) -> Any:
    """The table of a tuning's free gains: range, scale, the scenario's and the tuned value, unit, bound reached.

    Parameters
    ----------
    title : str
        The table's title (printed literally).
    res : TuningResult or RobustResult
        The tuning: its ``free`` fields, ``scales``, ``x_start``, ``x_tuned`` and ``at_bound``, in one order.
    specs : mapping of str to FieldSpec
        The scenario's field specs (:func:`modeshift.scenario.field_specs`), for the units.

    Returns
    -------
    rich.table.Table
    """
    from rich.table import Table
    from rich.text import Text

    t = Table(title=Text(title), title_justify="left")
    for c in ("value", "range", "scale", "scenario's", "tuned", "unit", "at bound"):
        t.add_column(c, justify="left" if c in ("value", "scale", "unit", "at bound") else "right")
    for f, sc, x0, x, b in zip(res.free, res.scales, res.x_start, res.x_tuned, res.at_bound, strict=True):
        t.add_row(Text(f.key), f"{f.lo:g}:{f.hi:g}", sc, f"{x0:.6g}", f"{x:.6g}", Text(specs[f.key].unit),
                  b or "-")
    return t
