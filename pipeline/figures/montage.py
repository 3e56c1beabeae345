"""The montage: a few frames while the first wave crosses the view, contact and detached
zone outlined."""
from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ._layout import DPI, frame_times, grid, suptitle
from .images import bin_mean
from .spacetime_diagrams import band_segments

__all__ = ["figure_montage", "outline", "draw"]

def _montage_frames(n_frames: int, width: int, waves: pd.DataFrame, bands: pd.DataFrame | None,
                    times: np.ndarray, n: int = 4) -> tuple[list[int], str]:
    """Frames while the first wave crosses the middle of the view (from its fitted band)."""
    if len(waves) and {"frame_first", "frame_last"}.issubset(waves.columns):
        w = waves.iloc[0]
        f0, f1 = int(w["frame_first"]), int(w["frame_last"])
        f0, f1 = max(0, f0), min(n_frames - 1, max(f0, f1))
        seg = [s_ for name in ("centre", "P2", "P1", "P3") for s_ in band_segments(bands, name, -1)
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


def outline(ax, mask: np.ndarray, color: str, lw: float = 0.9) -> None:
    """Draw the 0.5 level of a boolean mask (pixel-centre coordinates, as ``ax.contour``
    would) as one line collection: only the lines are kept, not the contour's float64 grids.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> ax = Figure().add_subplot()
    >>> mask = np.zeros((6, 6), bool); mask[2:4, 2:4] = True
    >>> outline(ax, mask, "red"); len(ax.collections[0].get_segments())
    1
    """
    import contourpy
    from matplotlib.collections import LineCollection

    gen = contourpy.contour_generator(z=np.asarray(mask, np.float64), line_type=contourpy.LineType.Separate)
    lines = [seg for seg in gen.lines(0.5) if len(seg) > 1]
    if lines:
        ax.add_collection(LineCollection(lines, colors=color, linewidths=lw), autolim=False)


def figure_montage(rec, m, waves: pd.DataFrame, *, pixel_size_m: float | None = None, n: int = 4) -> Figure:
    """A few frames during the first wave, contact (cyan) and detached zone (red) outlined.

    ``m`` is the :class:`pipeline.measure.Measurement` (its ``bands`` place the
    frames, its ``mask_model`` gives the outlines).

    Frames are shown binned to about the panel's pixels (mean of k x k blocks);
    the outlines are traced on the full-resolution masks.
    """
    h, w = rec.shape[1], rec.shape[2]
    times = frame_times(rec)
    frames, what = _montage_frames(len(rec), w, waves, getattr(m, "bands", None), times, n)
    ncol = len(frames)
    panel_w = min(4.2, 12.8 / ncol)
    fig = Figure(figsize=(panel_w * ncol, panel_w * h / w + 0.9), dpi=DPI)
    axes = grid(fig, 1, ncol, left=0.04, right=0.04, bottom=0.3, top=0.62, wgap=0.08)[0]
    k = max(1, int(w // (panel_w * DPI)))   # image pixels per displayed pixel
    mask_model = getattr(m, "mask_model", None)
    for ax, f in zip(axes, frames):
        raw = np.asarray(rec[f])
        img = bin_mean(raw, k)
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
                    outline(ax, mask, color)
        ax.set_title(f"frame {f}, t = {1e3 * times[f]:.3g} ms", fontsize=9, y=1.0)
        ax.set_xticks([])
        ax.set_yticks([])
    if pixel_size_m:
        axes[0].set_xlabel(f"{w} × {h} px, pixel = {pixel_size_m * 1e6:.3g} µm", fontsize=8)
    suptitle(fig, f"Frames during {what} — contact outlined cyan, detached zone red")
    return fig


def draw(result: Any) -> Figure:
    """The montage of an analysis result (the registry's draw function)."""
    return figure_montage(result.recording, result.measurement, result.waves,
                          pixel_size_m=result.parameters.get("pixel_size_m"))
