"""What every figure of :mod:`pipeline.figures` shares: resolution, colours, a fixed grid
of axes in inches, the figure title, the "nothing to draw" message.

No layout engine: the axes sit on a fixed grid in inches, since a layout pass
draws every text once more.

Examples
--------
>>> from matplotlib.figure import Figure
>>> grid(Figure(figsize=(4, 3), dpi=DPI), 2, 3).shape
(2, 3)
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

__all__ = ["DPI", "BRANCH_COLOR", "VERDICT_COLOR", "Z95", "frame_times", "grid", "suptitle", "message", "finite"]

#: colour of each branch
BRANCH_COLOR = {"+": "tab:blue", "-": "tab:orange"}


#: marker colour of each verdict class (pipeline.verdict.VERDICT_CLASSES); undecided waves are bars
VERDICT_COLOR = {"yes": "green", "no": "red", "marginal": "#e69500", "undecided": "0.4"}


#: half-width of a 95 % interval in standard errors
Z95 = 1.96


#: resolution of the figures (dots per inch): sizes in inches below are chosen for it
DPI = 100


def frame_times(rec) -> np.ndarray:
    """The recording's frame times (s): its timestamps, else the nominal interval from 0."""
    times = getattr(rec.metadata, "frame_times_s", None)
    if times is not None and len(times) == len(rec):
        return np.asarray(times, float)
    fi = rec.metadata.frame_interval_s or 1.0
    return np.arange(len(rec)) * fi


def grid(fig: Figure, nrow: int, ncol: int, *, left: float = 0.7, right: float = 0.2, bottom: float = 0.55,
          top: float = 0.6, wgap: float = 0.55, hgap: float = 0.65, **kw):
    """An ``nrow`` x ``ncol`` array of axes with margins and gaps in inches (a fixed
    layout: no layout engine pass, which costs as much as drawing the figure)."""
    width, height = fig.get_size_inches()
    aw = max((width - left - right - (ncol - 1) * wgap) / ncol, 0.1)
    ah = max((height - top - bottom - (nrow - 1) * hgap) / nrow, 0.1)
    gs = dict(left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height,
              wspace=wgap / aw, hspace=hgap / ah)
    return fig.subplots(nrow, ncol, squeeze=False, gridspec_kw=gs, **kw)


# Axes titles are given ``y=1.0``: a title at a fixed position, instead of one placed
# above the tick labels of a top axis we never draw, spares matplotlib measuring every
# tick label of the axes once more (with many panels, a large part of the drawing time).


def suptitle(fig: Figure, text: str, fontsize: float = 10) -> None:
    """A figure title 0.08 inch below the top edge, never wider than the figure: a title
    too long for a narrow figure (one slip panel) is broken into two lines at 85 % size,
    and made smaller still if a line does not fit (the figures leave room for two lines)."""
    import textwrap

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    y = 1 - 0.08 / fig.get_size_inches()[1]
    title = fig.suptitle(text, fontsize=fontsize, y=y, va="top")
    room = 0.97 * fig.get_size_inches()[0] * fig.dpi
    renderer = FigureCanvasAgg(fig).get_renderer()
    wide = title.get_window_extent(renderer).width
    if wide <= room:
        return
    lines = textwrap.wrap(text, max(10, math.ceil(len(text) / 2)))
    title.set_text("\n".join([lines[0], " ".join(lines[1:])]))
    title.set_fontsize(0.85 * fontsize)
    title.set_linespacing(1.05)
    title.set_y(1 - 0.04 / fig.get_size_inches()[1])     # two lines: closer to the edge, clear of the panels
    wide = title.get_window_extent(renderer).width
    if wide > room:
        title.set_fontsize(0.9 * fontsize * room / wide)


def message(fig: Figure, text: str) -> Figure:
    """The figure with ``text`` in its middle instead of axes (nothing to draw)."""
    ax = fig.add_subplot(111)
    ax.axis("off")
    ax.text(0.5, 0.5, text, ha="center", va="center", fontsize=12, wrap=True, transform=ax.transAxes)
    return fig


def finite(v) -> bool:
    """A finite real number (a bool or a string is not)."""
    return isinstance(v, (float, int, np.floating)) and math.isfinite(float(v))
