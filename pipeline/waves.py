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
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import gaussian_filter1d, median_filter
from scipy.optimize import least_squares
from scipy.stats import t as student_t

__all__ = ["Segment", "WaveTrack", "LineFit", "find_segments", "link_segments", "fit_line",
           "detect_waves", "pair_xcorr_speed", "windowed_centroid_fit", "baseline_correct", "piecewise_baseline_correct", "noise_level"]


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
PIECEWISE_BASELINE = False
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
    and texture have slipped by Δx). ``laws`` are (x0, v, t_ref, half_width)
    of the waves found; frames while a zone covers the column are excluded and
    get the mean of the baselines before and after.
    """
    q = BASELINE_Q if q is None else q
    n, w = diagram.shape
    out = np.empty_like(diagram, dtype=np.float32)
    xs = np.arange(w, dtype=float)
    # passage intervals per wave and column
    spans = []
    for x0, v, t_ref, hw, t_lo, t_hi in laws:
        if v == 0:
            continue
        ta = t_ref + (xs - hw * np.sign(v) - x0) / v
        tb = t_ref + (xs + hw * np.sign(v) - x0) / v
        a = np.minimum(ta, tb)
        b = np.maximum(ta, tb)
        ok = (b >= t_lo) & (a <= t_hi)   # the wave was there (it may have entered mid-view)
        spans.append((a, b, ok))
    for x in range(w):
        col = diagram[:, x]
        cuts = []
        covered = np.zeros(n, bool)
        for a, b, ok in spans:
            if ok[x]:
                i0 = int(np.searchsorted(times, a[x]))
                i1 = int(np.searchsorted(times, b[x], side="right"))
                covered[i0:i1] = True
                cuts.append((i0, i1))
        if not cuts:
            out[:, x] = col - np.percentile(col, q)
            continue
        cuts.sort()
        edges = [0] + [c for ab in cuts for c in ab] + [n]
        bases = []
        for k in range(0, len(edges), 2):
            seg = col[edges[k]:edges[k + 1]]
            bases.append(np.percentile(seg, q) if seg.size >= 3 else np.nan)
        bases = np.array(bases, float)
        if np.all(np.isnan(bases)):
            bases[:] = np.percentile(col, q)
        # fill empty stick intervals from their neighbours
        for k in range(bases.size):
            if np.isnan(bases[k]):
                nb = [bases[j] for j in (k - 1, k + 1) if 0 <= j < bases.size and np.isfinite(bases[j])]
                bases[k] = np.mean(nb) if nb else np.nanmean(bases)
        base = np.empty(n)
        for k in range(0, len(edges), 2):
            base[edges[k]:edges[k + 1]] = bases[k // 2]
            if k + 2 < len(edges):
                base[edges[k + 1]:edges[k + 2]] = 0.5 * (bases[k // 2] + bases[k // 2 + 1])
        out[:, x] = col - base
    return out


def noise_level(diagram: np.ndarray) -> float:
    """Robust noise of a space–time diagram (MAD of the frame-to-frame differences / sqrt 2)."""
    d = np.diff(diagram, axis=0)
    if d.size == 0:
        return float(1.4826 * np.median(np.abs(diagram - np.median(diagram))))
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2))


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
    """
    if isinstance(profiles, np.ndarray) and profiles.ndim == 1:
        profiles, levels = [profiles], [levels]
    profiles = [np.asarray(p, float) for p in profiles]
    above = np.zeros(profiles[0].size, bool)
    for p, lv in zip(profiles, levels):
        above |= p > lv
    if not above.any():
        return []
    d = np.diff(np.concatenate([[0], above.astype(np.int8), [0]]))
    starts = list(np.nonzero(d == 1)[0])
    stops = list(np.nonzero(d == -1)[0])
    runs = []
    for s, e in zip(starts, stops):  # close small gaps (zone split by noise or a wrinkle)
        if runs and s - runs[-1][1] <= close_gap:
            runs[-1][1] = e
        else:
            runs.append([s, e])
    segs = []
    for s, e in runs:
        if e - s < min_len:
            continue
        # the edge scale: fine enough for the zone (about an eighth of the run), and
        # coarse enough that the peak is clearly significant; a symmetric smoothing
        # leaves the centre of a (motion-blurred, symmetric) zone where it is
        found = False
        for k, (p, lv) in enumerate(zip(profiles, levels)):
            if EDGE_SCALE_BY_RUN and k + 1 < len(profiles) and scales is not None \
                    and scales[k + 1] <= (e - s) / 8.0:
                continue
            seg = p[s:e]
            ip = s + int(np.argmax(seg))
            peak = float(p[ip])
            if peak >= 2.0 * lv:
                found = True
                break
        if not found:
            continue
        half = 0.5 * peak
        lo = _half_crossing(p, ip, -1, half)
        hi = _half_crossing(p, ip, +1, half)
        a = int(np.floor(lo)) if np.isfinite(lo) else 0
        b = int(np.ceil(hi)) + 1 if np.isfinite(hi) else p.size
        wgt = np.clip(profiles[0][a:b], 0, None)
        xm = float(np.sum(wgt * np.arange(a, b)) / wgt.sum()) if wgt.sum() > 0 else float(ip)
        pc = np.clip(profiles[-1][s:e], 0, None)
        xr = float(np.sum(pc * np.arange(s, e)) / pc.sum()) if pc.sum() > 0 else float(ip)
        segs.append(Segment(frame, float(t), lo, hi, xm, peak, float(wgt.sum()), xr,
                            bool(s == 0 or e == p.size)))
    return segs


