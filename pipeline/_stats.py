"""Robust statistics used across the pipeline: one implementation each.

* medians with ``np.median``'s values and dtype: :func:`median_1d` (one
  partition of a copy), :func:`median_inplace` (one partition of the array
  itself, no copy), :func:`median_rows` (per row of an array) and
  :func:`median_frames` (per pixel of a stack of frames, by a selection network);
* :func:`mad`: the normal-consistent scale ``1.4826 * median(|x - centre|)``;
* :func:`robust_line`: a straight line with iterative 3-MAD outlier rejection;
* :func:`otsu_threshold`: Otsu's threshold (scikit-image's) of a sample, on a
  histogram clipped to its central 99 %.

The medians are hand-written for speed, with ``np.median``'s values (they run
per frame or per pixel in the hot loops; ``np.median`` partitions with two kth
for an even count, and along the frame axis of a stack partitions per pixel):
the figures are in docs/scaling.md.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from skimage.filters import threshold_otsu

__all__ = ["MAD_TO_SIGMA", "mad", "median_1d", "median_frames", "median_inplace", "median_rows",
           "otsu_threshold", "robust_line"]

#: ``sigma = MAD_TO_SIGMA * MAD`` for normally distributed data (1 / Phi^-1(3/4)).
MAD_TO_SIGMA = 1.4826


def _nan_of(dtype: np.dtype):
    return dtype.type(np.nan) if dtype.kind == "f" else np.float64(np.nan)


def median_inplace(x: np.ndarray):
    """``np.median`` of a 1-D array, reordering the array itself (no copy).

    Parameters
    ----------
    x : ndarray, 1-D, float
        Partitioned in place: its order is lost.

    Returns
    -------
    numpy scalar
        The same value and dtype as ``np.median(x)`` (NaN if ``x`` is empty or
        holds a NaN).

    Examples
    --------
    >>> import numpy as np
    >>> a = np.array([4.0, 1.0, 3.0, 2.0])
    >>> float(median_inplace(a))
    2.5
    """
    n = x.size
    if n == 0:
        return _nan_of(x.dtype)
    m = n // 2
    # one kth: for an even n the lower middle value is the largest of the lower part
    x.partition(m)
    if x.dtype.kind == "f" and np.isnan(x[m:].max()):
        return x.dtype.type(np.nan)      # NaNs sort last; np.median gives NaN
    if n % 2:
        return x[m]
    return (x[:m].max() + x[m]) / x.dtype.type(2)


def median_1d(x: np.ndarray):
    """``np.median`` of a 1-D array by one partition of a copy (one kth: faster).

    Parameters
    ----------
    x : ndarray, 1-D
        Left unchanged.

    Returns
    -------
    numpy scalar
        The same value and dtype as ``np.median(x)`` (float64 for integers; NaN
        if ``x`` is empty or holds a NaN).

    Examples
    --------
    >>> import numpy as np
    >>> float(median_1d(np.array([5, 1, 4, 2])))
    3.0
    """
    x = np.asarray(x)
    if x.size == 0:
        return _nan_of(x.dtype)
    if x.dtype.kind != "f":     # integers: np.median gives float64
        return median_inplace(x.astype(np.float64))
    return median_inplace(x.copy())


def median_rows(x: np.ndarray) -> np.ndarray:
    """``np.median(x, axis=-1)`` by one partition (the same values and dtype).

    Parameters
    ----------
    x : ndarray, at least 1-D, with a non-empty last axis and no NaN

    Returns
    -------
    ndarray
        One median per row (shape ``x.shape[:-1]``); float64 for integers.

    Examples
    --------
    >>> import numpy as np
    >>> median_rows(np.array([[3.0, 1.0, 2.0, 4.0], [0.0, 9.0, 1.0, 5.0]])).tolist()
    [2.5, 3.0]
    """
    x = np.asarray(x)
    if x.dtype.kind != "f":
        x = x.astype(np.float64)
    n = x.shape[-1]
    m = n // 2
    p = np.partition(x, m, axis=-1)
    if n % 2:
        return p[..., m]
    return (p[..., :m].max(axis=-1) + p[..., m]) / x.dtype.type(2)


def mad(x: np.ndarray, *, centre=None):
    """Normal-consistent median absolute deviation: ``1.4826 * median(|x - centre|)``.

    Parameters
    ----------
    x : array_like
        Any shape (flattened).
    centre : float, optional
        The value deviations are taken from; default ``median(x)``. Pass 0 for
        the scale of differences (``mad(np.diff(a), centre=0)``).

    Returns
    -------
    numpy scalar
        In the dtype of the median of ``x`` (float32 data give float32).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.random.default_rng(0).normal(0.0, 2.0, 100_000)
    >>> abs(float(mad(x)) - 2.0) < 0.05
    True
    """
    x = np.asarray(x).ravel()
    c = median_1d(x) if centre is None else centre
    d = np.abs(x) if (centre is not None and centre == 0) else np.abs(x - c)
    return MAD_TO_SIGMA * median_inplace(d) if d.dtype.kind == "f" else MAD_TO_SIGMA * median_1d(d)


def robust_line(x: np.ndarray, y: np.ndarray, *, floor: float = 0.05,
                iterations: int = 4) -> tuple[float, float, float]:
    """Line ``y = a + b x`` with iterative 3-MAD outlier rejection.

    Each pass fits the points kept so far by least squares and keeps those
    within 3 robust sigmas (``mad(residual, centre=0) + floor``) of the line.

    Parameters
    ----------
    x, y : ndarray (n,)
        NaN in ``y`` marks a missing point.
    floor : float
        Added to the robust sigma (in units of ``y``) so that near-perfect data
        do not reject points for rounding.
    iterations : int
        Fits (the last set of kept points gives the rms).

    Returns
    -------
    a, b, rms : float
        Intercept, slope and rms residual of the kept points (NaN if none).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.arange(20.0); y = 1.0 + 0.5 * x; y[3] = 40.0
    >>> a, b, rms = robust_line(x, y)
    >>> round(a, 6), round(b, 6), round(rms, 6)
    (1.0, 0.5, 0.0)
    """
    ok = np.isfinite(y)
    a = b = 0.0
    for _ in range(iterations):
        if ok.sum() < 2:
            break
        b, a = np.polyfit(x[ok], y[ok], 1)
        r = y - (a + b * x)
        sigma = mad(r[ok], centre=0) + floor
        ok = np.isfinite(y) & (np.abs(r) < 3 * sigma)
    r = y[ok] - (a + b * x[ok])
    return float(a), float(b), float(np.sqrt(np.mean(r ** 2))) if r.size else float("nan")


def otsu_threshold(values: np.ndarray, *, bins: int = 256) -> float:
    """Otsu's threshold of a sample (maximises the between-class variance).

    The histogram spans the 0.5–99.5 percentiles (values beyond are clipped into
    the end bins), so that a few hot or dead pixels do not squeeze the two
    classes into a handful of bins; scikit-image's ``threshold_otsu`` then picks
    the bin. (Its own histogram spans min..max: on the bundled samples and the
    bench recording that moves the threshold by up to 0.6 bin, docs/scaling.md.)
    Non-finite values are ignored.

    Parameters
    ----------
    values : array_like
        Any shape (flattened).
    bins : int
        Histogram bins.

    Returns
    -------
    float
        The centre of the last bin of the lower class (NaN for fewer than two
        finite values).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> v = np.r_[rng.normal(0.0, 0.05, 5000), rng.normal(1.0, 0.05, 5000)]
    >>> 0.0 < otsu_threshold(v) < 1.0           # between the two classes
    True
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    fin = np.isfinite(v)
    if not fin.all():        # (no copy when all are finite)
        v = v[fin]
    if v.size < 2:
        return float("nan")
    lo, hi = np.percentile(v, [0.5, 99.5])
    if not hi > lo:
        return float(lo)
    hist, edges = np.histogram(np.clip(v, lo, hi), bins=bins, range=(lo, hi))
    return float(threshold_otsu(hist=(hist, 0.5 * (edges[1:] + edges[:-1]))))


