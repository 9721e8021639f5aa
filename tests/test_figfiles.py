"""A report figure's PNG and SVG: laid out once, for the PNG, and the SVG drawn with that same layout."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from modeshift.fileio import save_figure  # noqa: E402
from modeshift.report.figfiles import save_png_svg  # noqa: E402


def _figure():
    fig, axs = plt.subplots(1, 2, figsize=(6, 3), layout="constrained")
    for ax in axs:
        ax.plot(np.arange(10.0), np.arange(10.0) ** 2, label="a long legend entry")
        ax.set_ylabel("a label long enough to move the axes (N m)")
        ax.legend()
    return fig, axs


def test_the_svg_takes_the_pngs_layout_and_both_files_are_written(tmp_path):
    fig, axs = _figure()
    png, svg = save_png_svg(fig, tmp_path / "figs", "two")
    assert png.read_bytes().startswith(b"\x89PNG") and b"<svg" in svg.read_bytes()[:400]
    assert fig.get_layout_engine() is None
    after = [ax.get_position().bounds for ax in axs]
    ref, ref_axs = _figure()
    save_figure(ref, tmp_path / "ref.png")  # a PNG alone, laid out by its engine
    assert after == [ax.get_position().bounds for ax in ref_axs]  # the SVG's save moved nothing
    unlaid, unlaid_axs = _figure()
    assert after != [ax.get_position().bounds for ax in unlaid_axs]  # and the layout did run
    for f in (fig, ref, unlaid):
        plt.close(f)