# --------------------------------------------------------------------------- fitting
def fit_line(t: np.ndarray, x: np.ndarray, point_floor_px: float = 0.15) -> LineFit | None:
    """Robust (soft-L1) fit of x(t) = x0 + v (t - t_ref), with an honest standard error.

    The standard error uses the robust residual scale (at least ``point_floor_px``,
    the quantisation floor of a sub-pixel edge) and is inflated by
    ``(1 + rho) / (1 - rho)`` for a lag-1 autocorrelation ``rho`` of the residuals.
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    ok = np.isfinite(t) & np.isfinite(x)
    t, x = t[ok], x[ok]
    if t.size < 3 or np.ptp(t) <= 0:
        return None
    t_ref = float(np.mean(t))
    tt = t - t_ref
    v0, a0 = np.polyfit(tt, x, 1)
    r0 = x - (a0 + v0 * tt)
    scale = max(1.4826 * np.median(np.abs(r0 - np.median(r0))), point_floor_px)
    res = least_squares(lambda p: p[0] + p[1] * tt - x, [a0, v0], loss="soft_l1", f_scale=scale)
    a, v = res.x
    r = x - (a + v * tt)
    s = max(1.4826 * np.median(np.abs(r - np.median(r))), np.sqrt(np.mean(r ** 2)) * 0.0, point_floor_px)
    # robust scale can under-state with few points: use the larger of MAD and a trimmed rms
    if r.size >= 4:
        q = np.sort(np.abs(r))[: max(3, int(0.9 * r.size))]
        s = max(s, float(np.sqrt(np.mean(q ** 2))))
    rho = 0.0
    if r.size >= 6:
        rr = r - r.mean()
        den = float(np.sum(rr * rr))
        rho = float(np.sum(rr[1:] * rr[:-1]) / den) if den > 0 else 0.0
    infl = (1 + rho) / (1 - rho) if rho > 0 else 1.0
    infl = min(infl, float(r.size))
    stt = float(np.sum((tt - tt.mean()) ** 2))
    dof = max(r.size - 2, 1)
    dof_corr = np.sqrt(r.size / dof)
    # few points: the residual scale is itself uncertain; widen to Student's t
    t_corr = float(student_t.ppf(0.975, dof) / 1.959964)
    se = s * dof_corr * t_corr * np.sqrt(infl / stt)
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

    def width_hint(tr):
        # median of the last 20 finite widths, in plain Python (called per track and
        # frame: np.median's overhead dominated the linking); same value as np.median
        ws = sorted(x for x in tr["widths"][-20:] if math.isfinite(x))
        n = len(ws)
        if not n:
            return np.nan
        return float(ws[n // 2]) if n % 2 else float((ws[n // 2 - 1] + ws[n // 2]) / 2)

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
        cands = []
        for ti, tr in enumerate(active):
            pts = tr["pts"]
            wh = width_hint(tr)
            last = tr["segs"][-1]
            if len(pts) >= 2:
                tt = np.array([p[0] for p in pts[-12:]])
                xx = np.array([p[1] for p in pts[-12:]])
                v, a = np.polyfit(tt - tt[-1], xx, 1) if np.ptp(tt) > 0 else (0.0, xx[-1])
                dt = t_i - tt[-1]
                pred = a + v * dt
                gate = max(4.0, 0.6 * (wh if np.isfinite(wh) else 4.0), 0.35 * abs(v) * dt)
            else:
                pred = pts[-1][1]
                gate = max_jump_px
            lo_l = last.lead_lo if np.isfinite(last.lead_lo) else -np.inf
            hi_l = last.lead_hi if np.isfinite(last.lead_hi) else np.inf
            for si, s in enumerate(segs):
                cost = abs(_track_xc(s, wh) - pred) / gate
                if len(pts) < 2 and lo_l - 2 <= s.x_mass <= hi_l + 2:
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
            tr["segs"].append(s)
            tr["widths"].append(_seg_width(s))
            tr["pts"].append((s.t, _track_xc(s, width_hint(tr))))
            tr["last"] = i
        for si, s in enumerate(segs):
            if si not in used_s:
                active.append({"segs": [s], "pts": [(s.t, s.x_mass)], "widths": [_seg_width(s)],
                               "last": i})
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
            wh = np.nanmedian([_seg_width(s) for s in prev.segments]) if any(
                np.isfinite(_seg_width(s)) for s in prev.segments) else 4.0
            f = fit_line(prev.times, [_track_xc(s, wh) for s in prev.segments])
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


def detect_waves(darkness: np.ndarray, times_s: np.ndarray, line_darkness=(),
                 min_frames: int = 3, min_travel_px: float = 8.0, level: float | None = None,
                 max_jump_px: float | None = None,
                 scales_px=(2.0, 6.0, 16.0)) -> tuple[list[WaveTrack], dict]:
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
    D = baseline_correct(darkness)
    lines = [(name, baseline_correct(arr)) for name, arr in line_darkness]
    accepted, info = _detect_pass(D, lines, times_s, scales, level, min_frames, min_travel_px, max_jump_px)
    del D, lines     # the fast pass works on other diagrams: free these (memory)
    if FAST_PASS and n_frames >= 4:
        # fast waves: in the frame-to-frame difference only what became dark since the
        # previous frame remains — the moving zone, without its slowly fading wake
        # (which can be darker than a motion-blurred zone) and without static texture
        def dif(a):
            d = np.zeros_like(a, dtype=np.float32)
            d[1:] = a[1:] - a[:-1]
            # a running median along x removes what is narrow (particles that jumped by
            # the slip, wake patches) and keeps the wide, shallow smear of a fast zone
            return median_filter(d, size=(1, FAST_MEDIAN_PX), mode="nearest")
        Dd = dif(darkness)
        lines_d = [(name, dif(arr)) for name, arr in line_darkness]
        acc_d, info_d = _detect_pass(Dd, lines_d, times_s, scales, None, min_frames, min_travel_px,
                                     max_jump_px, centroid=FAST_CENTROID)
        dt = float(np.median(np.diff(times_s)))
        fast = []
        for tr in acc_d:
            wd = tr.width_px if np.isfinite(tr.width_px) else 4.0
            if abs(tr.v_px_s) * dt < max(0.5 * wd, 4.0):
                continue      # slow: the plain diagram measures it (the difference only has edges)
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
                _xcorr_check(tr, [Dd] + [arr for _, arr in lines_d], times_s)
        accepted = _drop_wakes(accepted, times_s, info)
        if XCORR_COMBINE_PX is not None:
            for tr in accepted:
                if tr.source == "diagram" and abs(tr.v_px_s) * dt >= XCORR_COMBINE_PX:
                    _xcorr_combine(tr, [Dd] + [arr for _, arr in lines_d], times_s)
    if accepted and PIECEWISE_BASELINE:
        laws = [_law(tr) for tr in accepted]
        D2 = piecewise_baseline_correct(darkness, times_s, laws)
        lines2 = [(name, piecewise_baseline_correct(arr, times_s, laws)) for name, arr in line_darkness]
        acc2, info2 = _detect_pass(D2, lines2, times_s, scales, level, min_frames, min_travel_px, max_jump_px)
        info2["pass1_n"] = len(accepted)
        accepted, info = acc2, info2
    return accepted, info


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
    t = tr.times
    # the zone's extent is known while it was seen; extend by its own crossing time
    pad = (2 * hw) / max(abs(f.v), 1e-12)
    return (f.x0, f.v, f.t_ref, hw, float(t.min()) - pad, float(t.max()) + pad)


def _detect_pass(D, line_D, times_s, scales, level, min_frames, min_travel_px, max_jump_px,
                 centroid: bool = False):
    """One detection pass: segments at several scales, linking, fits and acceptance."""
    n_frames, w = D.shape
    sigma = noise_level(D)
    if level is None:
        level = max(6.0 * sigma, 0.02)
    # multi-scale: a blurred fast zone is wide and shallow, smoothing along x keeps
    # its darkness and lowers the noise
    Ds, levels = [], []
    for sc in scales:
        Dsc = D if sc == 0 else gaussian_filter1d(D, sc, axis=1, mode="nearest")
        Ds.append(Dsc)
        levels.append(level if sc == 0 else max(6.0 * noise_level(Dsc), 0.01))
    segs = [find_segments([d[i] for d in Ds], levels, i, times_s[i], scales=scales) for i in range(n_frames)]
    tracks = _merge_fragments(link_segments(segs, max_jump_px))
    info = {"level": float(level), "levels": [float(x) for x in levels], "noise": float(sigma),
            "n_candidates": len(tracks), "rejected": {}}
    lines = []
    for name, Dl in line_D:
        lines.append((name, _Scales(Dl, scales)))
    accepted = []
    todo = [(tr, 0) for tr in tracks]
    while todo:
        tr, depth = todo.pop()
        if centroid:
            _use_run_centroid(tr)
        why = _fit_track(tr, w, lines, level, min_frames, min_travel_px)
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
    """A diagram smoothed along x at several scales, computed on first use (memory)."""

    def __init__(self, D: np.ndarray, scales):
        self.D, self.scales, self._c = D, list(scales), {}

    def __getitem__(self, k: int):
        if k not in self._c:
            sc = self.scales[k]
            Ds = self.D if sc == 0 else gaussian_filter1d(self.D, sc, axis=1, mode="nearest")
            self._c[k] = (sc, Ds, max(6.0 * noise_level(Ds), 0.02))
        return self._c[k]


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


def _drop_wakes(accepted, times_s, info):
    """A '+' wave leaves a wake of imperfect contact that fades; its patches can line up
    into a weak "band" behind it: drop a weaker track that lives in a stronger one's wake."""
    accepted = sorted(accepted, key=lambda q: -sum(s.mass for s in q.segments))
    kept = []
    for tr in accepted:
        if any(_in_wake(tr, k, times_s) for k in kept):
            info["rejected"]["in the wake of a stronger wave"] = \
                info["rejected"].get("in the wake of a stronger wave", 0) + 1
        else:
            kept.append(tr)
    kept.sort(key=lambda q: q.segments[0].frame)
    return kept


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