# ---------------------------------------------------------------- median of a stack of frames
def _batcher_pairs(n2: int) -> list[tuple[int, int]]:
    """Comparators of Batcher's odd-even merge sort of ``n2`` (a power of two) wires."""
    pairs = []
    p = 1
    while p < n2:
        k = p
        while k >= 1:
            for j in range(k % p, n2 - k, 2 * k):
                for i in range(min(k, n2 - j - k)):
                    if (i + j) // (2 * p) == (i + j + k) // (2 * p):
                        pairs.append((i + j, i + j + k))
            k //= 2
        p *= 2
    return pairs


@lru_cache(maxsize=None)
def median_network(n: int) -> tuple[tuple[tuple[bool, int, int], ...], tuple[int, ...]]:
    """A selection network for the median of ``n`` values.

    Batcher's sorting network on the next power of two, with the padding wires
    (+inf) folded away and every comparator that cannot reach the middle
    output(s) pruned.

    Parameters
    ----------
    n : int
        Number of inputs (>= 1).

    Returns
    -------
    ops : tuple of (is_swap, a, b)
        In order: ``is_swap`` exchanges wires ``a`` and ``b``; otherwise wire
        ``a`` gets the minimum and ``b`` the maximum of the two.
    outs : tuple of int
        The output wire (odd ``n``) or the two middle ones (even ``n``).

    Examples
    --------
    >>> ops, outs = median_network(3)
    >>> wires = [5, 1, 3]
    >>> for swap, a, b in ops:
    ...     wires[a], wires[b] = (wires[b], wires[a]) if swap else (min(wires[a], wires[b]), max(wires[a], wires[b]))
    >>> [wires[i] for i in outs]
    [3]
    """
    n2 = 1
    while n2 < n:
        n2 *= 2
    inf = [i >= n for i in range(n2)]
    net = []
    for a, b in _batcher_pairs(n2):
        if inf[b]:
            continue                        # min(x, +inf) = x stays where it is
        if inf[a]:
            inf[a], inf[b] = False, True    # the finite value moves down: relabel
            net.append((True, a, b))
            continue
        net.append((False, a, b))
    m = n // 2
    outs = (m,) if n % 2 else (m - 1, m)
    need, keep = set(outs), []
    for op in reversed(net):
        if op[1] in need or op[2] in need:
            keep.append(op)
            need |= {op[1], op[2]}
    return tuple(reversed(keep)), outs


