"""Finishing a matplotlib figure of the quality and batch plots: a caption at its foot, then show or save.

The caption says what to look at (7 pt, grey, wrapped to the figure's width). matplotlib is
imported lazily by the callers; this module takes a figure and imports nothing of it.
"""

from __future__ import annotations

import os
import textwrap

from drake_grasp.errors import GraspInputError, check_output_path

__all__ = ["check_figure_path", "finish_figure"]

# What Matplotlib's Agg, PDF, SVG and PS backends write (a suffix decides the format).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".eps", ".ps")


def check_figure_path(path, what: str = "path"):
    """``path`` (``~`` expanded) if a figure can be written there, else a GraspInputError naming ``what``:
    a suffix Matplotlib cannot write (:data:`FIGURE_SUFFIXES`; none is a PNG), a directory, a missing
    folder. A file object (``io.BytesIO``, ...) is Matplotlib's to write: returned as it is."""
    if not isinstance(path, (str, bytes, os.PathLike)):
        return path
    path = check_output_path(path, what)
    if path.suffix and path.suffix.lower() not in FIGURE_SUFFIXES:
        raise GraspInputError(f"{what} {str(path)!r}: a figure file ends in one of {', '.join(FIGURE_SUFFIXES)}")
    return path


def finish_figure(fig, caption: str, path=None, *, bottom: float):
    """Writes ``caption`` at the foot of ``fig`` and lays the axes out above it.

    Args:
        fig: a matplotlib Figure.
        caption: the text (wrapped at about 17 characters per inch of figure width).
        path: None: return the figure; else write a PNG (120 dpi) there, close the figure and
            return ``path``.
        bottom: the fraction of the figure height kept free for the caption.
    """
    import matplotlib.pyplot as plt

    fig.text(0.01, 0.01, textwrap.fill(caption, int(fig.get_figwidth() * 17)), fontsize=7, ha="left",
             va="bottom", color="0.25")
    fig.tight_layout(rect=(0, bottom, 1, 1))
    if path is None:
        return fig
    try:
        fig.savefig(check_figure_path(path), dpi=120)
    finally:  # written or refused, the figure is not left open
        plt.close(fig)
    return path
