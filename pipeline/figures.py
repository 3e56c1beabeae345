"""Figures of an analysis result (matplotlib, Agg; no pyplot state is left open).

Each ``figure_*`` function takes the pieces it needs and returns a
:class:`matplotlib.figure.Figure`; :func:`make_figure` dispatches by name for
:class:`pipeline.job.Result`. Conventions follow the paper: in the
space-time diagrams x is horizontal and time runs downwards; the existence
diagram has τ_r/G horizontal and the signed V0/c vertical (+ branch above).

Cost: a figure's size and time do not grow with the recording. Images are
drawn from copies reduced block by block to about the figure's own pixels
(:func:`decimate_image`: the full-length space-time diagrams are never
copied), the axes sit on a fixed grid in inches (no layout engine: that
measured pass drew every text twice), outlines are traced once with contourpy
and kept as lines.

Examples
--------
>>> fig = figure_existence(pd.DataFrame(), nu=0.5)   # the boundaries alone
>>> len(fig.axes)
2
"""
from __future__ import annotations

import io
import math
from typing import Any, Mapping

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, MaxNLocator

from .link import TAU_MAX, predict_slip, wave_geometry

#: Figure names, in report order.
FIGURE_NAMES = ("montage", "spacetime", "existence", "slip_profiles", "force_trace")
#: relative drawing cost of each figure (the order in which workers draw them)
DRAW_COST = {"slip_profiles": 4, "spacetime": 3, "existence": 3, "force_trace": 2, "montage": 1}

FIGURE_TITLES = {
    "montage": "Frames during a wave, contact and detached zone outlined",
    "spacetime": "Space–time diagrams P1–P3 with the fitted bands",
    "existence": "Existence diagram with the measured waves",
    "slip_profiles": "Observed versus predicted slip profile of each wave",
    "force_trace": "Shear-force trace with the wave events",
}

__all__ = [
    "FIGURE_NAMES",
    "FIGURE_TITLES",
    "DRAW_COST",
    "make_figure",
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
]

