"""Detachment-wave detection in space–time diagrams, and their signed speed with a standard error.

A wave is a dark zone moving along the strip. Its speed ranges over two decades
and more (0.07 to ~200 px per frame), so bands of fast waves are *not*
connected in space–time. The method therefore works per frame and then links:

1. per frame, the *segments* of the channel-wide darkness profile (columns
   darker than a noise-scaled level), with sub-pixel leading/trailing edges at
   half the segment's peak (linear interpolation of the profile);
2. segments are linked across frames into tracks, predicting each track's
   position with its current velocity (any jump for the second point);
3. a track is a wave only if it is dark enough, seen in >= 3 frames, travels
   coherently (consistent velocity, travel of several pixels);
4. its centre, leading and trailing edges are fitted against the exact frame
   times by a robust (soft-L1) straight line, on the channel and on each line
   P1–P3; the speed is the channel centre's slope (motion blur widens the zone
   symmetrically and leaves the centre), its standard error combines the fit's
   error (inflated for autocorrelated residuals, with a per-point floor for
   pixel quantisation) with the spread between edges and lines.

Cost and memory: the diagrams are read by blocks of rows (float16/32/64 inputs,
float32 working precision); the baseline-corrected and smoothed diagrams are
never made whole (only the median-filtered frame difference of the channel, one
float32 copy, during the fast pass), the line diagrams' rows are derived when a
candidate needs them, and the noise levels use at most :data:`NOISE_MAX_PAIRS`
frame pairs. The kernels (running median, Gaussian smoothing, column
percentiles, the soft-L1 line fit, the segment finder) give the values of the
straightforward scipy/numpy implementations (tests/test_waves_fast.py). The plain and
the difference passes run side by side on two forked processes (on threads where
processes are not available), with the results of one pass after the other
(tests/test_waves_processes.py).
"""
from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass, field

import numpy as np
import cv2
from scipy.ndimage import gaussian_filter1d, median_filter
from scipy.special import stdtrit

from .parallel import processes_available

__all__ = ["Segment", "WaveTrack", "LineFit", "find_segments", "find_segments_block", "link_segments", "fit_line",
           "detect_waves", "pair_xcorr_speed", "windowed_centroid_fit", "baseline_correct", "piecewise_baseline_correct",
           "noise_level", "smooth_x", "running_median_x", "column_percentile"]


@dataclass
class Segment:
    frame: int
    t: float
    lead_lo: float    # sub-pixel left edge (NaN if it touches the view's left border)
    lead_hi: float    # sub-pixel right edge (NaN if it touches the right border)
    x_mass: float     # darkness-weighted centroid (always defined)
    peak: float
    mass: float       # integrated darkness (px)
    x_run: float = float("nan")   # centroid over the whole run (coarse profile)
    run_touches: bool = False     # the run reaches the view's border


@dataclass
class LineFit:
    """Robust straight-line fit x = x0 + v (t - t_ref)."""

    v: float
    x0: float
    t_ref: float
    se_v: float
    n: int
    resid_scale: float
    rho1: float

    def x(self, t):
        return self.x0 + self.v * (np.asarray(t, float) - self.t_ref)

    def t_at(self, x):
        return self.t_ref + (np.asarray(x, float) - self.x0) / self.v if self.v else np.nan


@dataclass
class WaveTrack:
    segments: list[Segment] = field(default_factory=list)
    fits: dict = field(default_factory=dict)   # name -> LineFit
    v_px_s: float = float("nan")
    se_v_px_s: float = float("nan")
    width_px: float = float("nan")
    width_int_px: float = float("nan")
    line_depth: np.ndarray | None = None
    source: str = "diagram"       # or "difference" (found in the frame-to-frame difference)
    use_run: bool = False         # also fit the centroid of the whole run (fast pass)
    v_xcorr_px_s: float = float("nan")   # frame-to-frame shift speed (fast pass check)
    se_xcorr_px_s: float = float("nan")
    v_windowed_px_s: float = float("nan")   # windowed smear centroid speed (fast pass)

    @property
    def frames(self) -> np.ndarray:
        return np.array([s.frame for s in self.segments], int)

    @property
    def times(self) -> np.ndarray:
        return np.array([s.t for s in self.segments], float)


# --------------------------------------------------------------------------- preprocessing
#: tuning switches (module level, documented in docs/analysis.md)
BASELINE_Q = 25.0
PIECEWISE_BASELINE = True
EDGE_SCALE_BY_RUN = False


def baseline_correct(diagram: np.ndarray, q: float | None = None) -> np.ndarray:
    """Subtract a per-column temporal baseline: a low percentile, i.e. the contact state
    (waves and their wakes are dark excursions above it; static dark things vanish)."""
    base = np.percentile(diagram, BASELINE_Q if q is None else q, axis=0)
    out = np.empty(np.shape(diagram), np.float32)
    # in blocks of rows: the float64 difference is never made at full size (memory),
    # the values are those of the whole-array expression
    for a in range(0, out.shape[0], 1024):
        out[a:a + 1024] = diagram[a:a + 1024] - base[None, :]
    return out


def piecewise_baseline_correct(diagram: np.ndarray, times: np.ndarray, laws, q: float | None = None) -> np.ndarray:
    """Baseline per column *between wave passages*.

    The interface sticks between waves, so each column's contact state is
    constant between two passages, but it changes at each passage (particles
    and texture have slipped by Δx). ``laws`` are (x0, v, t_ref, half_width, t_lo, t_hi)
    of the waves found; frames while a zone covers the column are excluded and
    get the mean of the baselines before and after. Each baseline is the ``q``-th
    percentile (linear interpolation, as ``np.percentile``) of its stick interval;
    an interval of fewer than 3 frames takes its neighbours' mean.

    Examples
    --------
    >>> d = np.zeros((30, 3), np.float32); d[16:, 1] = 0.5     # column 1 darkens at frame 16
    >>> out = piecewise_baseline_correct(d, np.arange(30.0), [(0.0, 1.0, 15.0, 0.5, -np.inf, np.inf)])
    >>> float(abs(out[20:, 1]).max()), float(abs(out[:14]).max())   # no step left on either side
    (0.0, 0.0)
    """
    q = BASELINE_Q if q is None else q
    n, w = diagram.shape
    xs = np.arange(w, dtype=float)
    fr = np.arange(n)[:, None]
    covered = np.zeros((n, w), bool)
    seg = np.zeros((n, w), np.int32)        # stick interval index: passages already over
    n_cuts = 0
    for x0, v, t_ref, hw, t_lo, t_hi in laws:
        if v == 0:
            continue
        ta = t_ref + (xs - hw * np.sign(v) - x0) / v
        tb = t_ref + (xs + hw * np.sign(v) - x0) / v
        a, b = np.minimum(ta, tb), np.maximum(ta, tb)
        ok = (b >= t_lo) & (a <= t_hi)       # the wave was there (it may have entered mid-view)
        i0 = np.where(ok, np.searchsorted(times, a), n)
        i1 = np.where(ok, np.searchsorted(times, b, side="right"), n)
        covered |= (fr >= i0[None, :]) & (fr < i1[None, :])
        seg += (fr >= i1[None, :])
        n_cuts += 1
    d = np.asarray(diagram, np.float32)
    if n_cuts == 0:
        return d - column_percentile(d, q)[None, :]
    K = n_cuts + 1
    key = (np.arange(w)[None, :] * K + seg)[~covered]
    vals = d[~covered].astype(np.float64)
    # one sort for all the groups: by group, then by value within it
    lo_v, hi_v = float(vals.min()), float(vals.max())
    order = np.argsort(key + 0.999 * (vals - lo_v) / (hi_v - lo_v + 1e-12), kind="stable")
    sv = vals[order]
    counts = np.bincount(key, minlength=w * K)
    starts = np.cumsum(counts) - counts
    pos = q / 100.0 * np.maximum(counts - 1, 0)
    j = np.floor(pos).astype(np.int64)
    frac = pos - j
    i_lo = np.minimum(starts + j, sv.size - 1)
    i_hi = np.minimum(starts + np.minimum(j + 1, np.maximum(counts - 1, 0)), sv.size - 1)
    base = np.where(counts >= 3, sv[i_lo] * (1 - frac) + sv[i_hi] * frac, np.nan).reshape(w, K)
    # empty stick intervals: the mean of their neighbours, else of the column
    left = np.concatenate([np.full((w, 1), np.nan), base[:, :-1]], axis=1)
    right = np.concatenate([base[:, 1:], np.full((w, 1), np.nan)], axis=1)
    def nanmean(a, axis):          # np.nanmean without its warning on all-NaN slices
        ok = np.isfinite(a)
        cnt = ok.sum(axis=axis)
        return np.where(cnt > 0, np.where(ok, a, 0.0).sum(axis=axis) / np.maximum(cnt, 1), np.nan)

    nb = nanmean(np.stack([left, right]), 0)
    col = nanmean(base, 1)
    col = np.where(np.isfinite(col), col, column_percentile(d, q))
    base = np.where(np.isfinite(base), base, np.where(np.isfinite(nb), nb, col[:, None]))
    cols = np.arange(w)[None, :]
    b_seg = base[cols, seg]
    b_next = base[cols, np.minimum(seg + 1, K - 1)]
    return (d - np.where(covered, 0.5 * (b_seg + b_next), b_seg)).astype(np.float32)


def noise_level(diagram: np.ndarray) -> float:
    """Robust noise of a space–time diagram (MAD of the frame-to-frame differences / sqrt 2)."""
    diagram = np.asarray(diagram)
    if diagram.dtype == np.float16:
        diagram = diagram.astype(np.float32)
    if diagram.shape[0] < 2 or diagram.size == 0:
        return float(1.4826 * np.median(np.abs(diagram - np.median(diagram))))
    return _mad_destroy(np.diff(diagram, axis=0).ravel()) / np.sqrt(2)


def _median_destroy(a: np.ndarray) -> float:
    """Median of a 1-D array, reordering it in place (``np.median``'s value, one partition)."""
    n = a.size
    h = n // 2
    a.partition(h)
    if np.isnan(a[h:].max()):
        return float("nan")     # NaNs are sorted last: np.median would give NaN
    hi = float(a[h])
    return hi if n % 2 else 0.5 * (float(a[:h].max()) + hi)


def _mad_destroy(d: np.ndarray) -> float:
    """1.4826 x median absolute deviation of a 1-D array, overwriting it (no copies)."""
    med = _median_destroy(d)
    np.subtract(d, d.dtype.type(med), out=d)
    np.abs(d, out=d)
    return float(1.4826 * _median_destroy(d))


# ---- bounded-memory array helpers: diagrams are processed in blocks of rows (frames),
# float32 working precision; inputs may be float16/float32/float64.
_BLOCK = 256          # rows per block


def _f32(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32)


def _sub32(a, b) -> np.ndarray:
    """``_f32(a) - _f32(b)`` in one pass: the ufunc casts its inputs to float32 first
    (the same values), without the converted copies."""
    return np.subtract(a, b, dtype=np.float32)


@functools.lru_cache(maxsize=None)
def _gauss_kernel(sigma: float) -> np.ndarray:
    # the kernel of scipy.ndimage.gaussian_filter1d (order 0, truncate 4)
    radius = int(4.0 * float(sigma) + 0.5)
    x = np.arange(-radius, radius + 1, dtype=float)
    phi = np.exp(-0.5 / (sigma * sigma) * x * x)
    return phi / phi.sum()


_ONE = np.ones(1)


