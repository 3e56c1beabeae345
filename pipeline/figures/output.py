"""A figure as file bytes: PNG (opaque RGB, no date), SVG, PDF; the validated figure options;
the placeholder that replaces a figure that could not be drawn.

The bytes depend only on the content (no software or date metadata), so a
result folder is byte-reproducible.

Examples
--------
>>> from matplotlib.figure import Figure
>>> to_png(Figure(figsize=(1, 1)))[:4]
b'\\x89PNG'
"""
from __future__ import annotations

import io
from typing import Any, Mapping

import numpy as np
from matplotlib.figure import Figure

from ._layout import DPI, message

__all__ = ["PNG_COMPRESS_LEVEL", "FIGURE_FORMATS", "to_png", "to_bytes", "check_figure_options", "render_files",
           "placeholder_png"]

#: zlib level of the PNGs: a low level writes much faster than the default 6, for files hardly larger
PNG_COMPRESS_LEVEL = 3


def to_png(fig: Figure, dpi: int = DPI) -> bytes:
    """PNG bytes of a figure: opaque RGB (the figures have a white background), no
    software/date metadata, so the bytes depend only on the content."""
    import warnings

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    if dpi != fig.dpi:
        fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    with warnings.catch_warnings():
        # matplotlib's cosmetic complaints must not reach a --quiet user's terminal
        warnings.simplefilter("ignore", UserWarning)
        canvas.draw()
    rgba = canvas.buffer_rgba()
    h, w = int(rgba.shape[0]), int(rgba.shape[1])
    img = Image.frombuffer("RGBA", (w, h), rgba, "raw", "RGBA", 0, 1).convert("RGB")
    buf = io.BytesIO()
    img.save(buf, format="png", compress_level=PNG_COMPRESS_LEVEL)
    del img, rgba
    from ..measure import release_memory
    release_memory()      # the renderer's large temporaries (memory peak of the save)
    return buf.getvalue()


#: file formats a figure can be written in (``--figure-format``)
FIGURE_FORMATS = ("png", "svg", "pdf")


#: dots per inch accepted for ``--dpi`` (below: unreadable; above: a poster at arm's length is finer than needed)
_DPI_RANGE = (20, 1200)


def check_figure_options(formats: Any, dpi: Any, *, where: tuple[str, str] = ("figure_formats", "dpi")
                         ) -> tuple[tuple[str, ...], int | None]:
    """Validated figure formats (a sequence or ``"png,svg"``) and dpi (None: :data:`DPI`).

    Raises
    ------
    ParameterError
        An unknown or empty format list, or a dpi that is not an integer in 20..1200;
        ``where`` names the two options in the message.

    Examples
    --------
    >>> check_figure_options("png, SVG", 300)
    (('png', 'svg'), 300)
    """
    from ..errors import ParameterError

    items = formats.split(",") if isinstance(formats, str) else list(formats)
    out = tuple(dict.fromkeys(str(f).strip().lower().lstrip(".") for f in items if str(f).strip()))
    bad = [f for f in out if f not in FIGURE_FORMATS]
    if not out or bad:
        raise ParameterError(where[0], f"must be a comma-separated list of {', '.join(FIGURE_FORMATS)}, "
                                       f"not {formats!r}")
    if dpi is not None:
        lo, hi = _DPI_RANGE
        if isinstance(dpi, bool) or not isinstance(dpi, (int, float, np.integer, np.floating)) or \
                not float(dpi).is_integer() or not lo <= dpi <= hi:
            raise ParameterError(where[1], f"must be an integer from {lo} to {hi}, not {dpi!r}")
        dpi = int(dpi)
    return out, dpi


def to_bytes(fig: Figure, fmt: str, *, dpi: int = DPI) -> bytes:
    """A figure as PNG (:func:`to_png`), SVG or PDF bytes, without a date in them
    (the bytes depend only on the content).

    Examples
    --------
    >>> to_bytes(Figure(figsize=(1, 1)), "svg")[:5]
    b'<?xml'
    """
    if fmt == "png":
        return to_png(fig, dpi)
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    meta = {"svg": {"Date": None}, "pdf": {"CreationDate": None, "ModDate": None}}[fmt]
    buf = io.BytesIO()
    FigureCanvasAgg(fig)     # a canvas for savefig (the figures are not pyplot's)
    # a fixed salt: the SVG's element ids are otherwise random on each save
    with matplotlib.rc_context({"svg.hashsalt": "detwave", "svg.fonttype": "path"}):
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=meta)
    return buf.getvalue()


def render_files(figures: Mapping[str, Any], formats: "tuple[str, ...]", *, dpi: int | None,
                 pngs: Mapping[str, bytes] | None = None) -> dict[str, bytes]:
    """``figures/<name>.<fmt>`` files: relative path -> bytes, for every figure and format.

    ``pngs`` (name -> bytes, drawn at :data:`DPI`) are used as they are for the
    PNGs when ``dpi`` is None; a figure that cannot be drawn in a vector format
    is left out (its PNG placeholder and warning say why).

    Examples
    --------
    >>> sorted(render_files({"a": Figure(figsize=(1, 1))}, ("png", "svg"), dpi=None))
    ['figures/a.png', 'figures/a.svg']
    """
    out: dict[str, bytes] = {}
    for name in figures:
        for fmt in formats:
            if fmt == "png" and dpi is None and pngs is not None and name in pngs:
                out[f"figures/{name}.png"] = pngs[name]
                continue
            try:
                out[f"figures/{name}.{fmt}"] = to_bytes(figures[name], fmt, dpi=DPI if dpi is None else dpi)
            except Exception:  # noqa: BLE001 - the PNG pass already replaced and reported this figure
                if pngs is not None and fmt == "png" and name in pngs:
                    out[f"figures/{name}.png"] = pngs[name]
    return out


def placeholder_png(title: str, problem: str) -> bytes:
    """A small PNG saying that a figure could not be drawn, and why (the result is kept).

    Examples
    --------
    >>> placeholder_png("Existence diagram", "the theory refused ν = 0.7")[:4]
    b'\\x89PNG'
    """
    import textwrap

    fig = Figure(figsize=(6.0, 2.2), dpi=DPI)
    text = f"{title}\n\nThis figure could not be drawn:\n" + "\n".join(textwrap.wrap(problem, 70)[:4])
    return to_png(message(fig, text))
