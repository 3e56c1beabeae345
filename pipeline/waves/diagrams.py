"""Derived space–time diagrams and their kernels: baselines, noise, smoothing, medians.

Diagrams are read by blocks of rows (float16/32/64 inputs, float32 working
precision): the baseline-corrected and smoothed diagrams are never made whole
(only the median-filtered frame difference of the channel, one float32 copy,
during the fast pass), the line diagrams' rows are derived when a candidate needs
them, and the noise levels use at most ``WaveSettings.noise_max_pairs`` frame
pairs. The kernels give the values of the straightforward scipy/numpy
implementations (``scipy.ndimage.gaussian_filter1d``, ``median_filter``,
``np.percentile``, tests/pipeline/waves/test_diagrams.py) and are hand-written for
speed: OpenCV's separable filter and one-partition percentiles (docs/scaling.md).
"""
from __future__ import annotations

import functools

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter1d, median_filter

from .settings import WaveSettings

__all__ = ["baseline_correct", "piecewise_baseline_correct", "noise_level", "smooth_x", "running_median_x",
           "column_percentile", "DerivedRows", "ScaledRows", "sampled_noise", "mad_destroy", "BLOCK_ROWS"]

DEFAULT_BASELINE_Q = WaveSettings.baseline_q


def baseline_correct(diagram: np.ndarray, *, q: float | None = None) -> np.ndarray:
    """Subtract a per-column temporal baseline: a low percentile, i.e. the contact state
    (waves and their wakes are dark excursions above it; static dark things vanish).

    Parameters
    ----------
    diagram : ndarray (n_frames, width)
    q : float, optional
        The percentile; default ``WaveSettings.baseline_q``.

    Returns
    -------
    ndarray (n_frames, width), float32

    Examples
    --------
    >>> d = np.array([[0.1, 0.5], [0.1, 0.5], [0.1, 0.5], [0.9, 0.5]])
    >>> baseline_correct(d).tolist()
    [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.800000011920929, 0.0]]
    """
    base = np.percentile(diagram, DEFAULT_BASELINE_Q if q is None else q, axis=0)
    out = np.empty(np.shape(diagram), np.float32)
    # in blocks of rows: the float64 difference is never made at full size (memory),
    # the values are those of the whole-array expression
    for a in range(0, out.shape[0], 1024):
        out[a:a + 1024] = diagram[a:a + 1024] - base[None, :]
    return out


def piecewise_baseline_correct(diagram: np.ndarray, times: np.ndarray, laws, *,
                               q: float | None = None) -> np.ndarray:
    """Baseline per column *between wave passages*.

    The interface sticks between waves, so each column's contact state is
    constant between two passages, but it changes at each passage (particles
    and texture have slipped by Δx). Frames while a zone covers the column are
    excluded and get the mean of the baselines before and after. Each baseline is
    the ``q``-th percentile (linear interpolation, as ``np.percentile``) of its stick
    interval; an interval of fewer than 3 frames takes its neighbours' mean.

    Parameters
    ----------
    diagram : ndarray (n_frames, width)
    times : ndarray (n_frames,)
        Exact frame times.
    laws : sequence of (x0, v, t_ref, half_width, t_lo, t_hi)
        The passages of the waves found: x = x0 + v (t - t_ref), the zone
        ``half_width`` either side, seen between ``t_lo`` and ``t_hi``.
    q : float, optional
        The percentile; default ``WaveSettings.baseline_q``.

    Returns
    -------
    ndarray (n_frames, width), float32

    Examples
    --------
    >>> d = np.zeros((30, 3), np.float32); d[16:, 1] = 0.5     # column 1 darkens at frame 16
    >>> out = piecewise_baseline_correct(d, np.arange(30.0), [(0.0, 1.0, 15.0, 0.5, -np.inf, np.inf)])
    >>> float(abs(out[20:, 1]).max()), float(abs(out[:14]).max())   # no step left on either side
    (0.0, 0.0)
    """
    q = DEFAULT_BASELINE_Q if q is None else q
    n, w = diagram.shape
    covered, seg, n_cuts = _stick_intervals(times, laws, n, w)
    d = np.asarray(diagram, np.float32)
    if n_cuts == 0:
        return d - column_percentile(d, q)[None, :]
    K = n_cuts + 1
    base = _interval_percentiles(d, covered, seg, K, q)
    # empty stick intervals: the mean of their neighbours, else of the column
    left = np.concatenate([np.full((w, 1), np.nan), base[:, :-1]], axis=1)
    right = np.concatenate([base[:, 1:], np.full((w, 1), np.nan)], axis=1)
    nb = _nanmean(np.stack([left, right]), 0)
    col = _nanmean(base, 1)
    col = np.where(np.isfinite(col), col, column_percentile(d, q))
    base = np.where(np.isfinite(base), base, np.where(np.isfinite(nb), nb, col[:, None]))
    cols = np.arange(w)[None, :]
    b_seg = base[cols, seg]
    b_next = base[cols, np.minimum(seg + 1, K - 1)]
    return (d - np.where(covered, 0.5 * (b_seg + b_next), b_seg)).astype(np.float32)


