"""Finishing a matplotlib figure of the quality and batch plots: a caption at its foot, then show or save.

The caption says what to look at (7 pt, grey, wrapped to the figure's width). matplotlib is
imported lazily by the callers; this module takes a figure and imports nothing of it.
"""

from __future__ import annotations

import textwrap

__all__ = ["finish_figure"]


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
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
