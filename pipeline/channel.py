"""The channel: where contact normally is, and how its edges are found.

The :class:`Channel` is a straight strip along x between two fitted edge lines.
:func:`find_channel` locates it in the normalised sample frames of the mask
model (:func:`pipeline.masks.build_mask_model`): per column the rows in contact
in most frames (:func:`longest_runs`), their two edges to sub-pixel precision on
the median normalised frame (:func:`edge_crossings`, walked on a
:class:`MedianFrame` computed only where the walk reads it), and a robust line
through each edge (:func:`pipeline._stats.robust_line`).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ._stats import median_frames, robust_line
from .errors import AnalysisError

__all__ = ["Channel", "MedianFrame", "edge_crossings", "find_channel", "longest_runs"]


@dataclass
class Channel:
    """Where contact normally is: a straight strip along x between two fitted edges.

    Attributes
    ----------
    top_a, top_b, bottom_a, bottom_b : float
        The edges as lines ``row = a + b * x`` (x the column index, rows increase downwards).
    width : int
        Image width in pixels (the channel spans every column).
    height : int
        Image height in pixels.
    """

    top_a: float
    top_b: float
    bottom_a: float
    bottom_b: float
    width: int
    height: int
    edge_rms_px: float = float("nan")

    @property
    def slope(self) -> float:
        """Mean slope d(row)/dx of the two edges (the strip's tilt)."""
        return 0.5 * (self.top_b + self.bottom_b)

    @property
    def tilt_deg(self) -> float:
        """The strip's tilt in degrees (positive: the edges go down to the right)."""
        return float(np.degrees(np.arctan(self.slope)))

    @property
    def cos_tilt(self) -> float:
        """cos(tilt): a width across the strip is ``cos_tilt`` times its extent in rows."""
        return float(1.0 / np.sqrt(1.0 + self.slope ** 2))

    @property
    def width_px(self) -> float:
        """Width of the strip perpendicular to its axis, in pixels."""
        xm = 0.5 * (self.width - 1)
        return float((self.bottom(xm) - self.top(xm)) * self.cos_tilt)

    def top(self, x=None) -> np.ndarray:
        """Row (float) of the top edge at columns ``x`` (default: every column)."""
        x = np.arange(self.width, dtype=float) if x is None else np.asarray(x, float)
        return self.top_a + self.top_b * x

    def bottom(self, x=None) -> np.ndarray:
        """Row (float) of the bottom edge at columns ``x`` (default: every column)."""
        x = np.arange(self.width, dtype=float) if x is None else np.asarray(x, float)
        return self.bottom_a + self.bottom_b * x

    def line_rows(self, fraction: float, x=None) -> np.ndarray:
        """Row (float) of the line at ``fraction`` of the channel width, per column."""
        return self.top(x) + fraction * (self.bottom(x) - self.top(x))

    def row_range(self, margin: int = 2) -> tuple[int, int]:
        """Rows ``r0:r1`` that contain the channel (plus a margin), clipped to the image."""
        r0 = int(np.floor(min(self.top(0.0), self.top(self.width - 1.0)))) - margin
        r1 = int(np.ceil(max(self.bottom(0.0), self.bottom(self.width - 1.0)))) + 1 + margin
        return max(r0, 0), min(r1, self.height)

    def weights(self, r0: int, r1: int, f0: float = 0.0, f1: float = 1.0) -> np.ndarray:
        """(r1 - r0, width) float32 weights in [0, 1]: the part of each pixel between
        the lines at fractions ``f0`` and ``f1`` of the width (partial pixels at the ends)."""
        lo = self.line_rows(f0)[None, :]
        hi = self.line_rows(f1)[None, :]
        r = np.arange(r0, r1, dtype=float)[:, None]
        # overlap of pixel [r - 0.5, r + 0.5] with [lo, hi]
        w = np.clip(np.minimum(r + 0.5, hi) - np.maximum(r - 0.5, lo), 0.0, 1.0)
        return w.astype(np.float32)

    def band_weights(self, r0: int, r1: int, fraction: float, line_width_px: float) -> np.ndarray:
        """Weights of a line of ``line_width_px`` centred at ``fraction`` of the width."""
        c = self.line_rows(fraction)[None, :]
        half = 0.5 * max(line_width_px, 1.0)
        r = np.arange(r0, r1, dtype=float)[:, None]
        w = np.clip(np.minimum(r + 0.5, c + half) - np.maximum(r - 0.5, c - half), 0.0, 1.0)
        return w.astype(np.float32)

    def mask(self) -> np.ndarray:
        """(height, width) bool: pixels whose centre lies inside the channel."""
        r = np.arange(self.height, dtype=float)[:, None]
        return (r >= self.top()[None, :]) & (r <= self.bottom()[None, :])

    def as_dict(self) -> dict:
        """The edges and derived geometry as plain floats (for summary.json)."""
        return {"top_a": self.top_a, "top_b": self.top_b, "bottom_a": self.bottom_a,
                "bottom_b": self.bottom_b, "tilt_deg": self.tilt_deg, "width_px": self.width_px,
                "edge_rms_px": self.edge_rms_px}


# --------------------------------------------------------------------------- finding the edges
def longest_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The longest run of True in every row of a 2-D bool array.

    Parameters
    ----------
    mask : ndarray (n, L) of bool

    Returns
    -------
    starts, stops : ndarray (n,) of intp
        Row ``i``'s run is ``mask[i, starts[i]:stops[i]]``; ties go to the first run,
        rows without True get (0, 0).

    Examples
    --------
    >>> import numpy as np
    >>> s, e = longest_runs(np.array([[0, 1, 1, 0, 1], [0, 0, 0, 0, 0], [1, 0, 1, 1, 1]], bool))
    >>> s.tolist(), e.tolist()
    ([1, 0, 2], [3, 0, 5])
    """
    m = np.asarray(mask, bool)
    n, L = m.shape
    padded = np.zeros((n, L + 2), np.int8)
    padded[:, 1:-1] = m
    d = np.diff(padded, axis=1)
    sr, sc = np.nonzero(d == 1)        # row-major: grouped by row, in order along it
    _, ec = np.nonzero(d == -1)
    starts = np.zeros(n, np.intp)
    stops = np.zeros(n, np.intp)
    if sr.size:
        length = ec - sc
        order = np.lexsort((sc, -length, sr))       # per row: longest first, then leftmost
        rows, first = np.unique(sr[order], return_index=True)
        starts[rows] = sc[order][first]
        stops[rows] = ec[order][first]
    return starts, stops


class MedianFrame:
    """The per-pixel median of a list of frames, computed on demand in blocks of rows.

    The channel edges only read the median normalised frame near the edges of
    the contact run of each column: a few blocks of rows, not the whole image.

    Parameters
    ----------
    frames : list of ndarray (h, w)
    block : int
        Rows computed at a time.

    Examples
    --------
    >>> import numpy as np
    >>> frames = [np.full((40, 8), v, np.float32) for v in (1.0, 5.0, 2.0)]
    >>> med = MedianFrame(frames)
    >>> med.at(np.array([0, 39]), np.array([3, 7])).tolist(), int(med.done.sum())
    ([2.0, 2.0], 2)
    """

    def __init__(self, frames: list, block: int = 16):
        self.frames, self.block = frames, block
        self.h = frames[0].shape[0]
        self.out = np.empty(frames[0].shape, np.float32)
        self.done = np.zeros(-(-self.h // block), bool)

    def _ensure(self, b: int) -> None:
        if not self.done[b]:
            r0, r1 = b * self.block, min((b + 1) * self.block, self.h)
            self.out[r0:r1] = median_frames([f[r0:r1] for f in self.frames], block=self.block)
            self.done[b] = True

    def at(self, r: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The median at pixels ``(r[i], x[i])`` (their blocks of rows computed first)."""
        for b in np.unique(r // self.block):
            self._ensure(int(b))
        return self.out[r, x]


def edge_crossings(med: MedianFrame, cols: np.ndarray, start: np.ndarray, step: int,
                   level: float) -> np.ndarray:
    """Sub-pixel rows where columns of ``med`` fall below ``level``.

    Column ``cols[i]`` is walked from row ``start[i]`` by ``step`` (-1 up, +1 down)
    while the next row is at or above ``level``; the crossing is interpolated
    linearly between the last row above and the first below (the last row when
    the walk reaches the border). All columns step together, one vectorised read
    of the median per step, in float32 as the median.

    Parameters
    ----------
    med : MedianFrame
    cols, start : ndarray (n,) of int
    step : {-1, +1}
    level : float

    Returns
    -------
    ndarray (n,) of float64

    Examples
    --------
    >>> import numpy as np
    >>> col = np.array([0, 0, 0.5, 1, 1, 1, 0.25, 0], np.float32)[:, None]
    >>> med = MedianFrame([col])
    >>> edge_crossings(med, np.array([0]), np.array([4]), -1, 0.5).tolist()
    [2.0]
    >>> edge_crossings(med, np.array([0]), np.array([4]), +1, 0.5).tolist()
    [5.666666507720947]
    """
    cols = np.asarray(cols)
    n = med.h

    def at(r, i):
        return med.at(r, cols[i])

    i = np.asarray(start, np.int64).copy()
    walk = np.arange(i.size)
    while walk.size:        # the columns still walking: one more step where still above level
        nxt = i[walk] + step
        inside = (nxt >= 0) & (nxt < n)
        walk, nxt = walk[inside], nxt[inside]
        go = at(nxt, walk) >= level       # (float32 against a Python float)
        walk = walk[go]
        i[walk] = nxt[go]
    out = i.astype(np.float64)               # the walk reached the border: its last row
    j = i + step
    ok = np.flatnonzero((j >= 0) & (j < n))
    a, b = at(i[ok], ok), at(j[ok], ok)
    diff = a != b
    frac = np.full(ok.size, 0.5, np.float32)
    frac[diff] = (a[diff] - level) / (a[diff] - b[diff])
    out[ok] = i[ok].astype(np.float32) + np.float32(step) * np.clip(frac, np.float32(0.0), np.float32(1.0))
    return out


# --------------------------------------------------------------------------- the channel of a recording
def find_channel(norm: list, thr: float, valid: np.ndarray, *, where: str) -> Channel:
    """The channel of a recording from its normalised sample frames.

    Per column, the longest run of rows in contact (``n > thr``) in at least half
    of the frames; its two ends to sub-pixel precision on the median normalised
    frame; a robust straight line through each edge.

    Parameters
    ----------
    norm : list of ndarray (h, w), float32
        Normalised sample frames (~1 on contact, ~0 off contact).
    thr : float
        The contact threshold on the normalised scale.
    valid : ndarray (h, w) of bool
        Pixels that are image (not a burnt-in timestamp).
    where : str
        Names the recording in error messages.

    Returns
    -------
    Channel

    Raises
    ------
    AnalysisError
        No light band along x in most columns, a band along y, a band without
        edges (it fills the height), edges tilted by more than 15 degrees, or a
        band narrower than 4 pixels.

    Examples
    --------
    >>> import numpy as np
    >>> n = np.zeros((40, 64), np.float32); n[12:28] = 1.0
    >>> ch = find_channel([n] * 3, 0.5, np.ones((40, 64), bool), where="demo")
    >>> round(ch.width_px, 3), round(ch.tilt_deg, 3)
    (16.0, 0.0)
    """
    h, w = valid.shape
    count = np.zeros((h, w), np.uint16)
    for nj in norm:
        count += nj > thr
    pc = (count >= 0.5 * len(norm)) & valid
    del count
    pc = cv2.morphologyEx(pc.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)
    col_s, col_e = longest_runs(pc.T)
    run_len = (col_e - col_s).astype(float)
    # edges of every column with a run of at least 3 rows (all columns walk at once)
    med = MedianFrame(norm)     # the median normalised frame, where the edges need it
    tops = np.full(w, np.nan)
    bots = np.full(w, np.nan)
    has = run_len >= 3
    sel = np.flatnonzero(has & (col_s > 0))
    if sel.size:
        tops[sel] = edge_crossings(med, sel, col_s[sel], -1, thr)
    sel = np.flatnonzero(has & (col_e < h))
    if sel.size:
        bots[sel] = edge_crossings(med, sel, col_e[sel] - 1, +1, thr)
    del med
    _refuse_no_band_along_x(pc, run_len, where)
    return _fit_edges(tops, bots, h, where)


def _refuse_no_band_along_x(pc: np.ndarray, run_len: np.ndarray, where: str) -> None:
    """AnalysisError unless most columns have a contact run and few span the height."""
    h = pc.shape[0]
    good = run_len >= 3
    row_s, row_e = longest_runs(pc)
    row_runs = row_e - row_s
    full_cols = (run_len >= 0.95 * h).mean()
    if good.mean() < 0.5 or full_cols > 0.3:
        # is it a band along y instead (light columns spanning the whole height)?
        if (row_runs >= 3).mean() > 0.5 and good.mean() < 0.9:
            raise AnalysisError(where, "contact strip is not along x: the light band runs along the "
                                       "image rows (y); rotate the recording so the strip runs along x.")
        raise AnalysisError(where, "no contact strip found: looked for a light band along x "
                                   "(rows in contact in most sampled frames, in most columns) "
                                   f"and found one in only {100 * good.mean():.0f}% of the columns.")


def _fit_edges(tops: np.ndarray, bots: np.ndarray, h: int, where: str) -> Channel:
    """The channel through the edge rows of every column (NaN: no edge there)."""
    w = tops.size
    xs = np.arange(w, dtype=float)
    if np.isfinite(tops).sum() < 0.3 * w or np.isfinite(bots).sum() < 0.3 * w:
        raise AnalysisError(where, "no contact strip found: looked for a light band along x with a "
                                   "dark background above and below it, but the band fills the "
                                   "image height (no edges).")
    ta, tb, trms = robust_line(xs, tops)
    ba, bb, brms = robust_line(xs, bots)
    slope = 0.5 * (tb + bb)
    if abs(np.degrees(np.arctan(slope))) > 15:
        raise AnalysisError(where, f"contact strip is not along x: its edges are tilted by "
                                   f"{np.degrees(np.arctan(slope)):.0f} degrees (at most 15 supported).")
    ch = Channel(ta, tb, ba, bb, width=w, height=h, edge_rms_px=float(np.nanmean([trms, brms])))
    if ch.width_px < 4:
        raise AnalysisError(where, "no contact strip found: the light band along x is narrower "
                                   "than 4 pixels.")
    return ch