def median_frames(a, *, block: int = 16) -> np.ndarray:
    """``np.median(a, axis=0)`` of a stack of frames, as float32 (the same values).

    Parameters
    ----------
    a : ndarray (k, h, w) or list of k (h, w) arrays
        Integer or float frames, no NaN.
    block : int
        Rows evaluated at a time (keeps the network's temporaries cache-sized).

    Returns
    -------
    ndarray (h, w), float32

    Notes
    -----
    Up to 64 frames, a median selection network of element-wise minima and
    maxima, vectorised across the pixels of a block of rows and without a
    full-size copy (faster than ``np.median``'s per-pixel partition: figures in
    docs/scaling.md). Larger stacks use ``np.median`` per block of rows.

    Examples
    --------
    >>> import numpy as np
    >>> a = np.random.default_rng(0).integers(0, 1000, (7, 5, 6)).astype(np.uint16)
    >>> bool(np.array_equal(median_frames(a), np.median(a, axis=0).astype(np.float32)))
    True
    """
    k = len(a)
    if k == 0:
        raise ValueError("a: need at least one frame for a median")
    h = a[0].shape[0]
    out = np.empty(a[0].shape, np.float32)
    if k > 64 or a[0].dtype.kind not in "uif":
        for r in range(0, h, block):
            out[r:r + block] = np.median(np.stack([f[r:r + block] for f in a]), axis=0)
        return out
    ops, outs = median_network(k)
    for r in range(0, h, block):
        wires = [a[i][r:r + block] for i in range(k)]
        for is_swap, i, j in ops:
            if is_swap:
                wires[i], wires[j] = wires[j], wires[i]
            else:
                x, y = wires[i], wires[j]
                wires[i], wires[j] = np.minimum(x, y), np.maximum(x, y)
        if len(outs) == 1:
            out[r:r + block] = wires[outs[0]]
        else:   # np.median: mean of the two middle values, in the input's float precision
            lo = wires[outs[0]]
            ft = np.float64 if lo.dtype == np.float64 else np.float32
            out[r:r + block] = (lo.astype(ft) + wires[outs[1]]) / ft(2)
    return out
