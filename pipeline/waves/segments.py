"""Per frame, the dark segments of the darkness profile, found at several smoothing scales.

A segment is a run of columns darker than a noise-scaled level at any scale (small
gaps closed), with sub-pixel leading/trailing edges at half its peak on the finest
scale where it is clearly significant (linear interpolation of the profile), its
darkness-weighted centroid and integrated darkness. The finder is vectorised over
a block of frames (one pass of numpy calls per block instead of per frame).
"""
from __future__ import annotations

import numpy as np

from .types import Segment

__all__ = ["find_segments", "find_segments_block", "above_level", "walk_half_peak"]


def find_segments(profiles, levels, frame: int, t: float, *, min_len: int = 2,
                  close_gap: int = 3) -> list[Segment]:
    """Dark segments of one frame's darkness profile, found at several smoothing scales.

    Parameters
    ----------
    profiles : sequence of 1-D arrays
        The baseline-corrected darkness profile of the frame smoothed along x at
        increasing scales (a single array is accepted). Coarse scales find weak,
        wide (motion-blurred) zones; the finest scale at which a zone is clearly
        significant (peak >= 2 levels) gives its edges (at half its peak).
    levels : sequence of float
        Detection level for each profile (a multiple of its noise).
    frame, t : int, float
        The frame index and time the segments are labelled with.
    min_len : int
        Shortest run kept (px).
    close_gap : int
        Runs separated by at most this many px are one (a zone split by noise).

    Returns
    -------
    list of Segment

    Examples
    --------
    >>> p = np.zeros(40); p[10:20] = 1.0
    >>> [(s.lead_lo, s.lead_hi) for s in find_segments(p, 0.1, frame=0, t=0.0)]
    [(9.5, 19.5)]
    """
    if isinstance(profiles, np.ndarray) and profiles.ndim == 1:
        profiles, levels = [profiles], [levels]
    P = [np.asarray(p, float)[None, :] for p in profiles]
    return find_segments_block(P, levels, [frame], [t], min_len=min_len, close_gap=close_gap)[0]


def find_segments_block(profiles, levels, frames, times, *, min_len: int = 2,
                        close_gap: int = 3) -> list[list[Segment]]:
    """:func:`find_segments` for a block of frames at once (vectorised over the block).

    Parameters
    ----------
    profiles : sequence of 2-D arrays (n_rows, width)
        One per smoothing scale, the rows of a block of frames.
    levels : sequence of float
        Detection level of each profile.
    frames, times : sequences (n_rows,)
        Frame index and time of each row (the segments' labels).
    min_len, close_gap : int
        As :func:`find_segments`.

    Returns
    -------
    list of list of Segment
        One list per row: the same as :func:`find_segments` on each row.

    Examples
    --------
    >>> P = np.zeros((2, 40)); P[1, 5:9] = 1.0
    >>> [len(s) for s in find_segments_block([P], [0.1], [0, 1], [0.0, 1e-3])]
    [0, 1]
    """
    P = [np.asarray(p) for p in profiles]
    B, w = P[0].shape
    out: list[list[Segment]] = [[] for _ in range(B)]
    lv = [np.float64(x) for x in levels]      # the levels are compared in float64 (above_level)
    rr, ss, ee = _runs(P, lv, close_gap, min_len)
    if not rr.size:
        return out
    runs = _gather_runs(P, rr, ss, ee)
    found = _edge_scale_peaks(runs, lv)
    if found is None:
        return out
    sel, kc, peak, ip = found
    rr, ss, ee = rr[sel], ss[sel], ee[sel]
    half = 0.5 * peak
    # half-peak crossings on the chosen profile: walk out from the peak (all runs in step)
    lo = np.empty(rr.size)
    hi = np.empty(rr.size)
    for k in np.unique(kc):
        m = kc == k
        flat = P[k].reshape(-1)
        rb = rr[m] * w
        lo[m] = walk_half_peak(flat, rb, ip[m], -1, half[m], w)
        hi[m] = walk_half_peak(flat, rb, ip[m], +1, half[m], w)
    m0, xm, xr = _centroids(P, runs, sel, rr, ss, ee, lo, hi, ip)
    fr = [int(f) for f in frames]
    tm = [float(t) for t in times]
    touch = (ss == 0) | (ee == w)
    # plain Python floats for the segment objects (numpy scalar access is slow)
    for r, lo_j, hi_j, xm_j, pk_j, m_j, xr_j, tc_j in zip(rr.tolist(), lo.tolist(), hi.tolist(), xm.tolist(),
                                                          peak.tolist(), m0.tolist(), xr.tolist(), touch.tolist()):
        out[r].append(Segment(fr[r], tm[r], lo_j, hi_j, xm_j, pk_j, m_j, xr_j, tc_j))
    return out


def _runs(P, lv, close_gap: int, min_len: int):
    """The runs above the level at any scale: (row, start, end) arrays, sorted by row then x,
    gaps of at most ``close_gap`` closed, runs shorter than ``min_len`` dropped."""
    B, w = P[0].shape
    above = above_level(P[0], lv[0])
    for k in range(1, len(P)):
        above |= above_level(P[k], lv[k])
    if not above.any():
        return np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0, np.int64)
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
    return rr[keep], ss[keep], ee[keep]


