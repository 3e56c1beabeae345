"""Contact mask, channel and detached zone, with one threshold per recording.

The camera sees the adhesive contact as a light strip along x on a dark
background; a detachment wave is a dark zone moving inside the strip. The image
is ``I = g(t) * L(x, y) * R(x, y)``: a slowly flickering LED gain ``g(t)``, a
smooth vignetting field ``L`` and the reflectance ``R`` (contact light,
non-contact dark). :func:`build_mask_model` estimates, from a sample of frames
spread over the recording,

* the smooth *contact level* ``C(x, y)`` and *background level* ``B(x, y)``
  (low-order polynomial surfaces fitted to the contact and non-contact pixels of
  the temporal median frame), so that ``n = (I / g - B) / (C - B)`` is ~1 on
  contact and ~0 off contact whatever the vignetting;
* the per-frame gain ``g`` (median ratio of the frame to the median frame on
  contact pixels), which removes flicker;
* one threshold on ``n`` (Otsu on the sampled, smoothed, normalised frames);
* the :class:`Channel`: per column the rows in contact in most sampled frames,
  whose two edges are fitted as straight lines (tilt, width).

The detached zone of a frame is then the non-contact part of the channel.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ._stats import mad, median_1d, median_frames, otsu_threshold, robust_line
from .errors import AnalysisError

__all__ = ["Channel", "MaskModel", "build_mask_model", "median_1d", "otsu_threshold", "sample_indices"]


# --------------------------------------------------------------------------- helpers
def sample_indices(n_frames: int, n_samples: int = 40) -> np.ndarray:
    """Frame indices spread evenly over the recording (first and last included)."""
    n_samples = int(max(1, min(n_frames, n_samples)))
    return np.unique(np.round(np.linspace(0, n_frames - 1, n_samples)).astype(int))


def smooth(img: np.ndarray, sigma_y: float, sigma_x: float) -> np.ndarray:
    """Gaussian smoothing of a 2-D float32 image (OpenCV: fast, releases the GIL)."""
    img = np.ascontiguousarray(img, dtype=np.float32)
    if sigma_x <= 0 and sigma_y <= 0:
        return img
    kx = 2 * int(np.ceil(3 * max(sigma_x, 0.3))) + 1
    ky = 2 * int(np.ceil(3 * max(sigma_y, 0.3))) + 1
    return cv2.GaussianBlur(img, (kx, ky), sigmaX=max(sigma_x, 1e-3), sigmaY=max(sigma_y, 1e-3),
                            borderType=cv2.BORDER_REFLECT)


def _poly_basis(x: np.ndarray, y: np.ndarray, deg_x: int, deg_y: int) -> np.ndarray:
    cols = [x ** i * y ** j for i in range(deg_x + 1) for j in range(deg_y + 1)]
    return np.stack(cols, axis=-1)


def _fit_surface(img: np.ndarray, select: np.ndarray, deg_x: int = 4, deg_y: int = 2,
                 max_points: int = 12000) -> np.ndarray | None:
    """Robust least-squares polynomial surface through ``img[select]`` (None if too few)."""
    h, w = img.shape
    ys, xs = np.nonzero(select)
    if ys.size < 50:
        return None
    if ys.size > max_points:
        keep = np.random.default_rng(0).choice(ys.size, max_points, replace=False)
        ys, xs = ys[keep], xs[keep]
    xn = 2.0 * xs / max(w - 1, 1) - 1.0
    yn = 2.0 * ys / max(h - 1, 1) - 1.0
    A = _poly_basis(xn, yn, deg_x, deg_y)
    z = img[ys, xs].astype(np.float64)
    ok = np.ones(z.size, bool)
    coef = None
    for _ in range(3):  # reject texture / dirt outliers (3 MAD) and refit
        # normal equations with einsum: a 15 x 15 solve, no multi-threaded BLAS call
        Ak = A[ok]
        ata = np.einsum("ni,nj->ij", Ak, Ak) + 1e-9 * np.eye(A.shape[1])
        coef = np.linalg.solve(ata, np.einsum("ni,n->i", Ak, z[ok]))
        r = z - A @ coef
        sigma = mad(r[ok]) + 1e-3 * abs(float(median_1d(z))) + 1e-9
        ok = np.abs(r) < 3 * sigma
        if ok.sum() < A.shape[1] * 3:
            break
    return _eval_surface(coef, h, w, deg_x, deg_y)


def _eval_surface(coef: np.ndarray, h: int, w: int, deg_x: int, deg_y: int) -> np.ndarray:
    """The polynomial surface on the (h, w) pixel grid, as float32.

    ``sum_ij c_ij x^i y^j = sum_j y^j P_j(x)``: a sum of deg_y + 1 outer products of
    a column and a row (the (h, w, terms) basis is never formed).
    """
    xg = 2.0 * np.arange(w) / max(w - 1, 1) - 1.0
    yg = 2.0 * np.arange(h) / max(h - 1, 1) - 1.0
    c = np.asarray(coef, float).reshape(deg_x + 1, deg_y + 1)      # basis order: i outer, j inner
    px = np.stack([xg ** i for i in range(deg_x + 1)])              # (deg_x + 1, w)
    rows = c.T @ px                                                  # (deg_y + 1, w): P_j(x)
    out = np.multiply.outer(yg ** 0, rows[0])
    for j in range(1, deg_y + 1):
        out += np.multiply.outer(yg ** j, rows[j])
    return out.astype(np.float32)


def _longest_run(col: np.ndarray) -> tuple[int, int]:
    """(start, stop) of the longest run of True in a 1-D bool array ((0, 0) if none)."""
    if not col.any():
        return 0, 0
    d = np.diff(np.concatenate([[0], col.astype(np.int8), [0]]))
    starts = np.nonzero(d == 1)[0]
    stops = np.nonzero(d == -1)[0]
    k = int(np.argmax(stops - starts))
    return int(starts[k]), int(stops[k])


def _longest_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_longest_run` of every row of a 2-D bool array: (starts, stops), vectorised.

    Ties go to the first run, as with ``np.argmax``; rows without True get (0, 0).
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


def _crossing(profile: np.ndarray, i_inside: int, step: int, level: float) -> float:
    """Sub-pixel position where ``profile`` falls below ``level`` walking from ``i_inside``."""
    n = profile.size
    i = i_inside
    while 0 <= i + step < n and profile[i + step] >= level:
        i += step
    j = i + step
    if not 0 <= j < n:
        return float(i)
    a, b = profile[i], profile[j]
    frac = (a - level) / (a - b) if a != b else 0.5
    return float(i + step * np.clip(frac, 0.0, 1.0))


class _LazyMedian:
    """``median_frames(frames)`` computed on demand, in blocks of rows.

    The channel edges only look at the median normalised frame near the edges of
    the contact run of each column: a few blocks of rows, not the whole image.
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

    def rows(self, r: int) -> np.ndarray:
        self._ensure(r // self.block)
        return self.out[r]

    def at(self, r: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The median at pixels ``(r[i], x[i])`` (their blocks of rows computed first)."""
        for b in np.unique(r // self.block):
            self._ensure(int(b))
        return self.out[r, x]

    def column(self, x: int) -> "_LazyColumn":
        return _LazyColumn(self, x)


class _Columns:
    """Columns ``cols`` of a :class:`_LazyMedian`, renumbered 0, 1, ... (for :func:`_crossings`)."""

    def __init__(self, med: _LazyMedian, cols: np.ndarray):
        self.med, self.cols, self.h = med, np.asarray(cols), med.h

    def at(self, r: np.ndarray, x: np.ndarray) -> np.ndarray:
        return self.med.at(r, self.cols[x])


class _LazyColumn:
    """Column ``x`` of a :class:`_LazyMedian`, indexable like a 1-D array (for ``_crossing``)."""

    def __init__(self, med: _LazyMedian, x: int):
        self.med, self.x, self.size = med, x, med.h

    def __getitem__(self, r: int):
        return self.med.rows(int(r))[self.x]


def _crossings(med, start: np.ndarray, step: int, level: float) -> np.ndarray:
    """:func:`_crossing` of many columns at once: column ``x`` of ``med`` (a
    :class:`_Columns`: ``h`` rows, ``at(rows, cols)``) walked from row ``start[x]``, with
    the same float32 arithmetic, hence the same numbers, as the scalar walk.

    All columns step together, one vectorised read of the median per step, instead of a
    Python loop over columns and rows (~2000 walks per mask model).
    """
    n = med.h
    i = np.asarray(start, np.int64).copy()
    walk = np.arange(i.size)
    while walk.size:        # the columns still walking: one more step where still above level
        nxt = i[walk] + step
        inside = (nxt >= 0) & (nxt < n)
        walk, nxt = walk[inside], nxt[inside]
        go = med.at(nxt, walk) >= level       # (float32 against a Python float, as the scalar walk)
        walk = walk[go]
        i[walk] = nxt[go]
    out = i.astype(np.float64)               # the walk reached the border: its last row
    j = i + step
    ok = np.flatnonzero((j >= 0) & (j < n))
    a, b = med.at(i[ok], ok), med.at(j[ok], ok)
    diff = a != b
    frac = np.full(ok.size, 0.5, np.float32)
    frac[diff] = (a[diff] - level) / (a[diff] - b[diff])
    # i + step * clip(frac) in float32, as the scalar walk's numpy scalars
    out[ok] = i[ok].astype(np.float32) + np.float32(step) * np.clip(frac, np.float32(0.0), np.float32(1.0))
    return out


# --------------------------------------------------------------------------- channel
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
        return float(np.degrees(np.arctan(self.slope)))

    @property
    def cos_tilt(self) -> float:
        return float(1.0 / np.sqrt(1.0 + self.slope ** 2))

    @property
    def width_px(self) -> float:
        """Width of the strip perpendicular to its axis, in pixels."""
        xm = 0.5 * (self.width - 1)
        return float((self.bottom(xm) - self.top(xm)) * self.cos_tilt)

    def top(self, x=None) -> np.ndarray:
        x = np.arange(self.width, dtype=float) if x is None else np.asarray(x, float)
        return self.top_a + self.top_b * x

    def bottom(self, x=None) -> np.ndarray:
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
        return {"top_a": self.top_a, "top_b": self.top_b, "bottom_a": self.bottom_a,
                "bottom_b": self.bottom_b, "tilt_deg": self.tilt_deg, "width_px": self.width_px,
                "edge_rms_px": self.edge_rms_px}


# --------------------------------------------------------------------------- mask model
@dataclass
class MaskModel:
    """Per-recording model of the image: illumination, threshold and channel.

    Use :meth:`normalize` (float image ~1 on contact, ~0 off contact),
    :meth:`contact` and :meth:`detached` on any frame of the recording.
    """

    contact_level: np.ndarray      # C(x, y), float32 (h, w)
    background_level: np.ndarray   # B(x, y), float32 (h, w)
    reference: np.ndarray          # temporal median of the sampled frames, float32 (h, w)
    threshold: float               # on the normalised scale
    channel: Channel
    valid_mask: np.ndarray         # (h, w) bool
    sigma_px: tuple[float, float] = (2.0, 1.0)   # smoothing (rows, columns) before thresholding
    contrast: float = float("nan")  # median C - B in counts
    noise: float = float("nan")     # per-pixel noise in counts (robust estimate)
    _gain_sel: np.ndarray = field(default=None, repr=False)
    _gain_cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        if self._gain_sel is None:
            ref_n = (self.reference - self.background_level) / self._span()
            sel = (ref_n > 0.75) & self.valid_mask & self.channel.mask()
            # a fixed, spread subsample of the contact pixels is plenty for a median gain
            idx = np.flatnonzero(sel)
            if idx.size > 4000:
                idx = idx[:: idx.size // 4000]
                sel = np.zeros(sel.shape, bool)
                sel.ravel()[idx] = True
            self._gain_sel = sel

    def _span(self, r0: int = 0, r1: int | None = None) -> np.ndarray:
        return np.maximum(self.contact_level[r0:r1] - self.background_level[r0:r1], 1e-6)

    # -- per frame -------------------------------------------------------------------
    def _gain_pixels(self, r0: int, r1: int):
        """Flat indices (within rows r0:r1) of the gain pixels and their reference,
        background and span values, computed once per band of rows."""
        key = (r0, r1)
        got = self._gain_cache.get(key)
        if got is None:
            sel = self._gain_sel[r0:r1]
            if sel.sum() < 20:
                sel = self.valid_mask[r0:r1]
            idx = np.flatnonzero(sel)
            got = (idx, np.maximum(self.reference[r0:r1].ravel()[idx], 1e-6),
                   self.background_level[r0:r1].ravel()[idx], self._span(r0, r1).ravel()[idx])
            self._gain_cache[key] = got
        return got

    def gain(self, frame: np.ndarray, r0: int = 0, presmoothed: bool = False) -> float:
        """Flicker gain of a frame (or of rows ``r0:r0+len(frame)`` of one).

        The median ratio of the (smoothed) frame to the median frame on a fixed
        subsample of contact pixels, then again on those still in contact in this
        frame. Only those pixels are read (their indices are computed once per
        band of rows), so this costs little more than the smoothing.
        """
        r1 = r0 + frame.shape[0]
        idx, ref_sel, b_sel, span_sel = self._gain_pixels(r0, r1)
        f = frame if presmoothed else smooth(frame, *self.sigma_px)
        fs = np.asarray(f).reshape(-1)[idx]
        ratio = fs / ref_sel
        g = float(median_1d(ratio))
        # second pass: only pixels still in contact in this frame (a wide dark zone
        # would otherwise pull the median down)
        n = (fs / max(g, 1e-6) - b_sel) / span_sel
        keep = n > self.threshold + 0.15
        if np.count_nonzero(keep) >= 20:
            g = float(median_1d(ratio[keep]))
        return g if np.isfinite(g) and g > 0 else 1.0

    def normalize(self, frame: np.ndarray, r0: int = 0, smoothed: bool = True,
                  gain: float | None = None, return_gain: bool = False):
        """Normalised float32 image: ~1 on contact, ~0 off contact (flicker removed).

        ``frame`` may be a horizontal slab of rows starting at ``r0``. Invalid
        (timestamp) pixels are set to 1 so they never count as detached.
        """
        r1 = r0 + frame.shape[0]
        f = smooth(frame, *self.sigma_px) if smoothed else np.asarray(frame, np.float32)
        g = self.gain(f, r0, presmoothed=True) if gain is None else gain
        n = (f / g - self.background_level[r0:r1]) / self._span(r0, r1)
        valid = self.valid_mask[r0:r1]
        if not valid.all():
            n = np.where(valid, n, 1.0)
        n = n.astype(np.float32, copy=False)
        return (n, g) if return_gain else n

    def contact(self, frame: np.ndarray) -> np.ndarray:
        """(h, w) bool: adhesive contact (light) in this frame; False on invalid pixels."""
        return (self.normalize(frame) > self.threshold) & self.valid_mask

    def detached(self, frame: np.ndarray) -> np.ndarray:
        """(h, w) bool: detached zone = non-contact pixels inside the channel."""
        n = self.normalize(frame)
        return (n <= self.threshold) & self.channel.mask() & self.valid_mask


def _map(fn, items, workers: int) -> list:
    """``[fn(x) for x in items]``, on ``workers`` threads when > 1 (numpy/OpenCV release the GIL)."""
    items = list(items)
    if workers is None or workers <= 1 or len(items) < 2:
        return [fn(x) for x in items]
    import concurrent.futures as cf
    with cf.ThreadPoolExecutor(max_workers=int(workers)) as ex:
        return list(ex.map(fn, items))


def build_mask_model(rec, n_samples: int = 40, sigma_px: tuple[float, float] = (2.0, 1.0),
                     where: str | None = None, workers: int = 1) -> MaskModel:
    """Estimate illumination, threshold and channel from frames spread over ``rec``.

    Parameters
    ----------
    rec : Recording-like
        Anything with ``len()``, ``shape``, ``__getitem__`` (frame index) and
        optionally ``valid_mask``.
    n_samples : int
        Number of frames sampled (evenly spread over the recording).
    sigma_px : (float, float)
        Gaussian smoothing (rows, columns) applied before thresholding, against noise.
    where : str, optional
        Name used in error messages (the recording's path).
    workers : int
        Threads reading, smoothing and normalising the sample frames and computing
        the median frame (the result does not depend on it).

    Raises
    ------
    AnalysisError
        When there is no light strip along x, or the strip is not along x.

    Notes
    -----
    Reads ``n_samples`` whole frames (the strip has to be found first). Memory is
    about ``n_samples`` normalised float32 frames (the raw ones, kept in their
    stored dtype, are dropped one by one as they are normalised): ~90 MB for 40
    frames of 1024 x 512. The temporal medians use a selection network
    (:func:`pipeline._stats.median_frames`, the same values as ``np.median``); Otsu's threshold is taken
    on every third valid pixel of each sampled frame, thinned to ~1e6 values on
    large frames.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.measure import ArrayRecording
    >>> rng = np.random.default_rng(0)
    >>> img = np.full((5, 40, 64), 200.0); img[:, 12:28] = 2000
    >>> img = (img + rng.normal(0, 60, img.shape)).astype(np.uint16)
    >>> rec = ArrayRecording(img, pixel_size_m=2.8e-6, frame_interval_s=1e-3)
    >>> mm = build_mask_model(rec)
    >>> abs(mm.channel.width_px - 16) < 1.0, abs(mm.channel.tilt_deg) < 0.5
    (True, True)
    """
    where = where or str(getattr(rec, "path", None) or "recording")
    n_frames, h, w = (int(s) for s in rec.shape)
    valid = np.asarray(getattr(rec, "valid_mask", None) if getattr(rec, "valid_mask", None) is not None
                       else np.ones((h, w), bool), bool)
    idx = sample_indices(n_frames, n_samples)
    # the sample frames as a list of (h, w) arrays in their stored dtype: half the memory
    # of float32 for uint16 data, and each one is dropped as soon as it is normalised
    frames = _map(lambda i: np.asarray(rec[int(i)]), idx, workers)
    if any(f.dtype.kind not in "ui" or f.dtype.itemsize > 2 for f in frames):
        frames = [np.asarray(f, np.float32) for f in frames]
    # invalid pixels (PCO timestamp) -> neighbour column median of the frame, so they
    # neither look like contact nor like background
    if not valid.all():
        frames = [np.asarray(f, np.float32) for f in frames]
        for f in frames:
            f[~valid] = median_1d(f[valid])
    k_s = len(frames)
    if workers and workers > 1:      # the median frame in bands of rows, one per thread
        bands = np.array_split(np.arange(h), min(int(workers) * 4, max(1, h // 16)))
        parts = _map(lambda rr: median_frames([f[rr[0]:rr[-1] + 1] for f in frames]), [b for b in bands if b.size],
                     workers)
        ref = np.concatenate(parts, axis=0)
    else:
        ref = median_frames(frames)
    ref_s = smooth(ref, 3.0, 3.0)

    # ---- pass 1: per-column normalisation (handles vignetting along x) -> rough classes
    # (percentiles along the contiguous axis of the transposed image: the same values)
    ref_sT = np.ascontiguousarray(ref_s.T)
    lo = np.percentile(ref_sT, 5, axis=1)
    hi = np.percentile(ref_sT, 95, axis=1)
    del ref_sT
    k = max(3, (w // 8) | 1)
    lo = cv2.blur(lo.astype(np.float32)[None, :], (k, 1), borderType=cv2.BORDER_REFLECT).ravel()
    hi = cv2.blur(hi.astype(np.float32)[None, :], (k, 1), borderType=cv2.BORDER_REFLECT).ravel()
    span = hi - lo
    mid = np.asarray(frames[k_s // 2], np.float32)
    noise = float(mad(np.diff(mid, axis=1), centre=0)) / np.sqrt(2)
    del mid
    min_span = max(3.0 * noise / np.sqrt(50), 1e-3)
    if not np.isfinite(span).all() or np.median(span) < min_span or np.median(span) <= 0:
        # no contrast down the columns: is there a light band across them (a strip along y)?
        row_span = np.percentile(ref_s, 95, axis=1) - np.percentile(ref_s, 5, axis=1)
        if np.isfinite(row_span).all() and np.median(row_span) >= max(min_span, 5.0 * noise):
            raise AnalysisError(where, "contact strip is not along x: the light band runs along the "
                                       "image columns (y); rotate the recording so the strip runs along x.")
        raise AnalysisError(where, "no contact strip found: looked for a light band along x "
                                   "brighter than the dark background, but the image has no contrast "
                                   "(too dark or uniform).")
    n1 = (ref_s - lo[None, :]) / np.maximum(span[None, :], 1e-6)
    t1 = otsu_threshold(n1[valid])
    cls1 = (n1 > t1) & valid
    # drop the soft strip edges (and the smoothing's leakage) before fitting levels
    ker = np.ones((7, 7), np.uint8)
    contact_core = cv2.erode(cls1.astype(np.uint8), ker).astype(bool)
    if contact_core.sum() < 50:
        contact_core = cv2.erode(cls1.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    back_core = cv2.erode((~cls1 & valid).astype(np.uint8), np.ones((11, 11), np.uint8)).astype(bool)
    if back_core.sum() < 50:
        back_core = cv2.erode((~cls1 & valid).astype(np.uint8), ker).astype(bool)

    # ---- pass 2: smooth surfaces C (contact level) and B (background level), fitted to the
    # (lightly smoothed) median frame; the contact band is narrow in y: low y-degree there
    ref_fit = smooth(ref, 1.0, 1.0)
    band_rows = float(np.median(cls1.sum(axis=0)))
    C = _fit_surface(ref_fit, contact_core, deg_x=4, deg_y=2 if band_rows > 0.4 * h else 1)
    B = _fit_surface(ref_fit, back_core, deg_x=4, deg_y=2)
    if C is None:
        raise AnalysisError(where, "no contact strip found: looked for a light band along x "
                                   "and found almost no light pixels.")
    if B is None:  # no background visible: assume a dark level from the low tail
        B = np.full((h, w), float(np.percentile(ref_s[valid], 1)), np.float32)
    C = np.maximum(C, B + 0.05 * max(float(np.median(span)), 1e-3)).astype(np.float32)
    contrast = float(np.median((C - B)[contact_core])) if contact_core.any() else float("nan")

    # ---- threshold: Otsu on normalised, smoothed, flicker-corrected sample frames
    sel = contact_core.copy()
    idx = np.flatnonzero(sel)
    if idx.size > 4000:
        idx = idx[:: idx.size // 4000]
    ref_sel = np.maximum(ref.ravel()[idx], 1e-6)
    span_cb = C - B
    # Otsu sample: every third valid pixel of each frame, thinned further on big frames
    # (at most ~1e6 values in all: the histogram's shape does not need more)
    vidx = np.flatnonzero(valid)
    step = max(3, int(np.ceil(k_s * vidx.size / 1_000_000)))
    vidx = vidx[::step]
    sample = np.empty((k_s, vidx.size), np.float32)

    def normalise(j):
        fs = smooth(frames[j], *sigma_px)
        frames[j] = None            # the raw sample frame is not needed any more (memory)
        g = float(np.median(fs.ravel()[idx] / ref_sel)) if idx.size else 1.0
        # n = (fs / g - B) / (C - B), in place
        np.divide(fs, g, out=fs)
        np.subtract(fs, B, out=fs)
        np.divide(fs, span_cb, out=fs)
        sample[j] = fs.ravel()[vidx]
        return fs

    norm = _map(normalise, range(k_s), workers)
    del frames
    thr = otsu_threshold(sample)
    del sample
    if not np.isfinite(thr) or not 0.25 <= thr <= 0.75:
        thr = 0.5

    # ---- channel: per column the rows in contact in most sampled frames
    count = np.zeros((h, w), np.uint16)
    for nj in norm:
        count += nj > thr
    pc = (count >= 0.5 * k_s) & valid
    del count
    pc = cv2.morphologyEx(pc.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)
    n_ref = _LazyMedian(norm)     # the median normalised frame, where the edges need it
    tops = np.full(w, np.nan)
    bots = np.full(w, np.nan)
    col_s, col_e = _longest_runs(pc.T)
    run_len = (col_e - col_s).astype(float)
    # edges of every column with a run of at least 3 rows (all columns walk at once)
    has = run_len >= 3
    sel = np.flatnonzero(has & (col_s > 0))
    if sel.size:
        tops[sel] = _crossings(_Columns(n_ref, sel), col_s[sel], -1, thr)
    sel = np.flatnonzero(has & (col_e < h))
    if sel.size:
        bots[sel] = _crossings(_Columns(n_ref, sel), col_e[sel] - 1, +1, thr)
    good = run_len >= 3
    # is it a band along y instead (light columns spanning the whole height)?
    del norm, n_ref
    row_s, row_e = _longest_runs(pc)
    row_runs = row_e - row_s
    full_cols = (run_len >= 0.95 * h).mean()
    if good.mean() < 0.5 or full_cols > 0.3:
        if (row_runs >= 3).mean() > 0.5 and good.mean() < 0.9:
            raise AnalysisError(where, "contact strip is not along x: the light band runs along the "
                                       "image rows (y); rotate the recording so the strip runs along x.")
        raise AnalysisError(where, "no contact strip found: looked for a light band along x "
                                   "(rows in contact in most sampled frames, in most columns) "
                                   f"and found one in only {100 * good.mean():.0f}% of the columns.")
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
    return MaskModel(contact_level=C, background_level=B.astype(np.float32), reference=ref,
                     threshold=float(thr), channel=ch, valid_mask=valid, sigma_px=tuple(sigma_px),
                     contrast=contrast, noise=noise)
