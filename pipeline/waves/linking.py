"""Linking per-frame segments into tracks, and joining or splitting tracks.

Fast waves jump far between frames (up to ~180 px per frame) and their bands are
not connected in space–time: a track with one point accepts any segment
overlapping it, else the nearest within ``max_jump_px``; a longer track predicts
its position from a straight line through its last points.
"""
from __future__ import annotations

import bisect
import math

import numpy as np

from .._stats import median_1d
from .linefit import fit_line
from .types import Segment, WaveTrack

__all__ = ["link_segments", "merge_fragments", "split_track", "track_centre", "segment_width"]

_NAN = float("nan")


def track_centre(seg: Segment, width_hint: float) -> float:
    """A segment's centre: mid-edges when seen whole, else an edge and half the width
    hint, else its darkness centroid.

    Examples
    --------
    >>> track_centre(Segment(0, 0.0, float("nan"), 30.0, 27.0, 1.0, 6.0), 8.0)    # left edge out of view
    26.0
    """
    if np.isfinite(seg.lead_lo) and np.isfinite(seg.lead_hi):
        return 0.5 * (seg.lead_lo + seg.lead_hi)
    if np.isfinite(seg.lead_lo) and np.isfinite(width_hint):
        return seg.lead_lo + 0.5 * width_hint
    if np.isfinite(seg.lead_hi) and np.isfinite(width_hint):
        return seg.lead_hi - 0.5 * width_hint
    return seg.x_mass


def segment_width(seg: Segment) -> float:
    """Distance between a segment's edges (NaN if one is outside the view).

    Examples
    --------
    >>> segment_width(Segment(0, 0.0, 10.0, 16.5, 13.0, 1.0, 6.0))
    6.5
    """
    return seg.lead_hi - seg.lead_lo if np.isfinite(seg.lead_lo) and np.isfinite(seg.lead_hi) else np.nan


def link_segments(segments_per_frame: list[list[Segment]], max_jump_px: float, *,
                  max_gap_frames: int = 2) -> list[WaveTrack]:
    """Link per-frame segments into tracks with a constant-velocity prediction.

    Parameters
    ----------
    segments_per_frame : list of list of Segment
        The segments of each frame, in frame order.
    max_jump_px : float
        How far a one-point track looks for its next segment (a fast wave jumps
        far between frames).
    max_gap_frames : int
        A track missing more consecutive frames than this ends.

    Returns
    -------
    list of WaveTrack
        In order of their first frame (not fitted yet).

    Examples
    --------
    >>> per = [[Segment(f, f * 1e-3, 10.0 + 3 * f, 16.0 + 3 * f, 13.0 + 3 * f, 1.0, 6.0)] for f in range(5)]
    >>> [len(tr.segments) for tr in link_segments(per, 50.0)]
    [5]
    """
    active: list[dict] = []
    done: list[dict] = []
    for i, segs in enumerate(segments_per_frame):
        if not segs and not active:
            continue
        still = []
        for tr in active:
            (done if i - tr["last"] > max_gap_frames + 1 else still).append(tr)
        active = still
        if not segs:
            continue
        info = []
        for s in segs:
            lo, hi = s.lead_lo, s.lead_hi
            c = 0.5 * (lo + hi) if math.isfinite(lo) and math.isfinite(hi) else None
            info.append((c, lo, hi, s.x_mass))
        cands = _candidates(active, info, segs[0].t, max_jump_px)
        used_s = _assign(cands, active, segs, info, i)
        for si, s in enumerate(segs):
            if si not in used_s:
                active.append(_new_track(s, i))
    done.extend(active)
    tracks = [WaveTrack(segments=tr["segs"]) for tr in done]
    tracks.sort(key=lambda tr: tr.segments[0].frame)
    return tracks