_BRANCH_COLOR = {"+": "tab:blue", "-": "tab:orange"}
#: marker colour of each verdict class (pipeline.verdict.VERDICT_CLASSES); undecided waves are bars
_VERDICT_COLOR = {"yes": "green", "no": "red", "marginal": "#e69500", "undecided": "0.4"}
#: half-width of a 95 % interval in standard errors
_Z95 = 1.96
_MAX_SLIP_PANELS = 12
#: observation points of one slip panel named one by one in its legend; more are coloured by x
_MAX_SLIP_LEGEND = 6
#: resolution of the figures (dots per inch): sizes in inches below are chosen for it
DPI = 100
#: zlib level of the PNGs: 3 costs about half the time of the default 6 for files within a few %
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
    from .measure import release_memory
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
    from .errors import ParameterError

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
    (the bytes depend only on the content)."""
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
    """A small PNG saying that a figure could not be drawn, and why (the result is kept)."""
    import textwrap

    fig = Figure(figsize=(6.0, 2.2), dpi=DPI)
    text = f"{title}\n\nThis figure could not be drawn:\n" + "\n".join(textwrap.wrap(problem, 70)[:4])
    return to_png(_message(fig, text))


def make_figure(name: str, result: Any) -> Figure:
    """The figure ``name`` of an analysis :class:`~pipeline.job.Result`."""
    m = result.measurement
    p = result.parameters
    if name == "montage":
        return figure_montage(result.recording, m, result.waves, pixel_size_m=p.get("pixel_size_m"))
    if name == "spacetime":
        return figure_spacetime(m, result.waves, pixel_size_m=p.get("pixel_size_m"),
                                frame_times_s=_frame_times(result.recording), sliding_sign=p.get("sliding_sign", 1))
    if name == "existence":
        return figure_existence(result.waves, nu=p.get("nu", 0.5), sigma_r_over_g=p.get("sigma_r_over_g", 0.0))
    if name == "slip_profiles":
        return figure_slip_profiles(result.waves, getattr(m, "slip_profiles", None) or {}, fits=p.get("_fits", {}),
                                    nu=p.get("nu", 0.5), sigma_r_over_g=p.get("sigma_r_over_g", 0.0),
                                    sliding_sign=p.get("sliding_sign", 1))
    if name == "force_trace":
        return figure_force_trace(result.force_trace, result.waves, shear_modulus_pa=p.get("shear_modulus_pa"),
                                  contact_area_m2=p.get("contact_area_m2"))
    raise KeyError(name)


def _frame_times(rec) -> np.ndarray:
    times = getattr(rec.metadata, "frame_times_s", None)
    if times is not None and len(times) == len(rec):
        return np.asarray(times, float)
    fi = rec.metadata.frame_interval_s or 1.0
    return np.arange(len(rec)) * fi


def _grid(fig: Figure, nrow: int, ncol: int, *, left: float = 0.7, right: float = 0.2, bottom: float = 0.55,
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
# tick label of the axes once more (a third of the drawing time of a 12-panel figure).


def _suptitle(fig: Figure, text: str, fontsize: float = 10) -> None:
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


def _message(fig: Figure, text: str) -> Figure:
    ax = fig.add_subplot(111)
    ax.axis("off")
    ax.text(0.5, 0.5, text, ha="center", va="center", fontsize=12, wrap=True, transform=ax.transAxes)
    return fig


# ----------------------------------------------------------------------------- montage
def _montage_frames(n_frames: int, width: int, waves: pd.DataFrame, bands: pd.DataFrame | None,
                    times: np.ndarray, n: int = 4) -> tuple[list[int], str]:
    """Frames while the first wave crosses the middle of the view (from its fitted band)."""
    if len(waves) and {"frame_first", "frame_last"}.issubset(waves.columns):
        w = waves.iloc[0]
        f0, f1 = int(w["frame_first"]), int(w["frame_last"])
        f0, f1 = max(0, f0), min(n_frames - 1, max(f0, f1))
        seg = [s_ for name in ("centre", "P2", "P1", "P3") for s_ in _band_segments(bands, name, -1)
               if s_[4] == w.get("wave_id")][:1]
        if seg:
            xa, ta, xb, tb, _ = seg[0]
            if xb != xa:
                # times at which the band is at 15 % and 85 % of the width (x in pixel units here)
                t15 = ta + (0.15 * width - xa) * (tb - ta) / (xb - xa)
                t85 = ta + (0.85 * width - xa) * (tb - ta) / (xb - xa)
                lo, hi = sorted((t15, t85))
                fa = int(np.clip(np.searchsorted(times, lo), f0, f1))
                fb = int(np.clip(np.searchsorted(times, hi), f0, f1))
                if fb > fa:
                    f0, f1 = fa, fb
        frames = sorted(set(np.linspace(f0, f1, n).round().astype(int).tolist()))
        return frames, f"wave {w.get('wave_id', 0)} ({w.get('branch', '?')})"
    frames = sorted(set(np.linspace(0, max(n_frames - 1, 0), n).round().astype(int).tolist()))
    return frames, "no wave found: frames spread over the recording"


def _mask_of(mask_model, name: str, img: np.ndarray, index: int) -> np.ndarray | None:
    fn = getattr(mask_model, name, None)
    if fn is None:
        return None
    for arg in (img, index):  # pipeline.masks takes the frame image; accept an index too
        try:
            mask = np.asarray(fn(arg), dtype=bool)
        except Exception:  # a mask model that cannot say: draw nothing rather than fail the report
            continue
        if mask.shape == img.shape:
            return mask
    return None


def _large_components(mask: np.ndarray, fraction: float = 0.2) -> np.ndarray:
    """Keep connected components at least ``fraction`` of the largest (drops dark particles)."""
    from scipy import ndimage

    lab, n = ndimage.label(mask)
    if n <= 1:
        return mask
    sizes = np.bincount(lab.ravel())[1:]
    keep = np.flatnonzero(sizes >= fraction * sizes.max()) + 1
    return np.isin(lab, keep)


def _outline(ax, mask: np.ndarray, color: str, lw: float = 0.9) -> None:
    """Draw the 0.5 level of a boolean mask (pixel-centre coordinates, as ``ax.contour``
    would) as one line collection: only the lines are kept, not the contour's float64 grids."""
    import contourpy
    from matplotlib.collections import LineCollection

    gen = contourpy.contour_generator(z=np.asarray(mask, np.float64), line_type=contourpy.LineType.Separate)
    lines = [seg for seg in gen.lines(0.5) if len(seg) > 1]
    if lines:
        ax.add_collection(LineCollection(lines, colors=color, linewidths=lw), autolim=False)