def _stick_intervals(times, laws, n: int, w: int):
    """Per frame and column: covered by a passing zone, and the index of its stick
    interval (the passages already over); and the number of passages."""
    xs = np.arange(w, dtype=float)
    fr = np.arange(n)[:, None]
    covered = np.zeros((n, w), bool)
    seg = np.zeros((n, w), np.int32)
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
    return covered, seg, n_cuts


def _interval_percentiles(d, covered, seg, K: int, q: float) -> np.ndarray:
    """The ``q``-th percentile (linear interpolation) of every column's stick intervals,
    shape (width, K); NaN for an interval of fewer than 3 frames."""
    w = d.shape[1]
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
    return np.where(counts >= 3, sv[i_lo] * (1 - frac) + sv[i_hi] * frac, np.nan).reshape(w, K)


def _nanmean(a, axis):
    """``np.nanmean`` without its warning on all-NaN slices."""
    ok = np.isfinite(a)
    cnt = ok.sum(axis=axis)
    return np.where(cnt > 0, np.where(ok, a, 0.0).sum(axis=axis) / np.maximum(cnt, 1), np.nan)


def noise_level(diagram: np.ndarray) -> float:
    """Robust noise of a space–time diagram: the MAD of the frame-to-frame differences / sqrt 2.

    Static texture cancels in the differences; with fewer than 2 frames, the MAD of
    the values. NaN if the diagram holds a NaN (as ``np.median``).

    Examples
    --------
    >>> d = np.random.default_rng(0).normal(0, 0.02, (400, 100)) + np.linspace(0, 1, 100)
    >>> round(float(noise_level(d)), 3)
    0.02
    """
    diagram = np.asarray(diagram)
    if diagram.dtype == np.float16:
        diagram = diagram.astype(np.float32)
    if diagram.shape[0] < 2 or diagram.size == 0:
        return float(1.4826 * np.median(np.abs(diagram - np.median(diagram))))
    return mad_destroy(np.diff(diagram, axis=0).ravel()) / np.sqrt(2)


def median_destroy(a: np.ndarray) -> float:
    """Median of a 1-D array, reordering it in place (``np.median``'s value, one partition).

    Not ``pipeline._stats.median_inplace``: of an even count of float32 values this
    is the float64 mean of the two middle ones (exact), which the diagram noise and
    the detection levels written to summary.json are made from; ``median_inplace``
    averages in float32.
    """
    n = a.size
    h = n // 2
    a.partition(h)
    if np.isnan(a[h:].max()):
        return float("nan")     # NaNs are sorted last: np.median would give NaN
    hi = float(a[h])
    return hi if n % 2 else 0.5 * (float(a[:h].max()) + hi)


def mad_destroy(d: np.ndarray) -> float:
    """1.4826 x median absolute deviation of a 1-D array, overwriting it (no copies)."""
    med = median_destroy(d)
    np.subtract(d, d.dtype.type(med), out=d)
    np.abs(d, out=d)
    return float(1.4826 * median_destroy(d))


# ---- bounded-memory array helpers: diagrams are processed in blocks of rows (frames),
# float32 working precision; inputs may be float16/float32/float64.
BLOCK_ROWS = 256          # rows per block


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
    separable filter (why: speed, docs/scaling.md "Kernels of pipeline.waves").

    Examples
    --------
    >>> smooth_x(np.array([0.0, 0.0, 1.0, 0.0, 0.0]), 0.0).tolist()
    [0.0, 0.0, 1.0, 0.0, 0.0]
    >>> round(float(smooth_x(np.ones(50), 3.0).max()), 6)
    1.0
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
    spans two rows (why: speed, docs/scaling.md). Done in blocks of rows (memory).

    Examples
    --------
    >>> running_median_x(np.array([[0.0, 0.0, 9.0, 0.0, 0.0]]), 3).tolist()
    [[0.0, 0.0, 0.0, 0.0, 0.0]]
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
    """``np.percentile(diagram, q, axis=0)`` (linear interpolation) in float32.

    By blocks of columns made contiguous and one partition per block (why: speed,
    a strided percentile over axis 0 is slower; docs/scaling.md).

    Examples
    --------
    >>> column_percentile(np.array([[1.0, 4.0], [3.0, 2.0], [2.0, 0.0]]), 50.0).tolist()
    [2.0, 2.0]
    """
    diagram = np.asarray(diagram)
    n, w = diagram.shape
    out = np.empty(w, np.float32)
    vi = q / 100.0 * (n - 1)
    lo = int(np.floor(vi))
    hi = min(lo + 1, n - 1)
    g = np.float32(vi - lo)
    step = 128
    for c0 in range(0, w, step):
        # converted first (row-contiguous runs), then transposed by OpenCV: faster than
        # numpy's converting transposed copy (the same values: a copy)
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