def smooth_x(a: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing along x (the last axis) with 'nearest' borders, float32.

    The values of ``scipy.ndimage.gaussian_filter1d(a, sigma, axis=-1, mode="nearest")``
    (same kernel, truncated at 4 sigma) to float32 rounding, computed by OpenCV's
    separable filter (several times faster).
    """
    a = _f32(a)
    if sigma == 0:
        return a
    k = _gauss_kernel(float(sigma))
    if a.size == 0 or k.size // 2 >= a.shape[-1]:
        return gaussian_filter1d(a, sigma, axis=-1, mode="nearest")
    if a.ndim == 1:
        return cv2.sepFilter2D(a[None, :], cv2.CV_32F, k, _ONE, borderType=cv2.BORDER_REPLICATE)[0]
    return cv2.sepFilter2D(a, cv2.CV_32F, k, _ONE, borderType=cv2.BORDER_REPLICATE)


def running_median_x(a: np.ndarray, size: int) -> np.ndarray:
    """Running median of odd ``size`` along x (the rows), 'nearest' borders, float32.

    The values of ``scipy.ndimage.median_filter(a, size=(1, size), mode="nearest")``:
    each row is edge-padded by ``size // 2`` and the padded rows are filtered as one
    1-D signal, for which scipy has a fast (sorted-window) algorithm — no window ever
    spans two rows. Done in blocks of rows (memory).
    """
    a = np.asarray(a)
    n, w = a.shape
    h = size // 2
    out = np.empty((n, w), np.float32)
    step = max(1, (1 << 18) // (w + 2 * h))
    for r0 in range(0, n, step):
        p = np.pad(_f32(a[r0:r0 + step]), ((0, 0), (h, h)), mode="edge")
        m = median_filter(p.ravel(), size=size, mode="nearest").reshape(p.shape)
        out[r0:r0 + p.shape[0]] = m[:, h:h + w]
    return out


def column_percentile(diagram: np.ndarray, q: float) -> np.ndarray:
    """``np.percentile(diagram, q, axis=0)`` (linear interpolation) in float32, by blocks
    of columns made contiguous (a strided percentile over axis 0 is several times slower)."""
    diagram = np.asarray(diagram)
    n, w = diagram.shape
    out = np.empty(w, np.float32)
    vi = q / 100.0 * (n - 1)
    lo = int(np.floor(vi))
    hi = min(lo + 1, n - 1)
    g = np.float32(vi - lo)
    step = 128
    for c0 in range(0, w, step):
        # converted first (row-contiguous runs), then transposed by OpenCV: half the
        # time of numpy's converting transposed copy (the same values: a copy)
        blk = diagram[:, c0:c0 + step].astype(np.float32)
        X = cv2.transpose(blk) if min(blk.shape) > 1 else np.ascontiguousarray(blk.T)
        X.partition(lo, axis=1)
        a = X[:, lo]
        b = X[:, lo + 1:].min(axis=1) if hi != lo else a    # the next order statistic
        d = b - a
        v = a + d * g
        if g >= 0.5:
            v = b - d * (np.float32(1) - g)
        out[c0:c0 + X.shape[0]] = v
    return out


class _Rows:
    """A diagram derived from an input one, row by row, computed in blocks on demand.

    ``kind`` "base": ``raw - base[None, :]`` (baseline-corrected darkness);
    "diff": the running median along x of the frame-to-frame difference (row 0 is 0).
    ``materialize()`` keeps the whole derived diagram (one float32 copy) when it is
    read many times.
    """

    def __init__(self, raw: np.ndarray, kind: str, base=None, median_px: int = 31):
        self.raw, self.kind, self.base, self.median_px = raw, kind, base, median_px
        self.shape = raw.shape
        self.full = None
        self._cache: dict[int, np.ndarray] = {}

    def materialize(self, out: np.ndarray | None = None):
        """Keep the whole derived diagram; in ``out`` (float32, ``self.shape``) if given,
        e.g. memory shared with the parent process (filled by blocks of rows: the same
        values as one whole block)."""
        if self.full is None:
            if out is None:
                self.full = self.block(0, self.shape[0])
            else:
                for a in range(0, self.shape[0], _BLOCK):
                    out[a:a + _BLOCK] = self.block(a, min(self.shape[0], a + _BLOCK))
                self.full = out
        return self

    def release(self):
        self.full = None

    def block(self, a: int, b: int) -> np.ndarray:
        if self.full is not None:
            return self.full[a:b]
        if self.kind == "base":
            return _sub32(self.raw[a:b], self.base[None, :])
        if self.kind == "array":
            return _f32(self.raw[a:b])
        out = np.empty((b - a, self.shape[1]), np.float32)
        for c in range(a, b, _BLOCK):       # by blocks: no whole-size difference array
            e = min(b, c + _BLOCK)
            c0 = max(c - 1, 0)
            r = _f32(self.raw[c0:e])
            d = np.empty((e - c, r.shape[1]), np.float32)
            if c == 0:
                d[0] = 0.0
                np.subtract(r[1:], r[:-1], out=d[1:])
            else:
                np.subtract(r[1:], r[:-1], out=d)
            out[c - a:e - a] = running_median_x(d, self.median_px)
        return out

    def take(self, frames) -> np.ndarray:
        frames = np.asarray(frames, int)
        if self.full is not None:
            return self.full[frames]
        if self.kind == "diff" and frames.size == 1:
            # single rows are read again and again by the speed checks: keep the last few
            j = int(frames[0])
            row = self._cache.get(j)
            if row is None:
                if len(self._cache) >= 256:
                    self._cache.pop(next(k for k in self._cache if not isinstance(k, tuple)))
                row = self._cache[j] = self._take(frames)[0]
            return row[None, :]
        return self._take(frames)

    def _take(self, frames: np.ndarray) -> np.ndarray:
        if self.kind == "base":
            return _sub32(self.raw[frames], self.base[None, :])
        if self.kind == "array":
            return _f32(self.raw[frames])
        prev = np.maximum(frames - 1, 0)
        d = _sub32(self.raw[frames], self.raw[prev])
        return running_median_x(d, self.median_px)

    def take_cols(self, frames, c0: int, c1: int) -> np.ndarray:
        """Columns c0:c1 of rows ``frames`` (the same values as ``take(frames)[:, c0:c1]``,
        reading only those columns and, for the running median, its half window beyond)."""
        frames = np.asarray(frames, int)
        n = self.shape[1]
        if self.full is not None:
            return self.full[frames, c0:c1]
        if self.kind == "base":
            return _sub32(self.raw[frames, c0:c1], self.base[None, c0:c1])
        if self.kind == "array":
            return _f32(self.raw[frames, c0:c1])
        h = self.median_px // 2
        s0, s1 = max(0, c0 - h), min(n, c1 + h)
        prev = np.maximum(frames - 1, 0)
        d = _sub32(self.raw[frames, s0:s1], self.raw[prev, s0:s1])
        return np.ascontiguousarray(running_median_x(d, self.median_px)[:, c0 - s0:c1 - s0])

    def __getitem__(self, j):
        if isinstance(j, tuple):
            return self.take([int(j[0])])[0][j[1:]]
        return self.take([int(j)])[0]


#: the detection noise levels are the MAD of frame-to-frame differences over at most
#: this many frame pairs (runs of 20 consecutive pairs evenly spread over the recording;
#: all pairs up to 1001 frames): the same estimator, its cost bounded for long recordings
NOISE_MAX_PAIRS = 1000


def _noise_of(src: _Rows, sigma: float, max_pairs: int | None = None) -> float:
    """noise_level(diagram smoothed along x at ``sigma``) over at most ``max_pairs``
    (default :data:`NOISE_MAX_PAIRS`) frame pairs: all of them for a short diagram,
    else runs of 20 consecutive pairs evenly spread. The rows read are the same at
    every scale: taken once (at most ~1000 rows) and kept with ``src``."""
    n, w = src.shape
    if n < 2:
        return noise_level(smooth_x(src.block(0, n), sigma))
    max_pairs = NOISE_MAX_PAIRS if max_pairs is None else max_pairs
    key = ("pairs", max_pairs)
    if key not in src._cache:
        if n - 1 > max_pairs:
            # runs of 20 consecutive pairs (21 rows each): half the rows of isolated
            # pairs for the same number of differences
            run = 20
            starts = np.linspace(0, n - 1 - run, max(1, max_pairs // run)).round().astype(np.int64)
            pairs = np.unique((starts[:, None] + np.arange(run)[None, :]).ravel())
            rows = np.unique(np.concatenate([pairs, pairs + 1]))
            R = src.take(rows)
        else:
            pairs = np.arange(n - 1)
            rows = np.arange(n)
            R = src.block(0, n)
        # the pairs as runs of consecutive rows of R: the row after a pair's first row
        # is its second (both are in ``rows``, which is sorted), so a run's differences
        # are one subtraction of two slices (no gathered copies)
        i0 = np.searchsorted(rows, pairs)
        cut = np.flatnonzero(np.diff(i0) != 1) + 1
        runs = [(int(r[0]), int(r[-1]) + 1) for r in np.split(i0, cut)]
        src._cache[key] = (runs, i0.size, R)
    runs, n_pairs, R = src._cache[key]
    S = np.empty(R.shape, np.float32)
    for a in range(0, R.shape[0], _BLOCK):
        S[a:a + _BLOCK] = smooth_x(R[a:a + _BLOCK], sigma)
    # d[pair] = S[second row] - S[first row], the pairs in order
    d = np.empty((n_pairs, R.shape[1]), np.float32)
    o = 0
    for a, b in runs:
        np.subtract(S[a + 1:b + 1], S[a:b], out=d[o:o + b - a])
        o += b - a
    del S
    return _mad_destroy(d.ravel()) / np.sqrt(2)


def _half_crossing(p: np.ndarray, i: int, step: int, level: float) -> float:
    n = p.size
    j = i
    while 0 <= j + step < n and p[j + step] > level:
        j += step
    k = j + step
    if not 0 <= k < n:
        return np.nan  # the zone reaches the border: this edge is outside the view
    a, b = p[j], p[k]
    frac = (a - level) / (a - b) if a != b else 0.5
    return float(j + step * np.clip(frac, 0.0, 1.0))


def find_segments(profiles, levels, frame: int, t: float, min_len: int = 2,
                  close_gap: int = 3, scales=None) -> list[Segment]:
    """Dark segments of one frame's darkness profile, found at several smoothing scales.

    Parameters
    ----------
    profiles : sequence of 1-D arrays
        The baseline-corrected darkness profile of the frame smoothed along x at
        increasing scales (a single array is accepted). Coarse scales find weak,
        wide (motion-blurred) zones; the finest scale at which a zone is clearly
        significant gives its edges (at half its peak).
    levels : sequence of float
        Detection level for each profile (a multiple of its noise).
    scales : sequence of float, optional
        The smoothing scale of each profile (px); with it, wide runs take their
        edges from a coarser profile.

    Examples
    --------
    >>> p = np.zeros(40); p[10:20] = 1.0
    >>> [(s.lead_lo, s.lead_hi) for s in find_segments(p, 0.1, frame=0, t=0.0)]
    [(9.5, 19.5)]
    """
    if isinstance(profiles, np.ndarray) and profiles.ndim == 1:
        profiles, levels = [profiles], [levels]
    P = [np.asarray(p, float)[None, :] for p in profiles]
    return find_segments_block(P, levels, [frame], [t], min_len, close_gap, scales)[0]


def find_segments_block(profiles, levels, frames, times, min_len: int = 2, close_gap: int = 3,
                        scales=None) -> list[list[Segment]]:
    """:func:`find_segments` for a block of frames at once (vectorised over the block).

    ``profiles`` is a sequence (one per smoothing scale) of 2-D arrays (frames, x);
    returns one list of segments per frame, the same as :func:`find_segments` on each
    frame's rows (``frames`` and ``times`` label the rows).
    """
    P = [np.asarray(p) for p in profiles]
    K = len(P)
    B, w = P[0].shape
    out: list[list[Segment]] = [[] for _ in range(B)]
    lv = [np.float64(x) for x in levels]      # compare in float64, as the per-frame code
    above = _above(P[0], lv[0])
    for k in range(1, K):
        above |= _above(P[k], lv[k])
    if not above.any():
        return out
    pad = np.zeros((B, w + 2), np.int8)
    pad[:, 1:-1] = above
    dd = np.diff(pad, axis=1)
    rr, ss = np.nonzero(dd == 1)          # row-major: sorted by frame, then x
    _, ee = np.nonzero(dd == -1)
    # close small gaps (zone split by noise or a wrinkle)
    merge = np.zeros(rr.size, bool)
    merge[1:] = (rr[1:] == rr[:-1]) & (ss[1:] - ee[:-1] <= close_gap)
    first = np.flatnonzero(~merge)
    last = np.r_[first[1:] - 1, rr.size - 1]
    rr, ss, ee = rr[first], ss[first], ee[last]
    keep = ee - ss >= min_len
    rr, ss, ee = rr[keep], ss[keep], ee[keep]
    if not rr.size:
        return out
    # the pixels of all runs, as one compact array per scale
    lens = ee - ss
    offs = np.zeros(lens.size, np.int64)
    np.cumsum(lens[:-1], out=offs[1:])
    npix = int(lens.sum())
    ar = np.arange(npix)
    x_off = ss - offs                  # pixel i of the compact arrays is at x = x_off[run] + i
    pix = np.repeat(rr * w + x_off, lens) + ar
    # gathered in the profiles' own precision: maxima and equality tests are exact in it
    # (the same values as in float64); float64 only where sums are made
    V = np.empty((K, npix), np.result_type(*P))                        # (K, n_pix)
    for k, p in enumerate(P):
        p = p.reshape(-1)
        if p.dtype == V.dtype:
            np.take(p, pix, out=V[k])      # no temporary
        else:
            V[k] = p[pix]
    peaks_v = np.maximum.reduceat(V, offs, axis=1)                      # (K, n_runs)
    peaks = peaks_v.astype(np.float64)
    # the edge scale: the finest at which the peak is clearly significant (>= 2 levels)
    ok = peaks >= 2.0 * np.array(lv, float)[:, None]
    if EDGE_SCALE_BY_RUN and scales is not None:
        sc = np.asarray(scales, float)
        for k in range(K - 1):
            ok[k] &= ~(sc[k + 1] <= lens / 8.0)
    sel = np.flatnonzero(ok.any(axis=0))
    if not sel.size:
        return out
    kc_all = np.argmax(ok, axis=0)
    # first position of the chosen profile's peak in each run (as np.argmax)
    vsel = V.reshape(-1)[np.repeat(kc_all * npix, lens) + ar]
    pk_v = peaks_v[kc_all, np.arange(lens.size)]
    hit = np.flatnonzero(vsel == np.repeat(pk_v, lens))
    pk_all = pk_v.astype(np.float64)
    rid = np.repeat(np.arange(lens.size), lens)[hit]
    firsts = hit[np.r_[True, rid[1:] != rid[:-1]]]
    # every run has its maximum, so ``firsts`` has one entry per run
    rr, ss, ee, kc = rr[sel], ss[sel], ee[sel], kc_all[sel]
    peak = pk_all[sel]
    ip = ss + (firsts[sel] - offs[sel])
    half = 0.5 * peak
    # half-peak crossings on the chosen profile: walk out from the peak (all runs in step)
    lo = np.empty(rr.size)
    hi = np.empty(rr.size)
    for k in np.unique(kc):
        m = kc == k
        flat = P[k].reshape(-1)
        rb = rr[m] * w
        lo[m] = _walk_half(flat, rb, ip[m], -1, half[m], w)
        hi[m] = _walk_half(flat, rb, ip[m], +1, half[m], w)
    # darkness-weighted centroids: finest profile over the half-peak span, coarsest over the run
    fa = np.where(np.isfinite(lo), np.floor(np.nan_to_num(lo)), 0).astype(np.int64)
    fb = np.where(np.isfinite(hi), np.ceil(np.nan_to_num(hi)) + 1, w).astype(np.int64)
    m0, mx0 = _span_moments(P[0], rr, fa, fb, w)
    if K == 1:
        mK, mxK = _span_moments(P[0], rr, ss, ee, w)
    else:
        # the coarsest profile over the runs: its pixels are already gathered
        vK = np.clip(V[K - 1].astype(np.float64), 0, None)
        xs = np.repeat(x_off, lens) + ar       # = pix % w (an integer division less)
        mK = np.add.reduceat(vK, offs)[sel]
        mxK = np.add.reduceat(vK * xs, offs)[sel]
    fr = [int(f) for f in frames]
    tm = [float(t) for t in times]
    # plain Python floats for the segment objects (numpy scalar access is slow)
    ipf = ip.astype(np.float64)
    xm = np.where(m0 > 0, mx0 / np.where(m0 > 0, m0, 1.0), ipf)
    xr = np.where(mK > 0, mxK / np.where(mK > 0, mK, 1.0), ipf)
    touch = (ss == 0) | (ee == w)
    for r, lo_j, hi_j, xm_j, pk_j, m_j, xr_j, tc_j in zip(rr.tolist(), lo.tolist(), hi.tolist(), xm.tolist(),
                                                          peak.tolist(), m0.tolist(), xr.tolist(), touch.tolist()):
        out[r].append(Segment(fr[r], tm[r], lo_j, hi_j, xm_j, pk_j, m_j, xr_j, tc_j))
    return out


def _above(p: np.ndarray, level: np.float64) -> np.ndarray:
    """``p > level`` compared in float64, without casting a float32 ``p`` to float64.

    For float32 values x, ``x > L`` (L float64) holds exactly when x is above the
    largest float32 not above L (no float32 lies between it and L): the same booleans
    from a float32 comparison.
    """
    if p.dtype != np.float32:
        return p > level
    with np.errstate(over="ignore"):
        t = np.float32(level)
    if float(t) > float(level):
        t = np.nextafter(t, np.float32(-np.inf))
    return p > t


def _span_moments(P: np.ndarray, rows: np.ndarray, a: np.ndarray, b: np.ndarray, w: int):
    """Sum of max(P, 0) and of x max(P, 0) over the spans P[rows, a:b] (float64)."""
    lens = b - a
    offs = np.zeros(lens.size, np.int64)
    np.cumsum(lens[:-1], out=offs[1:])
    n = int(lens.sum())
    pix = np.repeat(rows * w + a - offs, lens) + np.arange(n)
    v = np.clip(P.reshape(-1)[pix].astype(np.float64), 0, None)
    xs = pix % w
    # a zero-length span would make reduceat return its next element: none here (b > a)
    return np.add.reduceat(v, offs), np.add.reduceat(v * xs, offs)


def _walk_half(flat: np.ndarray, rowbase: np.ndarray, ip: np.ndarray, step: int,
               half: np.ndarray, w: int) -> np.ndarray:
    """Vectorised :func:`_half_crossing` for many runs: from ``ip`` walk by ``step``
    while the profile stays above ``half``; sub-pixel crossing by linear interpolation,
    NaN when the zone reaches the border."""
    j = ip.astype(np.int64).copy()
    idx = np.arange(j.size)
    while idx.size:
        jn = j[idx] + step
        inside = (jn >= 0) & (jn < w)
        idx, jn = idx[inside], jn[inside]
        go = flat[rowbase[idx] + jn].astype(np.float64) > half[idx]
        idx, jn = idx[go], jn[go]
        j[idx] = jn
    k = j + step
    res = np.full(j.size, np.nan)
    okk = (k >= 0) & (k < w)
    a = flat[rowbase[okk] + j[okk]].astype(np.float64)
    b = flat[rowbase[okk] + k[okk]].astype(np.float64)
    lvl = half[okk]
    den = a - b
    safe = np.where(den != 0, den, 1.0)
    frac = np.where(den != 0, (a - lvl) / safe, 0.5)
    res[okk] = j[okk] + step * np.clip(frac, 0.0, 1.0)
    return res


# --------------------------------------------------------------------------- fitting
@functools.lru_cache(maxsize=None)
def _t_corr(dof: int) -> float:
    """Student's t 97.5 % quantile over the normal one.

    ``scipy.special.stdtrit`` equals ``scipy.stats.t.ppf`` (bit-identical for
    1-2000 degrees of freedom) without importing scipy.stats (~0.8 s).
    """
    return float(stdtrit(dof, 0.975) / 1.959964)


def _median1(a: np.ndarray) -> float:
    """Median of a small 1-D float array (same value as ``np.median``, less overhead)."""
    s = np.sort(a)
    n = s.size
    h = n // 2
    return float(s[h]) if n % 2 else 0.5 * (float(s[h - 1]) + float(s[h]))


def _mad(r: np.ndarray) -> float:
    return 1.4826 * _median1(np.abs(r - _median1(r)))


def _soft_l1_line(tt: np.ndarray, x: np.ndarray, a: float, v: float, scale: float,
                  max_iter: int = 60) -> tuple[float, float]:
    """Minimise sum(sqrt(1 + r^2 / scale^2)), r = a + v tt - x (soft-L1 / pseudo-Huber).

    The loss is strictly convex, so the minimum is unique: damped Newton steps (closed
    form 2 x 2) from the least-squares start converge to it in a few iterations. It is
    the same minimum ``scipy.optimize.least_squares(loss="soft_l1", f_scale=scale)``
    converges to (to its tolerance), at a fraction of the cost.
    """
    inv = 1.0 / (scale * scale)
    r = a + v * tt - x
    s = np.sqrt(1.0 + r * r * inv)
    f = float(s.sum())
    span = float(np.max(np.abs(tt))) or 1.0
    for _ in range(max_iter):
        q = 1.0 / s                               # d(loss)/dr / r
        rq = r * q
        g0, g1 = float(rq.sum()), float(rq @ tt)
        h = q * q * q                             # d2(loss)/dr2
        ht = h * tt
        h00, h01, h11 = float(h.sum()), float(ht.sum()), float(ht @ tt)
        det = h00 * h11 - h01 * h01
        if not det > 0:
            break
        da = -(h11 * g0 - h01 * g1) / det
        dv = -(h00 * g1 - h01 * g0) / det
        step = 1.0
        while True:
            rn = r + step * (da + dv * tt)
            sn = np.sqrt(1.0 + rn * rn * inv)
            fn = float(sn.sum())
            if fn <= f or step < 1e-8:
                break
            step *= 0.5
        if fn > f:
            break
        a, v = a + step * da, v + step * dv
        r, s, f = rn, sn, fn
        if abs(step * da) + abs(step * dv) * span <= 1e-11 * scale:
            break
    return a, v


def fit_line(t: np.ndarray, x: np.ndarray, point_floor_px: float = 0.15) -> LineFit | None:
    """Robust (soft-L1) fit of x(t) = x0 + v (t - t_ref), with an honest standard error.

    The standard error uses the robust residual scale (at least ``point_floor_px``,
    the quantisation floor of a sub-pixel edge) and is inflated by
    ``(1 + rho) / (1 - rho)`` for a lag-1 autocorrelation ``rho`` of the residuals.

    Examples
    --------
    >>> t = np.arange(10) * 1e-3
    >>> f = fit_line(t, 5.0 + 2000.0 * t)
    >>> round(f.v, 6), f.n
    (2000.0, 10)
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    ok = np.isfinite(t + x)
    if not ok.all():
        t, x = t[ok], x[ok]
    if t.size < 3:
        return None
    if not float(t.max()) - float(t.min()) > 0:
        return None
    t_ref = float(t.mean())
    tt = t - t_ref
    # least-squares start (closed form of np.polyfit(tt, x, 1))
    tc = tt - tt.mean()
    stt = float(tc @ tc)
    v0 = float(tc @ x) / stt
    a0 = float(x.mean()) - v0 * float(tt.mean())
    r0 = x - (a0 + v0 * tt)
    scale = max(_mad(r0), point_floor_px)
    a, v = _soft_l1_line(tt, x, a0, v0, scale)
    r = x - (a + v * tt)
    s = max(_mad(r), point_floor_px)
    # robust scale can under-state with few points: use the larger of MAD and a trimmed rms
    if r.size >= 4:
        q = np.sort(np.abs(r))[: max(3, int(0.9 * r.size))]
        s = max(s, math.sqrt(float(q @ q) / q.size))
    rho = 0.0
    if r.size >= 6:
        rr = r - r.mean()
        den = float(rr @ rr)
        rho = float(rr[1:] @ rr[:-1]) / den if den > 0 else 0.0
    infl = (1 + rho) / (1 - rho) if rho > 0 else 1.0
    infl = min(infl, float(r.size))
    dof = max(r.size - 2, 1)
    dof_corr = math.sqrt(r.size / dof)
    # few points: the residual scale is itself uncertain; widen to Student's t
    se = s * dof_corr * _t_corr(dof) * math.sqrt(infl / stt)
    return LineFit(float(v), float(a), t_ref, float(se), int(r.size), float(s), rho)


# --------------------------------------------------------------------------- linking
def _track_xc(seg: Segment, width_hint: float) -> float:
    if np.isfinite(seg.lead_lo) and np.isfinite(seg.lead_hi):
        return 0.5 * (seg.lead_lo + seg.lead_hi)
    if np.isfinite(seg.lead_lo) and np.isfinite(width_hint):
        return seg.lead_lo + 0.5 * width_hint
    if np.isfinite(seg.lead_hi) and np.isfinite(width_hint):
        return seg.lead_hi - 0.5 * width_hint
    return seg.x_mass


def _seg_width(seg: Segment) -> float:
    return seg.lead_hi - seg.lead_lo if np.isfinite(seg.lead_lo) and np.isfinite(seg.lead_hi) else np.nan


def link_segments(segments_per_frame: list[list[Segment]], max_jump_px: float,
                  max_gap_frames: int = 2) -> list[WaveTrack]:
    """Link per-frame segments into tracks with a constant-velocity prediction.

    A track with one point accepts any segment overlapping it, or else the
    nearest within ``max_jump_px`` (a fast wave jumps far between frames); a
    longer track predicts its position from a line through its last points.
    """
    active: list[dict] = []
    done: list[dict] = []
    isfinite = math.isfinite
    nan = float("nan")

    insort, bisect_left = bisect.insort, bisect.bisect_left

    def push_width(tr, wv):
        # the width hint: the median of the non-NaN widths among the last 20, in plain
        # Python (np.median's overhead dominated the linking; the same value). The
        # window's values are kept sorted as it slides: one insertion and one removal
        # per new width instead of filtering and sorting the window again
        widths, ws = tr["widths"], tr["ws"]
        widths.append(wv)
        if wv == wv:
            insort(ws, wv)
        if len(widths) > 20:
            old = widths.pop(0)              # the width leaving the window (21 -> 20)
            if old == old:
                del ws[bisect_left(ws, old)]
        n = len(ws)
        if not n:
            tr["wh"] = nan
        else:
            tr["wh"] = float(ws[n // 2]) if n % 2 else float((ws[n // 2 - 1] + ws[n // 2]) / 2)

    def xc_of(c, lo, hi, xm, wh):
        # _track_xc on plain floats
        if c is not None:
            return c
        if isfinite(lo) and isfinite(wh):
            return lo + 0.5 * wh
        if isfinite(hi) and isfinite(wh):
            return hi - 0.5 * wh
        return xm

    def line_of(pts):
        # np.polyfit(tt - tt[-1], xx, 1) over the last 12 points, closed form (plain
        # floats, one pass; the times of a track increase, so the span is last - first)
        tail = pts[-12:]
        t_last = tail[-1][0]
        if not t_last - tail[0][0] > 0:
            return 0.0, tail[-1][1], t_last
        m = len(tail)
        su = sx = suu = sux = 0.0
        for tq, xq in tail:
            u = tq - t_last
            su += u
            sx += xq
            suu += u * u
            sux += u * xq
        mt = su / m
        v = (sux - mt * sx) / (suu - mt * su)
        return v, sx / m - v * mt, t_last

    def new_track(s, c, lo, hi, xm, i):
        tr = {"segs": [s], "pts": [(s.t, xm)], "widths": [], "ws": [], "last": i, "line": None}
        push_width(tr, _seg_width(s))
        return tr

    for i, segs in enumerate(segments_per_frame):
        if not segs and not active:
            continue
        still = []
        for tr in active:
            (done if i - tr["last"] > max_gap_frames + 1 else still).append(tr)
        active = still
        if not segs:
            continue
        t_i = segs[0].t
        info = []
        for s in segs:
            lo, hi = s.lead_lo, s.lead_hi
            c = 0.5 * (lo + hi) if isfinite(lo) and isfinite(hi) else None
            info.append((c, lo, hi, s.x_mass))
        # segments seen whole, sorted by centre: a predicting track looks only at those
        # near its prediction (the others cost >= 1); the rest are looked at one by one
        whole = sorted((q[0], si) for si, q in enumerate(info) if q[0] is not None)
        whole_c = [q[0] for q in whole]
        partial = [si for si, q in enumerate(info) if q[0] is None]
        cands = []
        for ti, tr in enumerate(active):
            pts = tr["pts"]
            wh = tr["wh"]
            if len(pts) >= 2:
                if tr["line"] is None:
                    tr["line"] = line_of(pts)
                v, a, t_last = tr["line"]
                dt = t_i - t_last
                pred = a + v * dt
                gate = max(4.0, 0.6 * (wh if isfinite(wh) else 4.0), 0.35 * abs(v) * dt)
                pad = gate * (1.0 + 1e-9)
                for k in range(bisect.bisect_left(whole_c, pred - pad), bisect.bisect_right(whole_c, pred + pad)):
                    c, si = whole[k]
                    cost = abs(c - pred) / gate
                    if cost < 1.0:
                        cands.append((cost, ti, si))
                for si in partial:
                    c, lo, hi, xm = info[si]
                    cost = abs(xc_of(c, lo, hi, xm, wh) - pred) / gate
                    if cost < 1.0:
                        cands.append((cost, ti, si))
            else:
                pred = pts[-1][1]
                gate = max_jump_px
                last = tr["segs"][-1]
                lo_l = last.lead_lo if isfinite(last.lead_lo) else -math.inf
                hi_l = last.lead_hi if isfinite(last.lead_hi) else math.inf
                for si, (c, lo, hi, xm) in enumerate(info):
                    cost = abs(xc_of(c, lo, hi, xm, wh) - pred) / gate
                    if lo_l - 2 <= xm <= hi_l + 2:
                        cost = min(cost, 0.01)   # overlapping: the same zone
                    if cost < 1.0:
                        cands.append((cost, ti, si))
        cands.sort()
        used_t, used_s = set(), set()
        for cost, ti, si in cands:
            if ti in used_t or si in used_s:
                continue
            used_t.add(ti)
            used_s.add(si)
            tr = active[ti]
            s = segs[si]
            c, lo, hi, xm = info[si]
            tr["segs"].append(s)
            push_width(tr, hi - lo if c is not None else nan)
            tr["pts"].append((s.t, xc_of(c, lo, hi, xm, tr["wh"])))
            tr["line"] = None
            tr["last"] = i
        for si, s in enumerate(segs):
            if si not in used_s:
                active.append(new_track(s, *info[si], i))
    done.extend(active)
    tracks = [WaveTrack(segments=tr["segs"]) for tr in done]
    tracks.sort(key=lambda tr: tr.segments[0].frame)
    return tracks


def _merge_fragments(tracks: list[WaveTrack], max_gap_frames: int = 6) -> list[WaveTrack]:
    """Join consecutive fragments of one wave (a few missed frames in between)."""
    out: list[WaveTrack] = []
    # tracks come in order of their first frame, so a track that ended more than the
    # gap before the current one can never be joined again: only the others ("live",
    # in the order of ``out``) are looked at — linear in the number of tracks, not quadratic
    live: list[WaveTrack] = []
    cache: dict[int, tuple] = {}
    for tr in sorted(tracks, key=lambda q: q.segments[0].frame):
        merged = False
        f0 = tr.segments[0].frame
        live = [q for q in live if f0 - q.segments[-1].frame <= max_gap_frames + 1]
        for prev in live:
            if prev.segments[-1].frame >= tr.segments[0].frame:
                continue
            if tr.segments[0].frame - prev.segments[-1].frame > max_gap_frames + 1:
                continue
            if len(prev.segments) < 3:
                continue
            # the fit of a fragment changes only when it grows: cached by its length
            key = len(prev.segments)
            hit = cache.get(id(prev))
            if hit is None or hit[0] != key:
                sg = prev.segments
                lo = np.array([s.lead_lo for s in sg])
                hi = np.array([s.lead_hi for s in sg])
                flo, fhi = np.isfinite(lo), np.isfinite(hi)
                both = flo & fhi
                wh = _median1((hi - lo)[both]) if both.any() else 4.0
                # _track_xc of every segment (wh is finite)
                xm = np.array([s.x_mass for s in sg])
                xc = np.where(both, 0.5 * (lo + hi), np.where(flo, lo + 0.5 * wh, np.where(fhi, hi - 0.5 * wh, xm)))
                hit = (key, wh, fit_line(prev.times, xc))
                cache[id(prev)] = hit
            _, wh, f = hit
            if f is None:
                continue
            s0 = tr.segments[0]
            if abs(f.x(s0.t) - _track_xc(s0, wh)) < max(5.0, 0.6 * wh):
                prev.segments.extend(tr.segments)
                merged = True
                break
        if not merged:
            out.append(tr)
            live.append(tr)
    return out


# --------------------------------------------------------------------------- main
def _edges_near(profile: np.ndarray, x_pred: float, half_width: float, margin: float,
                level: float) -> tuple[float, float, float]:
    """Half-peak edges of the dark zone near ``x_pred`` in a line profile (NaN if not found)."""
    n = profile.size
    a = int(max(0, np.floor(x_pred - half_width - margin)))
    b = int(min(n, np.ceil(x_pred + half_width + margin) + 1))
    if b - a < 2:
        return np.nan, np.nan, np.nan
    seg = profile[a:b]
    ip = a + int(np.argmax(seg))
    peak = float(profile[ip])
    if peak < 2 * level:
        return np.nan, np.nan, np.nan
    lo = _half_crossing(profile, ip, -1, 0.5 * peak)
    hi = _half_crossing(profile, ip, +1, 0.5 * peak)
    return lo, hi, peak


def _windows(xp: np.ndarray, half_width: float, margin: float, n: int):
    """The windows [a, b) of :func:`_edges_near` around the predicted positions ``xp``."""
    a = np.maximum(0, np.floor(xp - half_width - margin)).astype(np.int64)
    b = np.minimum(n, np.ceil(xp + half_width + margin) + 1).astype(np.int64)
    return a, b


def _window_max(R: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Per row j of ``R``: the maximum of R[j, a_j:b_j] and its first position (-inf / a_j
    for an empty window)."""
    L = int(max(1, (b - a).max(initial=1)))
    idx = a[:, None] + np.arange(L)[None, :]
    inside = idx < b[:, None]
    vals = np.where(inside, R[np.arange(R.shape[0])[:, None], np.minimum(idx, R.shape[1] - 1)], -np.inf)
    k = np.argmax(vals, axis=1)
    rows = np.arange(R.shape[0])
    return vals[rows, k].astype(np.float64), a + k


def _edges_near_rows(R: np.ndarray, xp: np.ndarray, half_width: float, margin: float,
                     level: float, c0: int = 0, n_full: int | None = None):
    """:func:`_edges_near` for every row j of ``R`` around ``xp[j]`` (vectorised).

    ``R`` may hold only the columns ``c0 : c0 + R.shape[1]`` of rows ``n_full`` wide
    (a band around the track); positions are in full-row coordinates. Returns
    (lo, hi), or None when a half-peak walk reached a band edge that is not a
    border of the row (the band was too narrow: the caller uses whole rows).
    """
    nb = R.shape[1]
    n = nb if n_full is None else n_full
    a, b = _windows(np.asarray(xp, float), half_width, margin, n)
    lo = np.full(R.shape[0], np.nan)
    hi = np.full(R.shape[0], np.nan)
    if not R.shape[0]:
        return lo, hi
    peak, ip = _window_max(R, a - c0, b - c0)
    ok = (b - a >= 2) & ~(peak < 2 * level)
    if ok.any():
        j = np.flatnonzero(ok)
        flat = np.ascontiguousarray(R).reshape(-1)
        half = 0.5 * peak[j]
        lo[j] = _walk_half(flat, j * nb, ip[j], -1, half, nb) + c0
        hi[j] = _walk_half(flat, j * nb, ip[j], +1, half, nb) + c0
        if (c0 > 0 and np.isnan(lo[j]).any()) or (c0 + nb < n and np.isnan(hi[j]).any()):
            return None
    return lo, hi


def detect_waves(darkness: np.ndarray, times_s: np.ndarray, line_darkness=(),
                 min_frames: int = 3, min_travel_px: float = 8.0, level: float | None = None,
                 max_jump_px: float | None = None,
                 scales_px=(2.0, 6.0, 16.0), threads: int = 2) -> tuple[list[WaveTrack], dict]:
    """Find the waves of a recording in its channel-wide darkness diagram.

    Parameters
    ----------
    darkness : ndarray (n_frames, width)
        Channel-wide darkness diagram (mean of 1 - normalised image).
    times_s : ndarray (n_frames,)
        Exact frame times.
    line_darkness : sequence of (name, ndarray (n_frames, width))
        Diagrams along the lines P1–P3, fitted too (their spread enters the error).
    min_frames, min_travel_px : int, float
        A band must be seen in this many frames and travel this far (coherent motion).
    level : float, optional
        Detection level on the baseline-corrected darkness; default 6 noise sigmas
        (at least 0.04).
    threads : int
        2 (default): the plain-diagram pass and the frame-difference pass run side by
        side (they are independent; the same results as ``threads=1``): on two forked
        processes where :func:`pipeline.parallel.processes_available`, else on two threads.

    Returns
    -------
    tracks : list of WaveTrack
        Accepted waves, fitted (``v_px_s`` signed along +x, ``se_v_px_s``).
    info : dict
        Detection level, noise, number of candidate tracks and why they were rejected.
    """
    n_frames, w = darkness.shape
    times_s = np.asarray(times_s, float)
    if max_jump_px is None:
        max_jump_px = 0.5 * w
    scales = [0.0] + [s for s in scales_px if s < w / 8]
    # pass 1: one baseline per column; pass 2: baselines between the passages found
    # (the corrected diagrams are made by blocks of rows from the inputs, never whole)
    fast_pass = FAST_PASS and n_frames >= 4

    def diff_pass(full=None):
        # fast waves: in the frame-to-frame difference only what became dark since the
        # previous frame remains — the moving zone, without its slowly fading wake
        # (which can be darker than a motion-blurred zone) and without static texture;
        # a running median along x removes what is narrow (particles that jumped by
        # the slip, wake patches) and keeps the wide, shallow smear of a fast zone
        Dd = _Rows(darkness, "diff", median_px=FAST_MEDIAN_PX).materialize(full)
        lines_d = [(name, _Rows(arr, "diff", median_px=FAST_MEDIAN_PX)) for name, arr in line_darkness]
        return Dd, lines_d, _detect_pass(Dd, lines_d, times_s, scales, None, min_frames, min_travel_px,
                                         max_jump_px, centroid=FAST_CENTROID)

    # the two passes are independent (own inputs and caches): they run on two forked
    # processes where possible; else the difference pass runs on a second thread while
    # the plain one runs here (little gain: most of the work holds the GIL); the same
    # results as one after the other
    def base_lines(all_levels: bool):
        out = [(name, _Rows(arr, "base", column_percentile(arr, BASELINE_Q))) for name, arr in line_darkness]
        if all_levels:
            # the lines' levels at every scale made ahead (the fits ask for most of them;
            # each is the same number whenever it is computed)
            out = [(name, _Scales(Dl, scales)) for name, Dl in out]
            for _, sc in out:
                for k in range(len(scales)):
                    sc.level(k)
        return out

    if fast_pass and threads > 1 and processes_available():
        accepted, info, Dd, lines_d, acc_d, info_d = _passes_on_processes(
            darkness, line_darkness, scales, base_lines, diff_pass,
            lambda D, lines: _detect_pass(D, lines, times_s, scales, level, min_frames, min_travel_px,
                                          max_jump_px))
    else:
        ex = fut = None
        if fast_pass and threads > 1:
            import concurrent.futures as cf
            ex = cf.ThreadPoolExecutor(max_workers=1)
            # the second thread: the plain pass's line baselines and levels (wanted only
            # once its segments are linked), then the whole difference pass
            lines = ex.submit(base_lines, True)
            fut = ex.submit(diff_pass)
        try:
            D = _Rows(darkness, "base", column_percentile(darkness, BASELINE_Q))
            if fut is None:
                lines = base_lines(False)
            accepted, info = _detect_pass(D, lines, times_s, scales, level, min_frames, min_travel_px,
                                          max_jump_px)
            del D, lines
            if fast_pass:
                Dd, lines_d, (acc_d, info_d) = fut.result() if fut is not None else diff_pass()
        finally:
            if ex is not None:
                ex.shutdown(wait=True, cancel_futures=True)
    # the waves found by either pass (a fast wave is often in both)
    found = list(accepted) + [f for f in (acc_d if fast_pass else []) if not any(_same_wave(f, a) for a in accepted)]
    if len(found) >= 2 and PIECEWISE_BASELINE:
        # pass 2: each column's contact state between the passages of the waves found.
        # A mark (particle, dirt line) the waves carry into the view stands still between
        # two passages and jumps by the slip at each: with one baseline per column it is
        # a static dark spot, and a zone passing next to it merges with it (the track
        # breaks, or joins the mark). With one wave a mark jumps once, at the passage
        # itself: the first pass's baselines hold
        laws = [_law(tr) for tr in found]
        D2 = _Rows(piecewise_baseline_correct(darkness, times_s, laws), "array")
        lines2 = [(name, _Rows(piecewise_baseline_correct(arr, times_s, laws), "array"))
                  for name, arr in line_darkness]
        acc2, info2 = _detect_pass(D2, lines2, times_s, scales, level, min_frames, min_travel_px, max_jump_px)
        info2["pass1_n"] = len(accepted)
        # the second pass's counts (candidates, rejections); the first pass's other entries
        accepted, info = _reconcile_passes(accepted, acc2), {**info, **info2}
        del D2, lines2
    if fast_pass:
        dt = float(np.median(np.diff(times_s)))
        fast = []
        for tr in acc_d:
            wd = tr.width_px if np.isfinite(tr.width_px) else 4.0
            if abs(tr.v_px_s) * dt < max(0.5 * wd, 4.0):
                # slow: the plain diagram measures it (the difference only has edges) —
                # when it found it: its segments can also be swallowed by static spots
                # (texture shifted by a large slip) and the track rejected there
                if any(_same_wave(tr, a) for a in accepted):
                    continue
            tr.source = "difference"
            fast.append(tr)
        if fast:
            keep = []
            for a in accepted:
                twin = [f for f in fast if _same_wave(f, a)]
                if twin and np.sign(twin[0].v_px_s) == np.sign(a.v_px_s) and \
                        a.se_v_px_s / abs(a.v_px_s) <= twin[0].se_v_px_s / abs(twin[0].v_px_s):
                    fast.remove(twin[0])          # the plain-diagram fit is as good: keep it
                    keep.append(a)
                elif twin or any(_in_wake(a, f, times_s, compare_mass=False) for f in fast) or \
                        any(_short_and_concurrent(a, f) for f in fast):
                    info["rejected"]["superseded by the difference diagram"] = \
                        info["rejected"].get("superseded by the difference diagram", 0) + 1
                else:
                    keep.append(a)
            accepted = keep + fast
        info["fast_pass_waves"] = len(fast)
        for tr in fast:
            if FAST_XCORR_CHECK and tr in accepted:
                _xcorr_check(tr, [Dd.full] + [r for _, r in lines_d], times_s)
        accepted = _drop_wakes(accepted, times_s, info)
        if XCORR_COMBINE_PX is not None:
            for tr in accepted:
                if tr.source == "diagram" and abs(tr.v_px_s) * dt >= XCORR_COMBINE_PX:
                    _xcorr_combine(tr, [Dd.full] + [r for _, r in lines_d], times_s)
    return accepted, info


#: on two processes, the difference child makes the plain pass's line baselines and
#: levels and hands them over (False: the plain child makes its own; the same numbers)
HANDOFF_LINES = True


def _passes_on_processes(darkness, line_darkness, scales, base_lines, diff_pass, plain_pass):
    """The plain-diagram pass and the frame-difference pass of :func:`detect_waves` on
    two forked processes (:func:`pipeline.parallel.parallel_map`).

    The passes hold the GIL most of the time (numpy calls on rows of a few kB with
    Python between them): two threads gained nothing over one, two processes run them
    side by side. The children inherit the inputs (copy-on-write); they return their
    tracks and infos (pickled), and the difference pass writes its materialized diagram
    into shared memory — the one array needed afterwards. The line diagrams of the
    difference pass are rebuilt here: their rows are derived on demand, the same values.

    Balance: the plain pass is the longer one, and it needs its lines' baselines and
    levels only once its segments are linked. The difference child makes them first and
    hands them over through shared memory; the plain child takes them if they are ready
    when it needs them, else makes them itself (the same numbers either way; it never
    waits, so the order in which the children run cannot matter).

    Returns
    -------
    accepted, info, Dd, lines_d, acc_d, info_d
        As the thread and serial paths of :func:`detect_waves` have them.
    """
    import multiprocessing as mp

    from .parallel import parallel_map, shared_empty

    w = darkness.shape[1]
    k_sc = len(scales)
    full = shared_empty(darkness.shape, np.float32)
    # per line: its baseline (float32 values, exact in float64), then its level per scale
    handoff = shared_empty((len(line_darkness), w + k_sc), np.float64)
    ready = mp.get_context("fork").Event()

    class _Lines:
        # the plain pass's ``line_src``: a "future" it resolves when it needs the lines
        ready_event = ready

        def result(self):
            if not ready.is_set():
                return base_lines(False)
            out = []
            for j, (name, arr) in enumerate(line_darkness):
                sc = _Scales(_Rows(arr, "base", handoff[j, :w].astype(np.float32)), scales)
                sc._lv = {k: float(handoff[j, w + k]) for k in range(k_sc)}
                out.append((name, sc))
            return out

    def task(i: int):
        if i == 0:
            D = _Rows(darkness, "base", column_percentile(darkness, BASELINE_Q))
            return plain_pass(D, _Lines())
        if HANDOFF_LINES:
            for j, (_, sc) in enumerate(base_lines(True)):
                handoff[j, :w] = sc.D.base
                handoff[j, w:] = [sc.level(k) for k in range(k_sc)]
            ready.set()
        return diff_pass(full)[2]

    # (parallel_map stops OpenCV's worker pool before it forks: see pipeline.parallel)
    (accepted, info), (acc_d, info_d) = parallel_map(task, 2, workers=2, processes=True)
    Dd = _Rows(darkness, "diff", median_px=FAST_MEDIAN_PX)
    Dd.full = full
    lines_d = [(name, _Rows(arr, "diff", median_px=FAST_MEDIAN_PX)) for name, arr in line_darkness]
    return accepted, info, Dd, lines_d, acc_d, info_d


def pair_xcorr_speed(diagrams, times_s: np.ndarray, frames, v_guess_px_s: float,
                     rel: float = 0.25, min_corr: float = 0.5) -> tuple[float, float, int]:
    """Speed from the shift between consecutive frames' (difference) profiles.

    A wave moving at constant speed carries everything tied to it — the
    motion-blurred zone and the wake, whose darkness depends only on the time since
    the zone passed — as a pattern ``F(x - v t)``; the shift between frames ``j`` and
    ``j + 1`` is then ``v (t[j+1] - t[j])`` whatever the blur (exposure) and the zone
    shape. Per consecutive pair, the normalised cross-correlation of the rows of
    every diagram is searched within ``rel`` of the guessed shift (sub-pixel by a
    parabola); the pair's speed is the median over the diagrams whose peak
    correlation exceeds ``min_corr``. Returns (speed, its standard error from the
    scatter between pairs, number of pairs); NaN with fewer than 3 pairs.
    """
    times_s = np.asarray(times_s, float)
    per_pair = []
    for j in frames:
        if j < 0 or j + 1 >= times_s.size:
            continue
        dtj = times_s[j + 1] - times_s[j]
        s0 = v_guess_px_s * dtj
        lo, hi = sorted((int(np.floor(s0 * (1 - rel))), int(np.ceil(s0 * (1 + rel)))))
        vals = []
        for P in diagrams:
            a, b = np.asarray(P[j], float), np.asarray(P[j + 1], float)
            n = a.size
            ss = np.arange(lo, hi + 1)
            cc = np.full(ss.size, -np.inf)
            for k, sh in enumerate(ss):
                x, y = (a[:n - sh], b[sh:]) if sh >= 0 else (a[-sh:], b[:n + sh])
                if x.size < 20:
                    continue
                x = x - x.mean()
                y = y - y.mean()
                den = np.sqrt(np.sum(x * x) * np.sum(y * y))
                if den > 0:
                    cc[k] = np.sum(x * y) / den
            k = int(np.argmax(cc))
            if k == 0 or k == ss.size - 1 or not cc[k] > min_corr:
                continue      # no interior peak: no shift measured in this diagram
            y0, y1, y2 = cc[k - 1], cc[k], cc[k + 1]
            den = y0 - 2 * y1 + y2
            off = 0.5 * (y0 - y2) / den if den < 0 else 0.0
            vals.append((ss[k] + off) / dtj)
        if vals:
            per_pair.append(float(np.median(vals)))
    if len(per_pair) < 3:
        return float("nan"), float("nan"), len(per_pair)
    vs = np.array(per_pair)
    return float(vs.mean()), float(vs.std(ddof=1) / np.sqrt(vs.size)), int(vs.size)


def _xcorr_check(tr: WaveTrack, diagrams, times_s: np.ndarray) -> None:
    """Independent check of a fast (motion-blurred) wave's speed: the frame-to-frame
    shift of the difference profiles. Few frames of a shallow smear make both the
    edge/centre fits and this estimate uncertain by more than their own statistics
    say; their disagreement enters the standard error (the estimate is unchanged)."""
    _xcorr_estimate(tr, diagrams, times_s)
    v = tr.v_xcorr_px_s
    v_fit, se_fit = tr.v_px_s, tr.se_v_px_s
    if np.isfinite(v):
        tr.se_v_px_s = float(np.hypot(se_fit, v - v_fit))
    if not FAST_WINDOWED:
        return
    # the smear's centroid in a window of the blur length that follows the fitted law
    # (iterated): every frame in view counts, and the wake and the previous smear,
    # outside the window, do not pull it
    vs, ses = [], []
    for P in diagrams:
        fl = windowed_centroid_fit(P, times_s, tr.fits["centre"], v_fit)
        if fl is not None and np.sign(fl.v) == np.sign(v_fit):
            vs.append(fl.v)
            ses.append(fl.se_v)
    if len(vs) < 2:
        return
    v_w = float(np.median(vs))
    se_w = float(np.hypot(np.median(ses), np.std(vs, ddof=1) / np.sqrt(len(vs))))
    tr.v_windowed_px_s = v_w
    est = [v_w, v_fit] + ([v] if np.isfinite(v) else [])
    # the three estimates share the frames: their scatter is an error term as a whole
    tr.v_px_s = v_w
    tr.se_v_px_s = float(np.sqrt(se_w ** 2 + np.var(est, ddof=1) + (1e-3 * v_w) ** 2))


def windowed_centroid_fit(P: np.ndarray, times_s: np.ndarray, law: LineFit, v_px_s: float,
                          n_iter: int = 4, pad_px: float = 10.0) -> LineFit | None:
    """Speed of a motion-blurred zone from the centroid of each frame's (difference)
    profile in a window of the blur length (``|v| dt`` + 2 ``pad_px``) that follows
    the law; the window is re-centred on the centroid (a few mean-shift steps) and the
    law refitted, ``n_iter`` times. Frames whose window leaves the view are not used."""
    times_s = np.asarray(times_s, float)
    n = P.shape[1]
    dt = float(np.median(np.diff(times_s)))
    vv, x0, t_ref = float(v_px_s), float(law.x(law.t_ref)), law.t_ref
    fl = None
    for _ in range(n_iter):
        half = 0.5 * abs(vv) * dt + pad_px
        ts, xs = [], []
        for j in range(1, times_s.size):
            c = x0 + vv * (times_s[j] - t_ref)
            if c - half < 0 or c + half > n - 1:
                continue
            for _ in range(5):
                a, b = int(np.floor(c - half)), int(np.ceil(c + half)) + 1
                seg = np.clip(np.asarray(P[j, a:b], float), 0, None)
                if seg.sum() <= 0:
                    break
                c = float(np.sum(seg * np.arange(a, b)) / seg.sum())
                c = min(max(c, half), n - 1 - half)
            ts.append(times_s[j])
            xs.append(c)
        f_new = fit_line(np.array(ts), np.array(xs)) if len(ts) >= 3 else None
        if f_new is None:
            break
        fl = f_new
        vv, x0 = fl.v, float(fl.x(t_ref))
    return fl


def _xcorr_combine(tr: WaveTrack, diagrams, times_s: np.ndarray) -> None:
    """Moderately fast waves (blur of several px per frame, dashed bands): the edge and
    centre fits and the frame-to-frame shift are two estimates of the speed; combine
    them by inverse variance, the error scaled up (Birge ratio) when they disagree
    beyond their errors."""
    _xcorr_estimate(tr, diagrams, times_s)
    v2, s2 = tr.v_xcorr_px_s, tr.se_xcorr_px_s
    v1, s1 = tr.v_px_s, tr.se_v_px_s
    if not (np.isfinite(v2) and s2 > 0 and s1 > 0) or np.sign(v2) != np.sign(v1):
        return
    w1, w2 = 1.0 / s1 ** 2, 1.0 / s2 ** 2
    v = (w1 * v1 + w2 * v2) / (w1 + w2)
    se = 1.0 / np.sqrt(w1 + w2)
    chi2 = (v1 - v2) ** 2 / (s1 ** 2 + s2 ** 2)
    tr.v_px_s = float(v)
    tr.se_v_px_s = float(max(se * max(1.0, np.sqrt(chi2)), 1e-3 * abs(v)))


def _xcorr_estimate(tr: WaveTrack, diagrams, times_s: np.ndarray) -> None:
    f = tr.fits["centre"]
    w = diagrams[0].shape[1]
    xs = f.x(times_s)
    frames = [j for j in range(times_s.size - 1) if 0 <= xs[j] <= w - 1 or 0 <= xs[j + 1] <= w - 1]
    tr.v_xcorr_px_s, tr.se_xcorr_px_s, _ = pair_xcorr_speed(diagrams, times_s, frames, tr.v_px_s)


def _law(tr: WaveTrack):
    f = tr.fits["centre"]
    hw = 0.5 * (tr.width_px if np.isfinite(tr.width_px) else 4.0) + 3.0
    # the passage cuts every column along the whole line, not only where the wave was
    # seen: a track broken by a mark covers only part of the view, and a cut where the
    # wave never went only splits a stick interval in two (harmless)
    return (f.x0, f.v, f.t_ref, hw, -np.inf, np.inf)


def _detect_pass(src: "_Rows", line_src, times_s, scales, level, min_frames, min_travel_px,
                 max_jump_px, centroid: bool = False):
    """One detection pass: segments at several scales, linking, fits and acceptance.

    ``src`` and ``line_src`` give the diagram's rows by blocks (:class:`_Rows`; a line
    may come as :class:`_Scales`, and ``line_src`` as a future of the list); the
    smoothed versions are made block by block, never whole (memory).
    """
    n_frames, w = src.shape
    sigma = _noise_of(src, 0.0)
    if level is None:
        level = max(6.0 * sigma, 0.02)
    # multi-scale: a blurred fast zone is wide and shallow, smoothing along x keeps
    # its darkness and lowers the noise
    levels = [level if sc == 0 else max(6.0 * _noise_of(src, sc), 0.01) for sc in scales]
    segs: list[list[Segment]] = []
    for a in range(0, n_frames, _BLOCK):
        b = min(n_frames, a + _BLOCK)
        blk = src.block(a, b)
        P = [blk if sc == 0 else smooth_x(blk, sc) for sc in scales]
        segs.extend(find_segments_block(P, levels, range(a, b), times_s[a:b], scales=scales))
        del blk, P
    tracks = _merge_fragments(link_segments(segs, max_jump_px))
    info = {"level": float(level), "levels": [float(x) for x in levels], "noise": float(sigma),
            "n_candidates": len(tracks), "rejected": {}}
    if hasattr(line_src, "result"):      # made on another thread meanwhile
        line_src = line_src.result()
    lines = [(name, Dl if isinstance(Dl, _Scales) else _Scales(Dl, scales)) for name, Dl in line_src]
    accepted = []
    todo = [(tr, 0) for tr in tracks]
    while todo:
        tr, depth = todo.pop()
        if centroid:
            _use_run_centroid(tr)
        why = _fit_track(tr, w, lines, level, min_frames, min_travel_px, need_lines=not centroid)
        if why is None and len(tr.segments) < 4 * min_frames:
            why = _static_short_track(tr, src, times_s)
        if why == "inconsistent velocity" and depth < 2 and len(tr.segments) >= 2 * min_frames:
            # a static dark spot (a particle that slipped) can capture a passing zone:
            # split the track where two straight pieces fit best and judge each piece
            parts = _split_track(tr)
            if parts:
                todo.extend((p, depth + 1) for p in parts)
                continue
        if why:
            info["rejected"][why] = info["rejected"].get(why, 0) + 1
        else:
            accepted.append(tr)
    return _drop_wakes(accepted, times_s, info), info


def _trim_faint_ends(tr: WaveTrack) -> None:
    """Drop the segments at either end of a track that carry almost none of its darkness.

    A zone that heals in view (or a static mark where it stopped: the slip ends
    there) leaves faint segments that the linker can keep attaching for many frames;
    they would bend the fitted speed. A zone's integrated darkness changes smoothly
    as it grows or heals, never by a factor of ten from one frame to the next, so
    only the faint ends (below TRIM_MASS_FRACTION of the track's median) go.
    """
    n = len(tr.segments)
    if n < 6:
        return
    mass = np.array([s.mass for s in tr.segments], float)
    strong = mass >= TRIM_MASS_FRACTION * float(np.median(mass))
    if strong.all() or not strong.any():
        return
    i0 = int(np.argmax(strong))
    i1 = n - int(np.argmax(strong[::-1]))
    if i0 > 0 or i1 < n:
        tr.segments = tr.segments[i0:i1]


def _trim_static_ends(tr: WaveTrack) -> None:
    """Drop a still run of segments at either end of a moving track: a mark.

    A mark (particle, dirt line) that an earlier wave carried into the view stands
    still there until the next wave reaches it; as that wave enters next to it, the
    linker can take the mark's segments of the stick phase for the wave's first
    frames (or, at the far edge, its last ones). A zone moves in every frame it is
    seen: an end run of at least STATIC_END_FRAMES segments whose centres stay within
    a few px of each other, while the rest of the track travels many times that, is
    not part of it.
    """
    n = len(tr.segments)
    if n < 2 * STATIC_END_FRAMES:
        return
    xs = np.array([s.x_mass for s in tr.segments], float)
    w = _median1(np.array([_seg_width(s) for s in tr.segments]))
    tol = max(2.0, 0.25 * (w if np.isfinite(w) else 4.0))
    if np.ptp(xs) < 6 * tol:
        return

    def still_run(x):
        k = 1
        while k < x.size and abs(x[k] - x[0]) <= tol:
            k += 1
        return k

    head = still_run(xs)
    tail = still_run(xs[::-1])
    i0 = head if head >= STATIC_END_FRAMES else 0
    i1 = n - tail if tail >= STATIC_END_FRAMES else n
    if i1 - i0 >= STATIC_END_FRAMES and (i0 > 0 or i1 < n):
        tr.segments = tr.segments[i0:i1]


def _static_short_track(tr: WaveTrack, src: "_Rows", times_s: np.ndarray) -> str | None:
    """Reject a short, fast track whose darkness was already there before it "arrived".

    Ahead of a moving zone the interface is still in contact: where a segment is
    dark, the same columns a few frames earlier — when the zone was more than its
    own width upstream — are not. Static dark spots (texture shifted by an earlier
    slip, particles, noise near the level) that the linker lined up across a few
    frames fail this. Judged only where the track moves by more than its width in
    those frames and the earlier frame exists.
    """
    dt = float(np.median(np.diff(times_s))) if len(times_s) > 1 else 1.0
    v = abs(tr.v_px_s) * dt                      # px per frame
    width = tr.width_px if np.isfinite(tr.width_px) else 4.0
    if not (v > 0):
        return None
    lag = int(np.ceil((width + 2.0) / v)) + 1   # frames for the zone to be clear of its own place
    n, w = src.shape
    static = judged = 0
    for sg in tr.segments:
        f0 = sg.frame - lag
        if f0 < 0 or not (np.isfinite(sg.lead_lo) and np.isfinite(sg.lead_hi)):
            continue
        a, b = int(np.floor(max(sg.lead_lo, 0))), int(np.ceil(min(sg.lead_hi, w - 1))) + 1
        if b - a < 1:
            continue
        own = float(np.mean(src.block(sg.frame, sg.frame + 1)[0, a:b]))
        before = float(np.mean(src.block(f0, f0 + 1)[0, a:b]))
        if not own > 0:
            continue
        judged += 1
        static += before >= 0.5 * own
    if judged >= 2 and static * 2 > judged:
        return "static spots (dark before the track arrived)"
    return None


def _use_run_centroid(tr: WaveTrack) -> None:
    """For wide, shallow (motion-blurred) runs the half-peak edges follow noise and
    particles, while the centroid of the whole run is comoving: re-centre the edges on
    it (the half-peak centres are kept; their slope enters the error as a spread)."""
    tr.use_run = True
    for s in tr.segments:
        s.orig_centre = (0.5 * (s.lead_lo + s.lead_hi) if np.isfinite(s.lead_lo) and np.isfinite(s.lead_hi)
                         else np.nan)
        if s.run_touches or not np.isfinite(s.x_run):
            continue
        if np.isfinite(s.lead_lo) and np.isfinite(s.lead_hi):
            half = 0.5 * (s.lead_hi - s.lead_lo)
            s.lead_lo, s.lead_hi = s.x_run - half, s.x_run + half


class _Scales:
    """A line diagram (:class:`_Rows`) smoothed along x at several scales: its detection
    level at each scale (the noise of the whole smoothed diagram) and the smoothed rows
    of given frames, each computed on first use (memory: no smoothed copy is kept)."""

    def __init__(self, D: "_Rows", scales):
        self.D, self.scales, self._lv, self._last = D, list(scales), {}, None

    def level(self, k: int) -> float:
        if k not in self._lv:
            self._lv[k] = max(6.0 * _noise_of(self.D, self.scales[k]), 0.02)
        return self._lv[k]

    def rows(self, k: int, frames, band: tuple[int, int] | None = None) -> np.ndarray:
        """Rows ``frames`` smoothed at scale ``k``; only the columns ``band = (c0, c1)``
        if given (made from the columns a kernel radius beyond, so the values are those
        of the whole smoothed rows)."""
        n = self.D.shape[1]
        if band is None or (band[0] <= 0 and band[1] >= n):
            band = (0, n)
        c0, c1 = band
        sc = self.scales[k]
        r = int(4.0 * sc + 0.5) if sc else 0
        s0, s1 = max(0, c0 - r), min(n, c1 + r)
        key = tuple(frames)
        if self._last is None or self._last[0] != key:
            self._last = (key, {}, {})
        raws, sm = self._last[1], self._last[2]
        if (k, band) not in sm:
            # the widest slab asked for these frames serves the narrower ones
            src = next(((a, b, R) for (a, b), R in raws.items() if a <= s0 and b >= s1), None)
            if src is None:
                R = self.D.take(frames) if (s0, s1) == (0, n) else self.D.take_cols(frames, s0, s1)
                raws[(s0, s1)] = R
                src = (s0, s1, R)
            a, _, R = src
            sl = R[:, s0 - a:s1 - a]
            sm[(k, band)] = np.ascontiguousarray(smooth_x(sl, sc)[:, c0 - s0:c1 - s0])
        return sm[(k, band)]


def _split_track(tr: WaveTrack) -> list[WaveTrack] | None:
    """Split a track in two where two straight lines x(t) fit it best (None if no gain)."""
    segs = tr.segments
    t = np.array([s.t for s in segs])
    x = np.array([s.x_mass for s in segs])
    n = t.size
    best, best_k = np.inf, None
    step = max(1, n // 40)
    for k in range(3, n - 2, step):
        cost = 0.0
        for a, b in ((0, k), (k, n)):
            tt, xx = t[a:b], x[a:b]
            if np.ptp(tt) <= 0:
                cost += np.sum((xx - xx.mean()) ** 2)
                continue
            v, c0 = np.polyfit(tt - tt[0], xx, 1)
            cost += float(np.sum(np.abs(xx - (c0 + v * (tt - tt[0])))))
        if cost < best:
            best, best_k = cost, k
    if best_k is None:
        return None
    return [WaveTrack(segments=list(segs[:best_k])), WaveTrack(segments=list(segs[best_k:]))]


def _frame_dt(times_s: np.ndarray) -> float:
    """The median frame interval (0 for a single frame)."""
    return float(np.median(np.diff(times_s))) if times_s.size > 1 else 0.0


def _drop_wakes(accepted, times_s, info):
    """A '+' wave leaves a wake of imperfect contact that fades; its patches can line up
    into a weak "band" behind it: drop a weaker track that lives in a stronger one's wake."""
    dt = _frame_dt(times_s)
    accepted = sorted(accepted, key=lambda q: -sum(s.mass for s in q.segments))
    kept = []
    for tr in accepted:
        if any(_in_wake(tr, k, times_s, dt=dt) for k in kept):
            info["rejected"]["in the wake of a stronger wave"] = \
                info["rejected"].get("in the wake of a stronger wave", 0) + 1
        else:
            kept.append(tr)
    kept.sort(key=lambda q: q.segments[0].frame)
    return kept


def _reconcile_passes(first: list, second: list) -> list:
    """The plain pass on the piecewise baselines (``second``), except where it broke a wave
    that the first pass saw whole: a first-pass track matching two or more second-pass
    tracks (two zones crossing each other) replaces them; of a one-to-one match the
    second pass's is kept (the first may hold a mark's segments). A first-pass track
    the second pass does not see at all was a mark (dark before and after a passage),
    not a wave."""
    out, used = [], set()
    for p in first:
        match = [j for j, q in enumerate(second) if j not in used and _same_wave(p, q)]
        if len(match) >= 2:
            out.append(p)
        elif match:
            out.append(second[match[0]])
        used.update(match)
    out.extend(q for j, q in enumerate(second) if j not in used)
    return out


def _short_and_concurrent(a: WaveTrack, fast: WaveTrack) -> bool:
    """A short plain-diagram track while a fast blurred wave crosses the view: in that
    time the wake and the slipping particles change everywhere; it is an artefact."""
    return len(a.segments) < 6 and a.times.min() <= fast.times.max() and a.times.max() >= fast.times.min()


def _same_wave(a: WaveTrack, b: WaveTrack) -> bool:
    """Two tracks of one zone: close positions over their common frames."""
    fa, fb = a.fits["centre"], b.fits["centre"]
    t0 = max(a.times.min(), b.times.min())
    t1 = min(a.times.max(), b.times.max())
    if t1 < t0:
        return False
    tol = max(a.width_px if np.isfinite(a.width_px) else 4.0, b.width_px if np.isfinite(b.width_px) else 4.0)
    tt = np.linspace(t0, t1, 5)
    return bool(np.median(np.abs(fa.x(tt) - fb.x(tt))) < tol + 5)


#: which slopes give the speed: "centres" (median of the centre slopes on the channel
#: and the lines), "lead" (the leading edge), "lead+centres" (median of both, lead twice)
SPEED_FROM = "lead+centres"

#: also detect in the frame-to-frame difference diagram (fast, motion-blurred waves)
FAST_PASS = True
# a track of fewer than 2 * min_frames segments must have one in at least this
# fraction of the frames it spans (see _fit_track)
SHORT_TRACK_COVERAGE = 0.7
# a track's end segments below this fraction of its median darkness are dropped
# (see _trim_faint_ends)
TRIM_MASS_FRACTION = 0.04
# a still run of at least this many segments at an end of a moving track is a mark
# (see _trim_static_ends); a zone seen in that many frames has moved by several px
STATIC_END_FRAMES = 5
FAST_MEDIAN_PX = 31
FAST_CENTROID = True
#: cross-check fast waves' speed by the frame-to-frame shift (enters the stderr)
FAST_XCORR_CHECK = True
#: fast-pass waves: speed from the windowed centroid of the difference profiles
FAST_WINDOWED = True
#: plain-diagram waves moving at least this many px per frame: combine the fitted speed
#: with the frame-to-frame shift speed (None: off)
XCORR_COMBINE_PX = 8.0

#: frames a wake may linger behind a wave (for rejecting wake artefacts)
WAKE_FRAMES = 30
#: a track behind a wave is its wake when darker than this fraction of the wave per
#: segment (the synth's '+' wakes are at most ~0.35 of their zone), or when it follows
#: within 3 frames and is weaker in total (see _in_wake)
WAKE_MASS_RATIO = 0.6


def _in_wake(tr: WaveTrack, strong: WaveTrack, times_s: np.ndarray, compare_mass: bool = True,
             dt: float | None = None) -> bool:
    """True when most of ``tr``'s segments lie behind ``strong``'s zone, in its wake."""
    f = strong.fits["centre"]
    v = f.v
    hw = 0.5 * (strong.width_px if np.isfinite(strong.width_px) else 4.0)
    st = strong.times
    t_first = st.min()
    if dt is None:
        dt = _frame_dt(times_s)
    t_end = st.max() + WAKE_FRAMES * dt
    ts = tr.times
    xm = np.array([s.x_mass for s in tr.segments])
    near = (t_first <= ts) & (ts <= t_end)
    behind = (f.x(ts) - xm) * np.sign(v)          # > 0: behind the zone
    reach = abs(v) * np.minimum(ts - t_first, WAKE_FRAMES * dt) + 2 * hw
    inside = int(np.count_nonzero(near & (-hw <= behind) & (behind <= reach)))
    # a wake is much fainter than the zone that left it; the next wave of a dense train,
    # as dark as this one, follows at the same speed within the wake's reach: per
    # segment (not summed: the two may be seen in different numbers of frames)
    fainter = _median1(np.array([q.mass for q in tr.segments])) < \
        WAKE_MASS_RATIO * _median1(np.array([q.mass for q in strong.segments]))
    # right on the heels of the wave (seen from at most 3 frames after it): the wake of a
    # fast smear can be darker per frame than the smear itself; then the total decides
    close = ts.min() - st.max() <= 3 * dt
    weaker = fainter or (close and sum(q.mass for q in tr.segments) < sum(q.mass for q in strong.segments))
    return inside >= 0.5 * len(tr.segments) and (weaker or not compare_mass)


def _motion_check(f_c: LineFit, t: np.ndarray, width: float, min_travel_px: float) -> str | None:
    """The verdicts of a track's centre fit alone: coherent travel, consistent and
    significant velocity."""
    travel = abs(f_c.v) * np.ptp(t)
    if travel < max(min_travel_px, 0.5 * (width if np.isfinite(width) else 0)):
        return "did not move coherently (travel too small)"
    if f_c.resid_scale > max(2.0, 0.15 * travel):
        return "inconsistent velocity"
    if not abs(f_c.v) > 4 * f_c.se_v:
        return "speed not significant"
    return None


def _fit_track(tr: WaveTrack, w: int, lines, level: float, min_frames: int,
               min_travel_px: float, need_lines: bool = True) -> str | None:
    """Fit a candidate track; return a rejection reason or None."""
    _trim_faint_ends(tr)
    _trim_static_ends(tr)
    if len(tr.segments) < min_frames:
        return "seen in fewer than 3 frames"
    if len(tr.segments) < 2 * min_frames:
        # a zone moving at constant speed is seen in (nearly) every frame it crosses; a
        # short chain of spots picked up in scattered frames is static texture or noise
        # near the detection level that the linker happened to line up
        fr = [s.frame for s in tr.segments]
        if len(fr) < SHORT_TRACK_COVERAGE * (max(fr) - min(fr) + 1):
            return "short track with gaps"
    t = tr.times
    lo = np.array([s.lead_lo for s in tr.segments])
    hi = np.array([s.lead_hi for s in tr.segments])
    both = np.isfinite(lo) & np.isfinite(hi)
    widths = hi - lo
    width = _median1(widths[both]) if both.any() else np.nan     # finite there: = np.nanmedian
    tr.width_px = width
    tr.width_int_px = _median1(np.array([s.mass for s in tr.segments]))
    xc = np.where(both, 0.5 * (lo + hi), np.nan)
    fits = {}
    f_c = fit_line(t[both], xc[both]) if both.sum() >= 3 else None
    if f_c is not None:
        # most candidates (static texture, particles) fail on the centre fit alone:
        # judge it before fitting the edges (same verdict, two fits fewer)
        why = _motion_check(f_c, t, width, min_travel_px)
        if why:
            return why
    f_lo = fit_line(t, lo)
    f_hi = fit_line(t, hi)
    if f_c is None and f_lo is not None and f_hi is not None:
        # zone never fully in view (wider than the view?): mean of the edges
        f_c = LineFit(0.5 * (f_lo.v + f_hi.v), 0.5 * (f_lo.x0 + f_hi.x0), f_lo.t_ref,
                      0.5 * np.hypot(f_lo.se_v, f_hi.se_v), min(f_lo.n, f_hi.n),
                      max(f_lo.resid_scale, f_hi.resid_scale), 0.0)
    if f_c is None:
        f_c = f_lo or f_hi
    if f_c is None:
        xm = np.array([s.x_mass for s in tr.segments])
        f_c = fit_line(t, xm)
        if f_c is None:
            return "no edges to fit"
    fits["centre"] = f_c
    if f_lo is not None:
        fits["edge_lo"] = f_lo
    if f_hi is not None:
        fits["edge_hi"] = f_hi
    why = _motion_check(f_c, t, width, min_travel_px)
    if why:
        return why
    # lines P1-P3: edges near the channel track
    hw = 0.5 * (width if np.isfinite(width) else 4.0)
    margin = max(4.0, 0.5 * hw + 2)
    # the columns the track's windows reach, and a margin for the half-peak walks:
    # the line rows are smoothed only there (the same values as whole rows)
    xp_all = f_c.x(t)
    n_cols = lines[0][1].D.shape[1] if lines else w
    wa, wb = _windows(xp_all, hw, margin, n_cols)
    ext = int(max(16.0, 2.0 * hw)) + 2
    band = (max(0, int(wa.min()) - ext), min(n_cols, int(wb.max()) + ext))
    for name, versions in lines:
        # the finest smoothing scale that is small against the (blurred) zone
        k_ok = [k for k, sc in enumerate(versions.scales) if sc <= 0.25 * max(2 * hw, 1.0)] or [0]
        lv = versions.level(k_ok[-1])
        frames = [s.frame for s in tr.segments]
        res = _edges_near_rows(versions.rows(k_ok[-1], frames, band), xp_all, hw, margin, lv, band[0], n_cols)
        if res is None:      # a zone wider than the band: whole rows
            res = _edges_near_rows(versions.rows(k_ok[-1], frames), xp_all, hw, margin, lv)
        llo, lhi = res
        ok = np.isfinite(llo) & np.isfinite(lhi)
        if ok.sum() >= 3:
            fl = fit_line(t[ok], 0.5 * (llo[ok] + lhi[ok]))
            if fl is not None:
                fits[name] = fl
    # a short track must be found again on the lines themselves: a zone crossing the
    # channel gives a band on each of them, noise and static spots lined up in the
    # channel average do not
    # (not asked of the difference pass: the smear of a very fast zone is too shallow
    # on a single line, and that pass has its own cross-check, _xcorr_check)
    if need_lines and len(lines) >= 2 and len(tr.segments) < 4 * min_frames and \
            sum(name in fits for name, _ in lines) < 2:
        return "short track not seen on the lines"
    # a detached zone spans the whole channel width (the band is seen on every line,
    # as in the paper's P1-P3); a marker or dirt particle darkens only some lines
    if len(lines) >= 2:
        depth = []
        for name, versions in lines:
            R = versions.rows(min(2, len(versions.scales) - 1), [s.frame for s in tr.segments], band)
            vals, _ = _window_max(R, wa - band[0], wb - band[0])
            vals = vals[wb > wa]
            depth.append(_median1(vals) if vals.size else 0.0)
        depth = np.array(depth)
        tr.line_depth = depth
        if depth.max() <= 0 or depth.min() < 0.35 * depth.max():
            return "not dark across the whole channel (a particle, not a detached zone)"
    tr.fits = fits
    # the speed: median of the centre estimates (channel-wide and on each line) —
    # robust to one of them being pulled by a wake, a chevron arm or a particle
    if tr.use_run:
        oc = np.array([getattr(s, "orig_centre", np.nan) for s in tr.segments])
        f_h = fit_line(t, oc) if np.isfinite(oc).sum() >= 3 else None
        if f_h is not None:
            fits["halfpeak"] = f_h      # enters the spread (error), not the estimate
    centres = [f_c.v] + [f.v for k, f in fits.items() if k.startswith("P")]
    # the leading edge (the detachment front) is sharp for both branches; the trailing
    # side carries the wrinkles and the fading wake of '+' waves
    sgn = np.sign(np.median(centres))
    lead = fits.get("edge_hi" if sgn > 0 else "edge_lo")
    if SPEED_FROM == "lead" and lead is not None and lead.n >= 3:
        v = float(lead.v)
    elif SPEED_FROM == "lead+centres" and lead is not None and lead.n >= 3:
        v = float(np.median(centres + [lead.v, lead.v]))
    else:
        v = float(np.median(centres))
    tr.v_px_s = v
    # honest error: statistical error of the fits, the spread between all the
    # estimates (centres, edges), and a relative floor for calibration/quantisation
    se_stat = float(np.median([f_c.se_v] + [f.se_v for k, f in fits.items() if k.startswith("P")]))
    allv = np.array([f.v for f in fits.values()])
    if "halfpeak" in fits:
        # few frames of a blurred zone: the two centre definitions differ by more than
        # their statistics say; take their whole difference as an error term
        se_stat = float(np.hypot(se_stat, fits["halfpeak"].v - f_c.v))
    spread2 = float(np.var(allv, ddof=1)) / allv.size if allv.size > 1 else 0.0
    floor = 1e-3 * abs(v)
    tr.se_v_px_s = float(np.sqrt(se_stat ** 2 + spread2 + floor ** 2))
    if not abs(v) > 5 * tr.se_v_px_s:
        return "speed not significant"
    if not np.isfinite(width) or both.sum() < 2:
        return "never seen whole (no zone width)"
    return None
