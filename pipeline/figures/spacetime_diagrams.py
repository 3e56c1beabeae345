"""The space–time diagrams P1–P3 with the fitted bands and the particles' traces.

Each diagram is drawn from a copy reduced block by block to about the axes'
pixels (:func:`pipeline.figures.images.decimate_image`): its size and time do
not grow with the recording.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ._layout import DPI, frame_times, grid, message, suptitle
from .images import decimate_image

__all__ = ["figure_spacetime", "spacetime_shows_traces", "band_segments", "band_time_at", "TRACES_CAPTION", "draw"]

#: added to the space-time caption when the figure draws marker traces
TRACES_CAPTION = (" Marker/dirt particle traces are yellow dashed: each steps by the unit slip Δx when a "
                  "wave's band passes it.")

def band_segments(bands: pd.DataFrame | None, line_name: str, line_index: int,
                   pixel_size_m: float | None = None) -> list[tuple[float, float, float, float, Any]]:
    """Fitted band centre lines for one space-time line: (x0_m, t0_s, x1_m, t1_s, wave_id).

    Understands ``x0_px, v_px_s, t_ref_s, t_first_s, t_last_s`` (pipeline.measure:
    ``x = x0 + v (t − t_ref)`` in pixels) and the same in metres.

    Examples
    --------
    >>> b = pd.DataFrame({"line": ["P1"], "wave_id": [0], "x0_px": [10.0], "v_px_s": [100.0], "t_ref_s": [0.0],
    ...                   "t_first_s": [0.0], "t_last_s": [0.1]})
    >>> [tuple(round(v, 9) for v in s) for s in band_segments(b, "P1", 0, 1e-6)]
    [(1.05e-05, 0.0, 2.05e-05, 0.1, 0)]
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


def band_time_at(segs, wave_id, x_m: float) -> float | None:
    """Time (s) at which the band of ``wave_id`` passes ``x_m`` on a line, or None.

    Examples
    --------
    >>> round(band_time_at([(0.0, 0.0, 1e-5, 0.1, 0)], 0, 5e-6), 9)
    0.05
    """
    for x0, t0, x1, t1, wid in segs:
        if wid == wave_id and x1 != x0:
            return t0 + (x_m - x0) * (t1 - t0) / (x1 - x0)
    return None


def _traces(near: pd.DataFrame, segs, t: np.ndarray, px: float, scale: float) -> list[np.ndarray]:
    """Each particle's positions as a polyline (x in the axes' unit, t in ms); a particle seen
    only before and after a wave steps where the wave's band passes it."""
    traces = []
    for _, tr in near.groupby("track_id", sort=True):
        tr = tr.sort_values("frame")
        fr = tr["frame"].to_numpy(int).clip(0, len(t) - 1)
        xs = (tr["x_px"].to_numpy(float) + 0.5) * px * scale
        ts = t[fr] * 1e3
        if len(tr) == 2:
            # before/after positions of a particle: a step when the wave's band passes it
            wid = tr["wave_id"].iloc[0] if "wave_id" in tr else None
            t_step = band_time_at(segs, wid, xs.mean() / scale)
            t_step = 1e3 * t_step if t_step is not None and ts[0] < 1e3 * t_step < ts[1] else ts.mean()
            xs = np.array([xs[0], xs[0], xs[1], xs[1]])
            ts = np.array([ts[0], t_step, t_step, ts[1]])
        traces.append(np.column_stack([xs, ts]))
    return traces


def figure_spacetime(m, waves: pd.DataFrame, *, pixel_size_m: float | None, frame_times_s: np.ndarray,
                     sliding_sign: int = 1) -> Figure:
    """Space-time diagrams of the lines P1-P3 with the fitted bands (red dashed) and marker traces (yellow).

    Examples
    --------
    >>> import types
    >>> fig = figure_spacetime(types.SimpleNamespace(lines=[]), pd.DataFrame(), pixel_size_m=None,
    ...                        frame_times_s=np.arange(3))
    >>> fig.axes[0].texts[0].get_text()
    'No space–time diagram was computed.'
    """
    from matplotlib.collections import LineCollection

    lines = list(getattr(m, "lines", None) or [])
    fig = Figure(figsize=(4.2 * max(len(lines), 1), 5.2), dpi=DPI)
    if not lines:
        return message(fig, "No space–time diagram was computed.")
    left, right, bottom, top, wgap = 0.7, 0.2, 0.55, 0.6, 0.55
    axes = grid(fig, 1, len(lines), left=left, right=right, bottom=bottom, top=top, wgap=wgap)[0]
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
        for x0, t0, x1, t1, wid in band_segments(bands, getattr(st, "name", f"P{i + 1}"), i, pixel_size_m):
            ax.plot([x0 * scale, x1 * scale], [t0 * 1e3, t1 * 1e3], "r--", lw=1.4)
            ax.text(0.5 * (x0 + x1) * scale, 0.5 * (t0 + t1) * 1e3, f" wave {wid} ", color="red", fontsize=7,
                    va="bottom", ha="center", clip_on=True,
                    bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.7))
        near = _tracks_near(tracks, st)
        if near is not None:
            segs = band_segments(bands, getattr(st, "name", f"P{i + 1}"), i, pixel_size_m)
            traces = _traces(near, segs, t, px, scale)
            if traces:   # one collection: drawn as separate dashed lines would be, at a fraction of the cost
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
    suptitle(fig, f"Space–time diagrams (V0 {arrow}); fitted bands red dashed{traced}")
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


def draw(result: Any) -> Figure:
    """The space–time diagrams of an analysis result (the registry's draw function)."""
    p = result.parameters
    return figure_spacetime(result.measurement, result.waves, pixel_size_m=p.get("pixel_size_m"),
                            frame_times_s=frame_times(result.recording), sliding_sign=p.get("sliding_sign", 1))


def caption_extra(result: Any) -> str:
    """What the caption adds for this result: the traces, when drawn."""
    return TRACES_CAPTION if spacetime_shows_traces(getattr(result, "measurement", None)) else ""