def _bin_mean(img: np.ndarray, k: int) -> np.ndarray:
    """Mean over k x k blocks (float32); the last partial row/column of blocks is dropped."""
    if k <= 1:
        return np.asarray(img, np.float32)
    h, w = (img.shape[0] // k) * k, (img.shape[1] // k) * k
    return np.asarray(img[:h, :w], np.float32).reshape(h // k, k, w // k, k).mean(axis=(1, 3))


def figure_montage(rec, m, waves: pd.DataFrame, *, pixel_size_m: float | None = None, n: int = 4) -> Figure:
    """A few frames during the first wave, contact (cyan) and detached zone (red) outlined.

    Frames are shown binned to about the panel's pixels (mean of k x k blocks);
    the outlines are traced on the full-resolution masks.
    """
    h, w = rec.shape[1], rec.shape[2]
    times = _frame_times(rec)
    frames, what = _montage_frames(len(rec), w, waves, getattr(m, "bands", None), times, n)
    ncol = len(frames)
    panel_w = min(4.2, 12.8 / ncol)
    fig = Figure(figsize=(panel_w * ncol, panel_w * h / w + 0.9), dpi=DPI)
    axes = _grid(fig, 1, ncol, left=0.04, right=0.04, bottom=0.3, top=0.62, wgap=0.08)[0]
    k = max(1, int(w // (panel_w * DPI)))   # image pixels per displayed pixel
    mask_model = getattr(m, "mask_model", None)
    for ax, f in zip(axes, frames):
        raw = np.asarray(rec[f])
        img = _bin_mean(raw, k)
        lo, hi = np.percentile(img, [1, 99.5])
        # over the whole frame (the < k dropped pixels of a partial block stretch it by < 1 %)
        ax.imshow(img, cmap="gray", vmin=lo, vmax=hi if hi > lo else lo + 1, interpolation="nearest",
                  extent=(-0.5, w - 0.5, h - 0.5, -0.5))
        if mask_model is not None:
            for name, color in (("contact", "cyan"), ("detached", "red")):
                mask = _mask_of(mask_model, name, raw, f)
                if mask is None:
                    continue
                if name == "detached":
                    mask = _large_components(mask)
                if 0 < mask.mean() < 1:
                    _outline(ax, mask, color)
        ax.set_title(f"frame {f}, t = {1e3 * times[f]:.3g} ms", fontsize=9, y=1.0)
        ax.set_xticks([])
        ax.set_yticks([])
    if pixel_size_m:
        axes[0].set_xlabel(f"{w} × {h} px, pixel = {pixel_size_m * 1e6:.3g} µm", fontsize=8)
    _suptitle(fig, f"Frames during {what} — contact outlined cyan, detached zone red")
    return fig


# ----------------------------------------------------------------------------- space-time
def _band_segments(bands: pd.DataFrame | None, line_name: str, line_index: int,
                   pixel_size_m: float | None = None) -> list[tuple[float, float, float, float, Any]]:
    """Fitted band centre lines for one space-time line: (x0_m, t0_s, x1_m, t1_s, wave_id).

    Understands ``x0_px, v_px_s, t_ref_s, t_first_s, t_last_s`` (pipeline.measure:
    ``x = x0 + v (t − t_ref)`` in pixels) and the same in metres.
    """
    if bands is None or len(bands) == 0:
        return []
    df = bands
    for col in ("line", "line_name", "name"):
        if col in df.columns:
            df = df[df[col].astype(str) == str(line_name)]
            break
    else:
        if "line_index" in df.columns:
            df = df[df["line_index"] == line_index]
    cand = [("x0_m", "t0_s", "x1_m", "t1_s"), ("x_first_m", "t_first_s", "x_last_m", "t_last_s"),
            ("x_start_m", "t_start_s", "x_end_m", "t_end_s")]
    for cols in cand:
        if set(cols).issubset(df.columns):
            return [(r[cols[0]], r[cols[1]], r[cols[2]], r[cols[3]], r.get("wave_id")) for _, r in df.iterrows()]
    # a line x(t) = x_ref + v (t - t_ref) over [t_first, t_last]
    px = pixel_size_m or 1.0
    if {"x0_px", "v_px_s", "t_ref_s", "t_first_s", "t_last_s"}.issubset(df.columns):
        out = []
        for _, r in df.iterrows():
            ta, tb = r["t_first_s"], r["t_last_s"]
            # +0.5: pixel centres, as the image extent starts at the pixel edge
            xa = (r["x0_px"] + r["v_px_s"] * (ta - r["t_ref_s"]) + 0.5) * px
            xb = (r["x0_px"] + r["v_px_s"] * (tb - r["t_ref_s"]) + 0.5) * px
            out.append((xa, ta, xb, tb, r.get("wave_id")))
        return out
    for x_ref, t_ref, v in (("x_ref_m", "t_ref_s", "c_image_m_s"), ("x0_m", "t0_s", "c_image_m_s"),
                            ("x_ref_m", "t_ref_s", "velocity_m_s")):
        if {x_ref, t_ref, v, "t_first_s", "t_last_s"}.issubset(df.columns):
            out = []
            for _, r in df.iterrows():
                ta, tb = r["t_first_s"], r["t_last_s"]
                out.append((r[x_ref] + r[v] * (ta - r[t_ref]), ta, r[x_ref] + r[v] * (tb - r[t_ref]), tb, r.get("wave_id")))
            return out
    return []


def _band_time_at(segs, wave_id, x_m: float) -> float | None:
    """Time (s) at which the band of ``wave_id`` passes ``x_m`` on a line, or None."""
    for x0, t0, x1, t1, wid in segs:
        if wid == wave_id and x1 != x0:
            return t0 + (x_m - x0) * (t1 - t0) / (x1 - x0)
    return None


#: space-time images are drawn with at most this many time rows (by default)
MAX_IMAGE_ROWS = 1000


def decimate_image(img, max_rows: int | None = MAX_IMAGE_ROWS, max_cols: int | None = None,
                   reduce=np.minimum, block_bytes: int = 1 << 22) -> np.ndarray:
    """Bin an image (rows: time, columns: x) by the smallest integer factors giving at
    most ``max_rows`` rows and ``max_cols`` columns, keeping per bin the ``reduce``
    (default the minimum: the dark bands and particle traces of intensity diagrams
    stay visible); float32.

    The image is read block by block (about ``block_bytes`` of float32 at a
    time), so a full-length diagram of any dtype (float16, float32...) is never
    copied at full size. The last bin of each axis may be partial.

    Examples
    --------
    >>> a = np.arange(20.0).reshape(10, 2)
    >>> decimate_image(a, 4, 1)[:, 0]
    array([ 0.,  6., 12., 18.], dtype=float32)
    """
    a = img if hasattr(img, "shape") and hasattr(img, "__getitem__") else np.asarray(img)
    n, n_x = a.shape[0], (a.shape[1] if len(a.shape) > 1 else 1)
    kr = -(-n // max_rows) if (max_rows and n > max_rows) else 1
    kc = -(-n_x // max_cols) if (max_cols and len(a.shape) > 1 and n_x > max_cols) else 1
    if kr == 1 and kc == 1:
        return np.asarray(a, np.float32)
    nb = -(-n // kr)
    nbc = -(-n_x // kc)
    out = np.empty((nb, nbc) + tuple(a.shape[2:]), np.float32)
    # whole bins per block, at least one
    per_block = max(1, block_bytes // max(1, 4 * kr * n_x))
    for j0 in range(0, nb, per_block):
        j1 = min(nb, j0 + per_block)
        block = np.asarray(a[j0 * kr:min(n, j1 * kr)], np.float32)
        rows = _reduce_axis(block, kr, 0, reduce)
        out[j0:j1] = _reduce_axis(rows, kc, 1, reduce)
    return out


def _reduce_axis(a: np.ndarray, k: int, axis: int, reduce) -> np.ndarray:
    """``reduce`` over consecutive groups of ``k`` along ``axis`` (the last group may be partial)."""
    if k <= 1:
        return a
    n = a.shape[axis]
    full = (n // k) * k
    a = np.moveaxis(a, axis, 0)
    parts = []
    if full:
        parts.append(reduce.reduce(a[:full].reshape((full // k, k) + a.shape[1:]), axis=1))
    if full < n:
        parts.append(reduce.reduce(a[full:], axis=0, keepdims=True))
    return np.moveaxis(np.concatenate(parts, axis=0) if len(parts) > 1 else parts[0], 0, axis)


def decimate_rows(img, max_rows: int = MAX_IMAGE_ROWS, reduce=np.minimum) -> np.ndarray:
    """Bin the rows (time) of an image by the smallest integer factor giving at most
    ``max_rows`` rows, keeping per bin the ``reduce`` (default the minimum: the dark
    bands of intensity diagrams stay visible); float32. See :func:`decimate_image`.

    Examples
    --------
    >>> a = np.arange(10.0)[:, None] * np.ones((1, 2))
    >>> decimate_rows(a, 4)[:, 0]
    array([0., 3., 6., 9.], dtype=float32)
    """
    return decimate_image(img, max_rows, None, reduce=reduce)


def figure_spacetime(m, waves: pd.DataFrame, *, pixel_size_m: float | None, frame_times_s: np.ndarray,
                     sliding_sign: int = 1) -> Figure:
    """Space-time diagrams of the lines P1-P3 with the fitted bands (red dashed) and marker traces (yellow)."""
    from matplotlib.collections import LineCollection

    lines = list(getattr(m, "lines", None) or [])
    fig = Figure(figsize=(4.2 * max(len(lines), 1), 5.2), dpi=DPI)
    if not lines:
        return _message(fig, "No space–time diagram was computed.")
    left, right, bottom, top, wgap = 0.7, 0.2, 0.55, 0.6, 0.55
    axes = _grid(fig, 1, len(lines), left=left, right=right, bottom=bottom, top=top, wgap=wgap)[0]
    # the axes' size in pixels: images are reduced to at most twice that
    ax_w = (fig.get_size_inches()[0] - left - right - (len(lines) - 1) * wgap) / len(lines) * DPI
    ax_h = (fig.get_size_inches()[1] - top - bottom) * DPI
    px = pixel_size_m or 1.0
    unit = "mm" if pixel_size_m else "px"
    scale = 1e3 if pixel_size_m else 1.0
    tracks = getattr(m, "tracks", None)
    bands = getattr(m, "bands", None)
    t = np.asarray(frame_times_s, float)
    any_traces = False
    for i, (ax, st) in enumerate(zip(axes, lines)):
        n_t, n_x = np.shape(st.intensity)
        # drawn from an image decimated block by block to about the axes' pixels (memory and
        # time independent of the number of frames); the minimum per bin keeps the dark bands visible
        img = decimate_image(st.intensity, int(2 * ax_h), int(2 * ax_w))
        t_end = t[min(n_t, len(t)) - 1] if len(t) else n_t
        lo, hi = np.nanpercentile(img, [1, 99.5])
        extent = [0, n_x * px * scale, t_end * 1e3, t[0] * 1e3 if len(t) else 0]
        ax.imshow(img, cmap="gray", aspect="auto", interpolation="nearest", vmin=lo, vmax=hi if hi > lo else lo + 1,
                  extent=extent)
        for x0, t0, x1, t1, wid in _band_segments(bands, getattr(st, "name", f"P{i + 1}"), i, pixel_size_m):
            ax.plot([x0 * scale, x1 * scale], [t0 * 1e3, t1 * 1e3], "r--", lw=1.4)
            ax.text(0.5 * (x0 + x1) * scale, 0.5 * (t0 + t1) * 1e3, f" wave {wid} ", color="red", fontsize=7,
                    va="bottom", ha="center", clip_on=True,
                    bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.7))
        near = _tracks_near(tracks, st)
        if near is not None:
            segs = _band_segments(bands, getattr(st, "name", f"P{i + 1}"), i, pixel_size_m)
            traces = []
            for _, tr in near.groupby("track_id", sort=True):
                tr = tr.sort_values("frame")
                fr = tr["frame"].to_numpy(int).clip(0, len(t) - 1)
                xs = (tr["x_px"].to_numpy(float) + 0.5) * px * scale
                ts = t[fr] * 1e3
                if len(tr) == 2:
                    # before/after positions of a particle: a step when the wave's band passes it
                    wid = tr["wave_id"].iloc[0] if "wave_id" in tr else None
                    t_step = _band_time_at(segs, wid, xs.mean() / scale)
                    t_step = 1e3 * t_step if t_step is not None and ts[0] < 1e3 * t_step < ts[1] else ts.mean()
                    xs = np.array([xs[0], xs[0], xs[1], xs[1]])
                    ts = np.array([ts[0], t_step, t_step, ts[1]])
                traces.append(np.column_stack([xs, ts]))
            if traces:   # one collection: drawn as the separate dashed lines were, at a fraction of the cost
                any_traces = True
                ax.add_collection(LineCollection(traces, colors="yellow", linewidths=1.2, linestyles="--"),
                                  autolim=False)
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])  # time runs downwards
        rows = np.asarray(getattr(st, "rows", []), float).ravel()
        where = f"rows {int(rows.min())}–{int(rows.max())}" if rows.size else ""
        ax.set_title(f"{getattr(st, 'name', f'P{i + 1}')}  {where}", fontsize=10, y=1.0)
        ax.set_xlabel(f"x ({unit})")
        if i == 0:
            ax.set_ylabel("t (ms)")
    arrow = "→" if sliding_sign > 0 else "←"
    traced = ", marker traces yellow" if any_traces else ""
    _suptitle(fig, f"Space–time diagrams (V0 {arrow}); fitted bands red dashed{traced}")
    return fig


def _tracks_near(tracks: pd.DataFrame | None, st: Any) -> pd.DataFrame | None:
    """The particle positions within 3 px of a diagram's line (None: none to draw)."""
    if tracks is None or not len(tracks) or not {"track_id", "frame", "x_px", "y_px"}.issubset(tracks.columns):
        return None
    rows = np.asarray(getattr(st, "rows", []), float).ravel()
    if not rows.size:
        return None
    near = tracks[(tracks["y_px"] >= rows.min() - 3) & (tracks["y_px"] <= rows.max() + 3)]
    return near if len(near) else None


def spacetime_shows_traces(m: Any) -> bool:
    """Whether :func:`figure_spacetime` draws marker traces for this measurement (the
    report's caption names them only then).

    Examples
    --------
    >>> spacetime_shows_traces(None)
    False
    """
    tracks = getattr(m, "tracks", None)
    return any(_tracks_near(tracks, st) is not None for st in list(getattr(m, "lines", None) or []))


# ----------------------------------------------------------------------------- existence
def _finite(v) -> bool:
    return isinstance(v, (float, int, np.floating)) and math.isfinite(float(v))


def figure_existence(waves: pd.DataFrame, *, nu: float, sigma_r_over_g: float = 0.0) -> Figure:
    """Existence diagram (theory.existence) of both branches with the measured waves placed on it.

    One panel per branch, |V0/c| on a log axis (measured waves have |V0/c| ≪ 1):
    a wave is admissible below its branch's boundary. Each wave once, at the
    τ_r/G of its verdict (squares: force trace; circles: slip fit) with 95 %
    error bars in both coordinates, coloured by its verdict class; a grey bar
    spans the τ_r/G for which a wave without τ_r/G would be admissible.
    """
    from theory import existence

    fig = Figure(figsize=(10.0, 4.6), dpi=DPI)
    axes = _grid(fig, 1, 2, left=0.75, right=0.2, bottom=0.55, top=0.6, wgap=0.3, sharey=True)[0]
    tau = np.unique(np.concatenate([np.linspace(0.0, TAU_MAX, 121), TAU_MAX - np.geomspace(1e-4, 0.3, 60)]))
    b = existence.boundary(tau, nu=nu, sigma_r_over_g=sigma_r_over_g)
    # the gap (non-interpenetration) boundary beside it: below it on the gap side the zone stays open
    b_gap = existence.boundary(tau, nu=nu, sigma_r_over_g=sigma_r_over_g, condition="both")
    v = np.abs(waves["v0_over_c"].to_numpy(float)) if len(waves) and "v0_over_c" in waves else np.array([])
    v = v[np.isfinite(v) & (v > 0)]
    y_lo = min(1e-3, 0.3 * v.min()) if v.size else 1e-3
    for ax, branch, col in ((axes[0], "+", "v0_over_c_plus"), (axes[1], "-", "v0_over_c_minus")):
        bound = np.abs(b[col].to_numpy(float))
        color = _BRANCH_COLOR[branch]
        ax.fill_between(b["tau_r_over_g"], y_lo * 1e-3, np.maximum(bound, y_lo * 1e-3), color=color, alpha=0.18,
                        label="admissible")
        ax.plot(b["tau_r_over_g"], np.where(bound > 0, bound, np.nan), color=color, lw=1.6, label="boundary (slip)")
        both = np.abs(b_gap[col].to_numpy(float))
        if np.any(np.abs(both - bound) > 1e-9):
            # admitted by the slip condition, but the zone would overlap the indenter
            floor = y_lo * 1e-3
            ax.fill_between(b["tau_r_over_g"], np.maximum(both, floor), np.maximum(bound, floor),
                            where=bound > both, facecolor="none", edgecolor="0.35", hatch="///", lw=0,
                            label="slip only: zone would overlap")
        ax.axvline(TAU_MAX, color="k", ls="--", lw=1, label="τr/G = 4/π")
        sel = waves[waves["branch"] == branch] if len(waves) and "branch" in waves else waves.iloc[0:0]
        # each wave once, at the τ_r/G its verdict uses, with 95 % error bars; the labels of waves
        # at the same place as one label ("0,2,4")
        bars: list[tuple[float, float]] = []
        labels: dict[tuple[float, float], list[str]] = {}
        for w in sel.to_dict("records"):
            vv = abs(float(w.get("v0_over_c", math.nan)))
            if not (math.isfinite(vv) and vv > 0):
                continue
            tau, tmax = w.get("tau_r_over_g_used"), w.get("tau_r_over_g_admissible_max")
            if _finite(tau):
                mcol = _VERDICT_COLOR.get(w.get("admissible"), "0.4")
                se_t = float(w["tau_r_over_g_used_stderr"]) if _finite(w.get("tau_r_over_g_used_stderr")) else 0.0
                se_v = float(w["v0_over_c_stderr"]) if _finite(w.get("v0_over_c_stderr")) else 0.0
                # on the log axis the lower bar stops above zero
                lo_v = min(_Z95 * se_v, vv * (1 - 1e-3))
                ax.errorbar([tau], [vv], xerr=[[min(_Z95 * se_t, float(tau))], [_Z95 * se_t]],
                            yerr=[[lo_v], [_Z95 * se_v]], fmt="s" if w.get("tau_source") == "force" else "o",
                            color=mcol, mfc=mcol if w.get("tau_source") == "force" else "none", mec=mcol,
                            ms=7, mew=1.6, elinewidth=1.1, capsize=2.5, zorder=4)
                x_lab = float(tau)
            elif _finite(tmax):
                # no τ_r/G: the range of τ_r/G for which the theory admits this |V0/c|
                bars.append((float(tmax), vv))
                x_lab = float(tmax)
            else:
                x_lab = 0.0
            # waves closer than ~1 % of the axes share a label
            key = (round(x_lab / 0.0135), round(math.log10(vv) * 100 / max(1e-9, -math.log10(y_lo))))
            labels.setdefault(key, [(x_lab, vv)]).append(str(w.get("wave_id")))
        if bars:
            xy = np.array(bars, float)
            seg_x = np.column_stack([np.zeros(len(xy)), xy[:, 0], np.full(len(xy), np.nan)]).ravel()
            seg_y = np.repeat(xy[:, 1], 3)
            ax.plot(seg_x, seg_y, "-", color="0.45", lw=2.5, alpha=0.7, zorder=3)
            ax.plot(xy[:, 0], xy[:, 1], "|", color="0.2", ms=12, mew=2, zorder=3, ls="none")
        for (pos, *ids) in labels.values():
            text = ",".join(ids) if len(ids) <= 6 else f"{','.join(ids[:3])},…,{ids[-1]} ({len(ids)})"
            right = pos[0] > 0.75   # near the right edge the label goes to the left of its point
            ax.annotate(text, pos, textcoords="offset points", xytext=(-6 if right else 5, 4), fontsize=7,
                        ha="right" if right else "left")
        ax.set_yscale("log")
        ax.set_ylim(y_lo, 1.0)
        ax.set_xlim(0, 1.35)
        ax.set_xlabel("τr / G")
        name = "Schallamach (+)" if branch == "+" else "separation (−)"
        ax.set_title(f"{name} branch", fontsize=10, y=1.0)
    axes[0].set_ylabel("|V0 / c|")
    if not any("overlap" in str(h.get_label()) for h in axes[0].collections):
        axes[0].fill_between([], [], [], facecolor="none", edgecolor="0.35", hatch="///", lw=0,
                             label="slip only: zone would overlap")
    axes[0].plot([], [], "s", color="k", label="τr/G from force (95 % bars)")
    axes[0].plot([], [], "o", mfc="none", mec="k", label="τr/G from slip fit")
    axes[0].plot([], [], "-", color="0.45", lw=2.5, label="no τr/G: admissible range")
    for cls, word in (("yes", "admissible"), ("no", "not admissible"), ("marginal", "marginal")):
        axes[0].plot([], [], "o", color=_VERDICT_COLOR[cls], label=word)
    axes[0].legend(loc="lower left", fontsize=7, ncol=2)
    _suptitle(fig, f"Existence of ± detachment waves (theory, ν = {nu:g}, σr/G = {sigma_r_over_g:g}) "
                   "with the measured waves")
    return fig


# ----------------------------------------------------------------------------- slip profiles
def predicted_profile(w: Mapping[str, Any], fit: Any, t_s: np.ndarray, x_m: np.ndarray, *, nu: float,
                      sigma_r_over_g: float, sliding_sign: int, tau_column: str = "tau_r_over_g_fit") -> np.ndarray | None:
    """The theory's u_x/Δx for one wave at ``w[tau_column]`` and the fit's time offset, or None.

    ``t_s`` and ``x_m`` are arrays of the same shape (any number of observation
    points at once: the theory is solved once per call).
    """
    from theory import solve

    tau = w.get(tau_column)
    if fit is None or not _finite(tau) or not _finite(getattr(fit, "time_offset_s", math.nan)):
        return None
    c = float(w["c_m_s"])
    geo = wave_geometry(float(w["v0_m_s"]), c, float(w["dx_um"]) * 1e-6)
    sol = solve(nu=nu, v0_over_c=geo["v0_over_c"], tau_r_over_g=float(tau), sigma_r_over_g=sigma_r_over_g)
    return predict_slip(sol, t_s, np.asarray(x_m, float) * (1 if sliding_sign >= 0 else -1), c_m_s=c,
                        k_per_m=geo["k_per_m"], time_offset_s=fit.time_offset_s, x_ref_m=fit.x_ref_m,
                        alpha=geo["alpha"])


def _curves(w, fit, points, n: int, tau_column: str, kw) -> list[np.ndarray] | None:
    """Predicted u_x/Δx on ``n`` times spanning each observation point's samples, all points
    in one call of :func:`predicted_profile` (one theory solution per wave)."""
    if fit is None or not points:
        return None
    tt = np.concatenate([np.linspace(t.min(), t.max(), n) for _, t, _ in points])
    xx = np.repeat([x for x, _, _ in points], n)
    u = predicted_profile(w, fit, tt, xx, tau_column=tau_column, **kw)
    return None if u is None else np.split(u, len(points))


def _points(prof: pd.DataFrame, dx: float) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(x, t, u_x/Δx) of each observation point, x ascending, t ascending (as a groupby by x
    then a sort by t, without their per-group cost)."""
    x = prof["x_m"].to_numpy(float)
    t = prof["t_s"].to_numpy(float)
    u = prof["ux_m"].to_numpy(float) / dx
    keep = ~np.isnan(x)
    x, t, u = x[keep], t[keep], u[keep]
    order = np.lexsort((t, x))
    x, t, u = x[order], t[order], u[order]
    cuts = np.flatnonzero(np.diff(x)) + 1
    return [(float(xs[0]), ts, us) for xs, ts, us in zip(np.split(x, cuts), np.split(t, cuts), np.split(u, cuts))
            if xs.size]


def figure_slip_profiles(waves: pd.DataFrame, profiles: Mapping[Any, pd.DataFrame], *, fits: Mapping[Any, Any],
                         nu: float, sigma_r_over_g: float = 0.0, sliding_sign: int = 1) -> Figure:
    """Observed u_x(t)/Δx (dots, one colour per observation point) and the theory's (lines).

    A panel with more than a few observation points colours them by x
    (viridis) and names their range instead of each one.
    """
    ids = [wid for wid in (waves["wave_id"].tolist() if len(waves) else [])
           if wid in profiles and profiles[wid] is not None and len(profiles[wid])]
    shown = ids[:_MAX_SLIP_PANELS]
    n = len(shown)
    if n == 0:
        return _message(Figure(figsize=(6, 2.5), dpi=DPI), "No slip profile was observed.")
    ncol = min(n, 3)
    nrow = math.ceil(n / ncol)
    fig = Figure(figsize=(4.2 * ncol, 3.2 * nrow), dpi=DPI)
    # one u_x/Δx scale for all panels: its tick labels on the left column only (fewer texts to draw)
    axes = _grid(fig, nrow, ncol, left=0.65, right=0.15, bottom=0.5, top=0.6, wgap=0.3, hgap=0.75).ravel()
    by_id = {w["wave_id"]: w for w in waves.to_dict("records")}
    n_line = 400
    for ax, wid in zip(axes, shown):
        w = by_id[wid]
        prof = profiles[wid]
        dx = float(w["dx_um"]) * 1e-6
        pair = fits.get(wid) or {}
        fit = pair.get("fit") if isinstance(pair, Mapping) else pair
        pred = pair.get("prediction") if isinstance(pair, Mapping) else None
        points = _points(prof, dx)
        many = len(points) > _MAX_SLIP_LEGEND
        if many:
            from matplotlib import colormaps

            cmap = colormaps["viridis"]
            colors = [cmap(v) for v in np.linspace(0.0, 0.9, len(points))]
        else:
            colors = [f"C{j % 10}" for j in range(len(points))]
        kw = dict(nu=nu, sigma_r_over_g=sigma_r_over_g, sliding_sign=sliding_sign)
        if w.get("tau_source") == "force":
            # the prediction at the force trace's τ_r/G (solid) and the free fit (dashed)
            styles = [(_curves(w, pred, points, n_line, "tau_r_over_g_force", kw), "-", 1.2),
                      (_curves(w, fit, points, n_line, "tau_r_over_g_fit", kw), "--", 0.9)]
        else:
            styles = [(_curves(w, fit, points, n_line, "tau_r_over_g_fit", kw), "-", 1.2)]
        if many:
            # one scatter and one line collection per style instead of an artist per point and curve
            from matplotlib.collections import LineCollection

            ax.scatter(np.concatenate([t for _, t, _ in points]) * 1e3, np.concatenate([u for _, _, u in points]),
                       s=9, marker=".", linewidths=1.0, edgecolors="face",   # as plot(".", ms=3)
                       c=np.repeat(np.asarray(colors), [len(t) for _, t, _ in points], axis=0))
            for curves, ls, lw in styles:
                if curves is not None:
                    segs = [np.column_stack([np.linspace(t.min(), t.max(), n_line) * 1e3, cu])
                            for (_, t, _), cu in zip(points, curves)]
                    ax.add_collection(LineCollection(segs, colors=colors, linewidths=lw,
                                                     linestyles="-" if ls == "-" else "--"))
            ax.autoscale_view()
        else:
            for j, (x, t, u) in enumerate(points):
                ax.plot(t * 1e3, u, ".", color=colors[j], ms=3, label=f"x = {x * 1e3:.3g} mm")
                tt = np.linspace(t.min(), t.max(), n_line)
                for curves, ls, lw in styles:
                    if curves is not None:
                        ax.plot(tt * 1e3, curves[j], ls, color=colors[j], lw=lw)
        # fewer ticks: each tick is an artist, and twelve panels draw many
        ax.xaxis.set_major_locator(MaxNLocator(5))
        if many:
            xs = [p[0] for p in points]
            ax.text(0.98, 0.04, f"{len(points)} points, x = {min(xs) * 1e3:.3g}–{max(xs) * 1e3:.3g} mm\n"
                                "(colour: dark → light with x)",
                    transform=ax.transAxes, ha="right", va="bottom", fontsize=6,
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.8", alpha=0.85))
        fmt = lambda v: f"{v:.3g}" if _finite(v) else "–"  # noqa: E731
        if w.get("tau_source") == "force":
            head = (f"τr/G force {fmt(w.get('tau_r_over_g_force'))} (RMSE {fmt(w.get('slip_profile_rmse'))} Δx), "
                    f"fit {fmt(w.get('tau_r_over_g_fit'))}")
        else:
            head = f"τr/G fit {fmt(w.get('tau_r_over_g_fit'))}, RMSE {fmt(w.get('slip_profile_rmse'))} Δx"
        ax.set_title(f"wave {wid} ({w.get('branch', '?')}): {head}", fontsize=8, y=1.0)
        ax.set_xlabel("t (ms)")
        ax.set_ylim(-0.15, 1.2)
        ax.yaxis.set_major_locator(FixedLocator([0.0, 0.25, 0.5, 0.75, 1.0]))
        if ax.get_subplotspec().is_first_col():
            ax.set_ylabel("u_x / Δx")
        else:
            ax.tick_params(labelleft=False)
        if not many and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, loc="lower right")
    for ax in axes[n:]:
        ax.axis("off")
    extra = f" (first {_MAX_SLIP_PANELS} of {len(ids)} waves)" if len(ids) > _MAX_SLIP_PANELS else ""
    _suptitle(fig, "Slip profiles: observed (dots) vs theory (lines: at the force trace's τr/G when given, dashed: "
                   f"free fit; else the fit){extra}")
    return fig


# ----------------------------------------------------------------------------- force
def figure_force_trace(trace, waves: pd.DataFrame, *, shear_modulus_pa: float | None,
                       contact_area_m2: float | None) -> Figure:
    """Shear force against time with the wave events shaded and each stick-phase mean marked."""
    fig = Figure(figsize=(9.0, 3.8), dpi=DPI)
    if trace is None:
        return _message(fig, "No shear-force trace was given.")
    ax = _grid(fig, 1, 1, left=0.8, right=0.2, bottom=0.55, top=0.35)[0, 0]
    norm = (shear_modulus_pa * contact_area_m2) if (shear_modulus_pa and contact_area_m2) else None
    y = trace.force_n / norm if norm else trace.force_n
    ax.plot(trace.time_s, y, color="k", lw=0.9)
    if len(waves) and {"t_first_s", "t_last_s"}.issubset(waves.columns):
        prev = trace.time_s[0]
        for _, w in waves.sort_values("t_first_s").iterrows():
            color = _BRANCH_COLOR.get(w.get("branch"), "gray")
            ax.axvspan(w["t_first_s"], max(w["t_last_s"], w["t_first_s"]), color=color, alpha=0.35, lw=0)
            ax.text(w["t_first_s"], 0.98, f" {w.get('wave_id')}{w.get('branch', '')}",
                    transform=ax.get_xaxis_transform(), fontsize=8, va="top", color="k")
            tf = w.get("tau_r_over_g_force")
            if isinstance(tf, float) and math.isfinite(tf) and norm:
                # stick-phase mean: τ/G = F/(G A)
                sign = 1.0 if np.nanmean(trace.force_n) >= 0 else -1.0
                ax.hlines(sign * tf, max(prev, trace.time_s[0]), w["t_first_s"], colors=color, linestyles=":",
                          lw=2.5, zorder=3)
            prev = max(prev, w["t_last_s"])
    ax.set_xlabel("t (s)")
    ax.set_ylabel("F / (G A)" if norm else "F (N)")
    ax.set_title("Shear force; wave events shaded (+ blue, − orange), stick-phase means dotted", fontsize=10, y=1.0)
    return fig
