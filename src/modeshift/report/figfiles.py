"""A report figure written as PNG and SVG, laid out once.

A figure with a layout engine (``layout="constrained"``) is laid out for each file it is saved to: matplotlib
draws it once without rendering to place its axes, then once for the file.  The PNG is saved that way; the
SVG then takes the PNG's layout as it is (the layout engine removed) and is drawn once.  The axes' places are
fractions of the figure, so the two files show the same layout.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

from ..fileio import make_dir, save_figure

__all__ = ["save_png_svg"]


def save_png_svg(fig: Any, outdir: Path, stem: str) -> tuple[Path, Path]:
    """Write ``outdir/stem.png`` and ``outdir/stem.svg`` of ``fig`` (:func:`~modeshift.fileio.save_figure`).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure; it keeps the PNG's layout afterwards, without its layout engine.
    outdir : Path
        The folder (made if missing).
    stem : str
        The files' name without the suffix.

    Returns
    -------
    tuple of Path
        The PNG and the SVG.
    """
    make_dir(outdir)
    png, svg = outdir / f"{stem}.png", outdir / f"{stem}.svg"
    save_figure(fig, png)
    with matplotlib.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)  # None under these settings: no engine, so the SVG is one drawing
    save_figure(fig, svg)
    return png, svg
