"""Figures of an analysis result (matplotlib, Agg; no pyplot state is left open).

:data:`FIGURES` is the one registry of the figures: name -> draw function,
title, caption and drawing cost, in report order. The report
(:mod:`pipeline.report`) takes titles and captions from it, the job its names
and costs. Each figure has its module, whose ``figure_*`` function takes the
pieces it needs and returns a :class:`matplotlib.figure.Figure`; its ``draw``
takes an analysis result. Conventions follow the paper: in the space-time
diagrams x is horizontal and time runs downwards; the existence diagram has
τ_r/G horizontal and the signed V0/c vertical (+ branch above).

Cost: a figure's size and time do not grow with the recording. Images are
drawn from copies reduced block by block to about the figure's own pixels
(:func:`decimate_image`: the full-length space-time diagrams are never
copied), the axes sit on a fixed grid in inches (no layout engine), outlines
are traced once with contourpy and kept as lines.

Examples
--------
>>> import pandas as pd
>>> fig = figure_existence(pd.DataFrame(), nu=0.5)   # the boundaries alone
>>> len(fig.axes)
2
>>> FIGURE_NAMES[:2], FIGURES["existence"].cost
(('montage', 'spacetime'), 3)
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

from matplotlib.figure import Figure

from . import existence_diagram, force_trace, montage, slip_profiles, spacetime_diagrams
from ._layout import DPI
from .existence_diagram import figure_existence
from .force_trace import figure_force_trace
from .images import MAX_IMAGE_ROWS, decimate_image, decimate_rows
from .montage import figure_montage
from .output import FIGURE_FORMATS, check_figure_options, placeholder_png, render_files, to_bytes, to_png
from .slip_profiles import figure_slip_profiles, predicted_profile
from .spacetime_diagrams import figure_spacetime, spacetime_shows_traces

__all__ = [
    "FigureSpec",
    "FIGURES",
    "FIGURE_NAMES",
    "FIGURE_TITLES",
    "FIGURE_CAPTIONS",
    "DRAW_COST",
    "DPI",
    "make_figure",
    "caption",
    "to_png",
    "to_bytes",
    "FIGURE_FORMATS",
    "check_figure_options",
    "render_files",
    "spacetime_shows_traces",
    "figure_montage",
    "figure_spacetime",
    "figure_existence",
    "figure_slip_profiles",
    "figure_force_trace",
    "placeholder_png",
    "predicted_profile",
    "decimate_image",
    "decimate_rows",
    "MAX_IMAGE_ROWS",
]


@dataclass(frozen=True)
class FigureSpec:
    """One figure of the report.

    Attributes
    ----------
    name : str
        File name (``figures/<name>.png``) and key.
    draw : callable
        Result -> Figure.
    title : str
        The report's title of the figure (also the placeholder's, when it cannot be drawn).
    caption : str
        The report's caption.
    cost : int
        Relative drawing cost: workers draw the costly figures first.
    caption_extra : callable, optional
        Result -> a sentence the caption adds for that result (``""``: none).
    """

    name: str
    draw: Callable[[Any], Figure]
    title: str
    caption: str
    cost: int
    caption_extra: Callable[[Any], str] | None = None


#: The figures in report order.
FIGURES: Mapping[str, FigureSpec] = {spec.name: spec for spec in (
    FigureSpec("montage", montage.draw, "Frames during a wave, contact and detached zone outlined",
               "Four frames spread over one wave's passage; the contact is outlined in cyan, the detached zone "
               "in red.", cost=1),
    FigureSpec("spacetime", spacetime_diagrams.draw, "Space–time diagrams P1–P3 with the fitted bands",
               "Along each line (x horizontal, time downwards) a wave is a dark inclined band; its fitted centre "
               "line is red dashed, labelled with the wave's id.", cost=3,
               caption_extra=spacetime_diagrams.caption_extra),
    FigureSpec("existence", existence_diagram.draw, "Existence diagram with the measured waves",
               "One panel per branch: a wave is admissible when its |V0/c| lies in the shaded region below its "
               "branch's boundary at its τr/G. Each wave appears once, labelled with its id, at the τr/G its "
               "verdict uses (squares: from the shear force; circles: fitted to the slip profile), with 95 % "
               "error bars; green admissible, red not, amber marginal. A grey bar marks a wave without τr/G: it "
               "spans the τr/G for which the theory would admit it.", cost=3),
    FigureSpec("slip_profiles", slip_profiles.draw, "Observed versus predicted slip profile of each wave",
               "The slip u_x(t)/Δx observed at a few points (dots, one colour per point) and the theory's profile "
               "(lines): solid at the τr/G of the shear force when it is given, with the free fit dashed; "
               "otherwise solid at the fitted τr/G. RMSE over the samples inside the slip ramp.", cost=4),
    FigureSpec("force_trace", force_trace.draw, "Shear-force trace with the wave events",
               "The force is normalised by G·A when both are known; each wave's event is shaded and the "
               "stick-phase mean before it dotted.", cost=2),
)}

#: Figure names, in report order.
FIGURE_NAMES = tuple(FIGURES)
#: name -> title (:data:`FIGURES`).
FIGURE_TITLES = {name: spec.title for name, spec in FIGURES.items()}
#: name -> caption (:data:`FIGURES`; the caption as drawn for a result is :func:`caption`).
FIGURE_CAPTIONS = {name: spec.caption for name, spec in FIGURES.items()}
#: name -> relative drawing cost (the order in which workers draw them).
DRAW_COST = {name: spec.cost for name, spec in FIGURES.items()}


def make_figure(name: str, result: Any) -> Figure:
    """The figure ``name`` of an analysis :class:`~pipeline.job.Result` (a KeyError for an unknown name).

    Examples
    --------
    >>> import types, pandas as pd
    >>> result = types.SimpleNamespace(waves=pd.DataFrame(), parameters={"nu": 0.5})
    >>> len(make_figure("existence", result).axes)
    2
    """
    return FIGURES[name].draw(result)


def caption(name: str, result: Any = None) -> str:
    """The caption of figure ``name`` as drawn for ``result`` (``""`` for an unknown name).

    Examples
    --------
    >>> caption("spacetime").startswith("Along each line")
    True
    """
    spec = FIGURES.get(name)
    if spec is None:
        return ""
    extra = spec.caption_extra(result) if spec.caption_extra is not None and result is not None else ""
    return spec.caption + extra