def _push_width(tr: dict, wv: float) -> None:
    """Add a width to a track's window of the last 20 and update its width hint: the
    median of the window's non-NaN widths (np.median's value), in plain Python: it is
    updated for every segment linked. The window's values are kept sorted as it
    slides: one insertion and one removal per new width."""
    widths, ws = tr["widths"], tr["ws"]
    widths.append(wv)
    if wv == wv:
        bisect.insort(ws, wv)
    if len(widths) > 20:
        old = widths.pop(0)              # the width leaving the window (21 -> 20)
        if old == old:
            del ws[bisect.bisect_left(ws, old)]
    n = len(ws)
    if not n:
        tr["wh"] = _NAN
    else:
        tr["wh"] = float(ws[n // 2]) if n % 2 else float((ws[n // 2 - 1] + ws[n // 2]) / 2)


def _xc_of(c, lo, hi, xm, wh):
    """:func:`track_centre` on plain floats (``c``: the mid-edges, or None)."""
    if c is not None:
        return c
    if math.isfinite(lo) and math.isfinite(wh):
        return lo + 0.5 * wh
    if math.isfinite(hi) and math.isfinite(wh):
        return hi - 0.5 * wh
    return xm


def _line_of(pts):
    """``np.polyfit(tt - tt[-1], xx, 1)`` over the last 12 points, closed form (plain
    floats, one pass; the times of a track increase, so the span is last - first):
    (slope, position at the last time, last time)."""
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


def _new_track(s: Segment, i: int) -> dict:
    tr = {"segs": [s], "pts": [(s.t, s.x_mass)], "widths": [], "ws": [], "last": i, "line": None}
    _push_width(tr, segment_width(s))
    return tr


def _candidates(active: list[dict], info: list[tuple], t_i: float, max_jump_px: float) -> list[tuple]:
    """Every (cost, track, segment) pairing of this frame with a cost below 1."""
    isfinite = math.isfinite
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
                tr["line"] = _line_of(pts)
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
                cost = abs(_xc_of(c, lo, hi, xm, wh) - pred) / gate
                if cost < 1.0:
                    cands.append((cost, ti, si))
        else:
            pred = pts[-1][1]
            gate = max_jump_px
            last = tr["segs"][-1]
            lo_l = last.lead_lo if isfinite(last.lead_lo) else -math.inf
            hi_l = last.lead_hi if isfinite(last.lead_hi) else math.inf
            for si, (c, lo, hi, xm) in enumerate(info):
                cost = abs(_xc_of(c, lo, hi, xm, wh) - pred) / gate
                if lo_l - 2 <= xm <= hi_l + 2:
                    cost = min(cost, 0.01)   # overlapping: the same zone
                if cost < 1.0:
                    cands.append((cost, ti, si))
    cands.sort()
    return cands


def _assign(cands: list[tuple], active: list[dict], segs: list[Segment], info: list[tuple], i: int) -> set:
    """Give each track its cheapest free segment (greedy, cheapest pairs first); the
    indices of the segments taken."""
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
        _push_width(tr, hi - lo if c is not None else _NAN)
        tr["pts"].append((s.t, _xc_of(c, lo, hi, xm, tr["wh"])))
        tr["line"] = None
        tr["last"] = i
    return used_s


def merge_fragments(tracks: list[WaveTrack], *, max_gap_frames: int = 6) -> list[WaveTrack]:
    """Join consecutive fragments of one wave (a few missed frames in between).

    A fragment of at least 3 segments is extended by a later track that starts at
    most ``max_gap_frames`` after it ends, where its fitted line predicts that
    track's first centre within max(5 px, 0.6 widths). The fragments are extended in
    place; the tracks that remain are returned.
    """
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
                wh = float(median_1d((hi - lo)[both])) if both.any() else 4.0
                # _track_xc of every segment (wh is finite)
                xm = np.array([s.x_mass for s in sg])
                xc = np.where(both, 0.5 * (lo + hi), np.where(flo, lo + 0.5 * wh, np.where(fhi, hi - 0.5 * wh, xm)))
                hit = (key, wh, fit_line(prev.times, xc))
                cache[id(prev)] = hit
            _, wh, f = hit
            if f is None:
                continue
            s0 = tr.segments[0]
            if abs(f.x(s0.t) - track_centre(s0, wh)) < max(5.0, 0.6 * wh):
                prev.segments.extend(tr.segments)
                merged = True
                break
        if not merged:
            out.append(tr)
            live.append(tr)
    return out


def split_track(tr: WaveTrack) -> list[WaveTrack] | None:
    """Split a track in two where two straight lines x(t) fit it best (None if it cannot be).

    A static dark spot (a particle that slipped) can capture a passing zone; the
    detection judges each piece on its own. The cut is searched from the fourth
    segment to the third last (every ``n // 40``-th position on long tracks).
    """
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