def _gather_runs(P, rr, ss, ee) -> dict:
    """The pixels of all runs as one compact array per scale, with the bookkeeping to
    address them (run lengths, offsets, x of each pixel)."""
    w = P[0].shape[1]
    lens = ee - ss
    offs = np.zeros(lens.size, np.int64)
    np.cumsum(lens[:-1], out=offs[1:])
    npix = int(lens.sum())
    ar = np.arange(npix)
    x_off = ss - offs                  # pixel i of the compact arrays is at x = x_off[run] + i
    pix = np.repeat(rr * w + x_off, lens) + ar
    # gathered in the profiles' own precision: maxima and equality tests are exact in it
    # (the same values as in float64); float64 only where sums are made
    V = np.empty((len(P), npix), np.result_type(*P))                        # (K, n_pix)
    for k, p in enumerate(P):
        p = p.reshape(-1)
        if p.dtype == V.dtype:
            np.take(p, pix, out=V[k])      # no temporary
        else:
            V[k] = p[pix]
    return {"V": V, "lens": lens, "offs": offs, "npix": npix, "ar": ar, "x_off": x_off}


def _edge_scale_peaks(runs: dict, lv):
    """Per run, the edge scale (the finest at which its peak is >= 2 levels), that peak and
    its first position; only the runs that have one (None if none has)."""
    V, lens, offs, npix, ar = runs["V"], runs["lens"], runs["offs"], runs["npix"], runs["ar"]
    peaks_v = np.maximum.reduceat(V, offs, axis=1)                      # (K, n_runs)
    peaks = peaks_v.astype(np.float64)
    ok = peaks >= 2.0 * np.array(lv, float)[:, None]
    sel = np.flatnonzero(ok.any(axis=0))
    if not sel.size:
        return None
    kc_all = np.argmax(ok, axis=0)
    # first position of the chosen profile's peak in each run (as np.argmax)
    vsel = V.reshape(-1)[np.repeat(kc_all * npix, lens) + ar]
    pk_v = peaks_v[kc_all, np.arange(lens.size)]
    hit = np.flatnonzero(vsel == np.repeat(pk_v, lens))
    rid = np.repeat(np.arange(lens.size), lens)[hit]
    firsts = hit[np.r_[True, rid[1:] != rid[:-1]]]
    # every run has its maximum, so ``firsts`` has one entry per run
    ip = runs["x_off"][sel] + firsts[sel]          # = ss + (firsts - offs)
    return sel, kc_all[sel], pk_v.astype(np.float64)[sel], ip


def _centroids(P, runs: dict, sel, rr, ss, ee, lo, hi, ip):
    """Darkness-weighted centroids: the finest profile over the half-peak span (with its
    integrated darkness), the coarsest over the whole run."""
    w = P[0].shape[1]
    K = len(P)
    fa = np.where(np.isfinite(lo), np.floor(np.nan_to_num(lo)), 0).astype(np.int64)
    fb = np.where(np.isfinite(hi), np.ceil(np.nan_to_num(hi)) + 1, w).astype(np.int64)
    m0, mx0 = _span_moments(P[0], rr, fa, fb, w)
    if K == 1:
        mK, mxK = _span_moments(P[0], rr, ss, ee, w)
    else:
        # the coarsest profile over the runs: its pixels are already gathered
        lens, offs = runs["lens"], runs["offs"]
        vK = np.clip(runs["V"][K - 1].astype(np.float64), 0, None)
        xs = np.repeat(runs["x_off"], lens) + runs["ar"]       # = pix % w (an integer division less)
        mK = np.add.reduceat(vK, offs)[sel]
        mxK = np.add.reduceat(vK * xs, offs)[sel]
    ipf = ip.astype(np.float64)
    xm = np.where(m0 > 0, mx0 / np.where(m0 > 0, m0, 1.0), ipf)
    xr = np.where(mK > 0, mxK / np.where(mK > 0, mK, 1.0), ipf)
    return m0, xm, xr


def above_level(p: np.ndarray, level: np.float64) -> np.ndarray:
    """``p > level`` compared in float64, without casting a float32 ``p`` to float64.

    For float32 values x, ``x > L`` (L float64) holds exactly when x is above the
    largest float32 not above L (no float32 lies between it and L): the same booleans
    from a float32 comparison.

    Examples
    --------
    >>> above_level(np.array([0.1, 0.2], np.float32), np.float64(0.1)).tolist()
    [True, True]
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


def walk_half_peak(flat: np.ndarray, rowbase: np.ndarray, ip: np.ndarray, step: int,
                   half: np.ndarray, w: int) -> np.ndarray:
    """Half-peak crossings of many runs at once.

    From ``ip`` (position in a row of ``flat`` starting at ``rowbase``, rows ``w``
    long) walk by ``step`` (+1 or -1) while the profile stays above ``half``; the
    crossing is sub-pixel by linear interpolation, NaN when the zone reaches the
    row's border (the edge is outside the view).

    Examples
    --------
    >>> p = np.array([0.0, 0.0, 1.0, 1.0, 0.0])
    >>> walk_half_peak(p, np.array([0]), np.array([2]), +1, np.array([0.5]), 5).tolist()
    [3.5]
    """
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