def _in_wake(tr: WaveTrack, strong: WaveTrack, times_s: np.ndarray, compare_mass: bool = True) -> bool:
    """True when most of ``tr``'s segments lie behind ``strong``'s zone, in its wake."""
    f = strong.fits["centre"]
    v = f.v
    hw = 0.5 * (strong.width_px if np.isfinite(strong.width_px) else 4.0)
    t_first = strong.times.min()
    dt = float(np.median(np.diff(times_s))) if times_s.size > 1 else 0.0
    t_end = strong.times.max() + WAKE_FRAMES * dt
    inside = 0
    for s in tr.segments:
        if not (t_first <= s.t <= t_end):
            continue
        xc = float(f.x(s.t))
        behind = (xc - s.x_mass) * np.sign(v)          # > 0: behind the zone
        reach = abs(v) * min(s.t - t_first, WAKE_FRAMES * dt) + 2 * hw
        if -hw <= behind <= reach:
            inside += 1
    weaker = sum(q.mass for q in tr.segments) < sum(q.mass for q in strong.segments)
    return inside >= 0.5 * len(tr.segments) and (weaker or not compare_mass)


def _fit_track(tr: WaveTrack, w: int, lines, level: float, min_frames: int,
               min_travel_px: float) -> str | None:
    """Fit a candidate track; return a rejection reason or None."""
    if len(tr.segments) < min_frames:
        return "seen in fewer than 3 frames"
    t = tr.times
    lo = np.array([s.lead_lo for s in tr.segments])
    hi = np.array([s.lead_hi for s in tr.segments])
    both = np.isfinite(lo) & np.isfinite(hi)
    widths = hi - lo
    width = float(np.nanmedian(widths[both])) if both.any() else np.nan
    tr.width_px = width
    tr.width_int_px = float(np.median([s.mass for s in tr.segments]))
    xc = np.where(both, 0.5 * (lo + hi), np.nan)
    fits = {}
    f_c = fit_line(t[both], xc[both]) if both.sum() >= 3 else None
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
    travel = abs(f_c.v) * np.ptp(t)
    if travel < max(min_travel_px, 0.5 * (width if np.isfinite(width) else 0)):
        return "did not move coherently (travel too small)"
    if f_c.resid_scale > max(2.0, 0.15 * travel):
        return "inconsistent velocity"
    if not abs(f_c.v) > 4 * f_c.se_v:
        return "speed not significant"
    # lines P1-P3: edges near the channel track
    hw = 0.5 * (width if np.isfinite(width) else 4.0)
    margin = max(4.0, 0.5 * hw + 2)
    for name, versions in lines:
        # the finest smoothing scale that is small against the (blurred) zone
        k_ok = [k for k, sc in enumerate(versions.scales) if sc <= 0.25 * max(2 * hw, 1.0)] or [0]
        _, Dl, lv = versions[k_ok[-1]]
        llo, lhi = [], []
        for s in tr.segments:
            xp = float(f_c.x(s.t))
            a, b, _ = _edges_near(Dl[s.frame], xp, hw, margin, lv)
            llo.append(a)
            lhi.append(b)
        llo, lhi = np.array(llo), np.array(lhi)
        ok = np.isfinite(llo) & np.isfinite(lhi)
        if ok.sum() >= 3:
            fl = fit_line(t[ok], 0.5 * (llo[ok] + lhi[ok]))
            if fl is not None:
                fits[name] = fl
    # a detached zone spans the whole channel width (the band is seen on every line,
    # as in the paper's P1-P3); a marker or dirt particle darkens only some lines
    if len(lines) >= 2:
        depth = []
        for name, versions in lines:
            _, Dl, lv = versions[min(2, len(versions.scales) - 1)]
            vals = []
            for s in tr.segments:
                xp = float(f_c.x(s.t))
                a = int(max(0, np.floor(xp - hw - margin)))
                b = int(min(Dl.shape[1], np.ceil(xp + hw + margin) + 1))
                if b > a:
                    vals.append(float(np.max(Dl[s.frame, a:b])))
            depth.append(float(np.median(vals)) if vals else 0.0)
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