class DerivedRows:
    """A diagram derived from an input one, row by row, computed in blocks on demand.

    ``kind`` "base": ``raw - base[None, :]`` (baseline-corrected darkness);
    "diff": the running median along x (``median_px``) of the frame-to-frame
    difference (row 0 is 0); "array": ``raw`` itself, as float32.
    ``materialize()`` keeps the whole derived diagram (one float32 copy) when it is
    read many times.
    """

    def __init__(self, raw: np.ndarray, kind: str, base=None, median_px: int = WaveSettings.fast_median_px):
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
                for a in range(0, self.shape[0], BLOCK_ROWS):
                    out[a:a + BLOCK_ROWS] = self.block(a, min(self.shape[0], a + BLOCK_ROWS))
                self.full = out
        return self

    def block(self, a: int, b: int) -> np.ndarray:
        """Rows ``a:b`` of the derived diagram (float32)."""
        if self.full is not None:
            return self.full[a:b]
        if self.kind == "base":
            return _sub32(self.raw[a:b], self.base[None, :])
        if self.kind == "array":
            return _f32(self.raw[a:b])
        out = np.empty((b - a, self.shape[1]), np.float32)
        for c in range(a, b, BLOCK_ROWS):       # by blocks: no whole-size difference array
            e = min(b, c + BLOCK_ROWS)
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
        """Rows ``frames`` of the derived diagram (float32; single difference rows are cached)."""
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


def sampled_noise(src: DerivedRows, sigma: float, *, max_pairs: int = WaveSettings.noise_max_pairs) -> float:
    """:func:`noise_level` of a diagram smoothed along x, from a sample of its frame pairs.

    Parameters
    ----------
    src : DerivedRows
        The diagram.
    sigma : float
        Gaussian smoothing along x (px) before the frame differences (0: none).
    max_pairs : int
        At most this many frame pairs: all of them for a short diagram, else runs
        of 20 consecutive pairs evenly spread (``WaveSettings.noise_max_pairs``).
        The rows read are the same at every ``sigma``: taken once and kept with ``src``.

    Returns
    -------
    float
        The robust noise (MAD of the differences / sqrt 2).

    Examples
    --------
    >>> D = np.random.default_rng(0).normal(0, 0.01, (300, 64)).astype(np.float32)
    >>> round(float(sampled_noise(DerivedRows(D, "array"), 0.0)), 2)
    0.01
    """
    n, w = src.shape
    if n < 2:
        return noise_level(smooth_x(src.block(0, n), sigma))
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
    for a in range(0, R.shape[0], BLOCK_ROWS):
        S[a:a + BLOCK_ROWS] = smooth_x(R[a:a + BLOCK_ROWS], sigma)
    # d[pair] = S[second row] - S[first row], the pairs in order
    d = np.empty((n_pairs, R.shape[1]), np.float32)
    o = 0
    for a, b in runs:
        np.subtract(S[a + 1:b + 1], S[a:b], out=d[o:o + b - a])
        o += b - a
    del S
    return mad_destroy(d.ravel()) / np.sqrt(2)


class ScaledRows:
    """A line diagram (:class:`DerivedRows`) smoothed along x at several scales: its detection
    level at each scale (the noise of the whole smoothed diagram) and the smoothed rows
    of given frames, each computed on first use (memory: no smoothed copy is kept)."""

    def __init__(self, D: DerivedRows, scales, *, max_pairs: int = WaveSettings.noise_max_pairs):
        self.D, self.scales, self.max_pairs, self._lv, self._last = D, list(scales), max_pairs, {}, None

    def level(self, k: int) -> float:
        """Detection level at scale ``k``: 6 noise sigmas, at least 0.02."""
        if k not in self._lv:
            self._lv[k] = max(6.0 * sampled_noise(self.D, self.scales[k], max_pairs=self.max_pairs), 0.02)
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
