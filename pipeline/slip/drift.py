"""V0 from the images: the texture's drift over whole stick-slip cycles, chained wave by wave.

Between two stick phases the interface has slipped by the unit slip of the
wave(s) in between (plus any creep). The drift over the recording is the sum of
these steps, each registered between the first clean frames of one stick phase
and those of the next: one step spans one cycle, so it stays well inside the
registration search however long the train is. A step whose match is not
unambiguous (no clear single correlation peak, or windows that disagree) breaks
the chain; V0 comes from the longest unbroken run of steps, or is NaN — never
a spurious match.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._stats import mad, median_1d
from ..masks import MaskModel
from .framecache import FrameCache
from .registration import prepare_texture, robust_z, shift_scores, texture_shift
from .windows import clean_frames

__all__ = ["DriftMatch", "texture_drift_v0", "stick_phases", "register_step"]

_NAN2 = (float("nan"), float("nan"))


@dataclass(frozen=True)
class DriftMatch:
    """When a registered step between two stick phases counts as unambiguous.

    Attributes
    ----------
    peak_ratio : float
        The summed robust z-score of the common shift must beat every shift more
        than 3 px away by this factor (a texture matched against itself gives a
        single peak; periodic or featureless texture gives several of similar height).
    window_spread_px : float
        ... and (nearly) all its windows, refined to sub-pixel, must agree with
        their median within this (px): a wave nucleated inside the view slips only
        part of it.
    window_agree_fraction : float
        The fraction of windows that must agree so.
    """

    peak_ratio: float = 1.5
    window_spread_px: float = 1.0
    window_agree_fraction: float = 0.8


def stick_phases(covered: np.ndarray) -> list[np.ndarray]:
    """Runs of frames (index arrays, in time order) in which no wave covers the view.

    Examples
    --------
    >>> cov = np.zeros((10, 4), bool); cov[3:5, 1] = True; cov[7, 0] = True
    >>> [r.tolist() for r in stick_phases(cov)]
    [[0, 1, 2], [5, 6], [8, 9]]
    """
    clean = clean_frames(covered, 0, covered.shape[1])
    idx = np.flatnonzero(clean)
    if idx.size == 0:
        return []
    return np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)


def register_step(mm: MaskModel, cache: FrameCache, fb, fa, *, search: int | None = None,
                  match: DriftMatch = DriftMatch()):
    """Texture displacement (px along the strip, +x positive) from frames ``fb`` to ``fa``.

    Windows across the view vote (robust z-scores of their correlation) for a
    common integer shift within ``±search`` (default 3/8 of the view); each window
    refines it to sub-pixel.

    Returns
    -------
    shift_px, stderr_px : float
        Median of the windows' shifts and its standard error; NaN when the
        match is ambiguous (see :class:`DriftMatch`).

    Examples
    --------
    >>> from pipeline.measure import ArrayRecording
    >>> from pipeline.masks import build_mask_model
    >>> rng = np.random.default_rng(0)
    >>> tex = np.repeat(rng.normal(size=(16, 130)), 2, axis=1)       # a texture 260 px long
    >>> img = np.full((3, 40, 200), 300.0)
    >>> img[:2, 12:28] = 2000 * (1 + 0.1 * tex[:, 20:220])            # frames 0, 1
    >>> img[2, 12:28] = 2000 * (1 + 0.1 * tex[:, 14:214])             # moved by +6 px
    >>> rec = ArrayRecording(img.astype(np.uint16), 1e-6, 1e-3)
    >>> mm = build_mask_model(rec)
    >>> s, se = register_step(mm, FrameCache(rec, mm, 0, 40, gains=np.ones(3)), [0], [2])
    >>> round(s)
    6
    """
    ch = mm.channel
    w = ch.width
    xs = np.array([0.0, w - 1.0])
    ra = int(np.ceil(max(ch.line_rows(0.12, xs)))) - cache.r0
    rb = int(np.floor(min(ch.line_rows(0.88, xs)))) + 1 - cache.r0
    if rb - ra < 4:
        return _NAN2
    search = max(int(0.375 * w), 8) if search is None else int(search)
    ib = cache.mean(list(fb))
    ia = cache.mean(list(fa))
    win = int(np.clip(w // 5, 32, 96))
    cands, Z = _window_scores(mm, cache.r0, ib, ia, ra, rb, win, search)
    if not Z:
        return _NAN2
    zsum = np.sum(Z, axis=0)
    j_ref = int(np.argmax(zsum))
    far = np.abs(np.arange(zsum.size) - j_ref) > 3
    if not zsum[j_ref] > 0 or (far.any() and zsum[j_ref] < match.peak_ratio * max(np.max(zsum[far]), 0.0)):
        return _NAN2
    shifts = _refined_shifts(mm, cache.r0, ib, ia, ra, rb, win, cands, j_ref, search)
    if not shifts or abs(np.median(shifts) - (j_ref - search) * ch.cos_tilt) > 3:
        return _NAN2
    s = np.asarray(shifts)
    med = float(median_1d(s))
    spread = float(mad(s, centre=med)) if s.size >= 3 else 0.0
    if np.mean(np.abs(s - med) <= match.window_spread_px) < match.window_agree_fraction:
        return _NAN2
    # overlapping windows (half a window apart) are not independent: count them half.
    # Floor for sub-pixel interpolation bias of the registration
    n_eff = max(1.0, 0.5 * s.size)
    se = float(np.hypot(1.2533 * max(spread, 0.02) / np.sqrt(n_eff), 0.02))
    return med, se


def _window_scores(mm: MaskModel, r0: int, ib, ia, ra: int, rb: int, win: int, search: int, y_pad: int = 2):
    """Windows ``win`` px wide, half a window apart across the view: each one's coarse
    scores and row shifts for x-shifts in ``±search`` against the whole after-image
    (``(xa, valid, scores, dys)``), and the robust z-scores of those with enough scores."""
    w = mm.channel.width
    r_lo, r_hi = max(ra - y_pad, 0), min(rb + y_pad, ia.shape[0])
    wide = prepare_texture(ia[r_lo:r_hi], None, taper=False)
    keep = np.abs(np.arange(-w, w + 1)) <= search
    cands, Z = [], []
    for xa in range(0, w - win + 1, max(win // 2, 1)):
        valid = mm.valid_mask[r0 + ra:r0 + rb, xa:xa + win]
        sc, dys = shift_scores(prepare_texture(ib[ra:rb, xa:xa + win], valid, taper=False), wide,
                               xa, ra - r_lo, w, y_trim=y_pad)
        sc, dys = sc[keep], dys[keep]
        cands.append((xa, valid, sc, dys))
        z = robust_z(sc)
        if z is not None:
            Z.append(z)
    return cands, Z


def _refined_shifts(mm: MaskModel, r0: int, ib, ia, ra: int, rb: int, win: int, cands, j_ref: int,
                    search: int) -> list[float]:
    """Each window's best integer match within ±2 px of the common one, refined to
    sub-pixel and projected on the strip's axis (px); windows whose match leaves the
    image or whose refinement moves more than 2 px are left out."""
    ch = mm.channel
    w = ch.width
    shifts = []
    for xa, valid, sc, dys in cands:
        lo, hi = max(j_ref - 2, 0), min(j_ref + 3, sc.size)
        loc = sc[lo:hi]
        if not np.isfinite(loc).any():
            continue
        j = lo + int(np.nanargmax(loc))
        kx, ky = j - search, int(dys[j])
        if not (0 <= xa + kx and xa + win + kx <= w and 0 <= ra + ky and rb + ky <= ia.shape[0]):
            continue
        va = mm.valid_mask[r0 + ra + ky:r0 + rb + ky, xa + kx:xa + win + kx]
        ry, rx, _ = texture_shift(prepare_texture(ib[ra:rb, xa:xa + win], valid),
                                  prepare_texture(ia[ra + ky:rb + ky, xa + kx:xa + win + kx], valid & va))
        if abs(rx) <= 2 and abs(ry) <= 2:
            shifts.append(((kx + rx) + (ky + ry) * ch.slope) * ch.cos_tilt)
    return shifts


def texture_drift_v0(mm: MaskModel, times: np.ndarray, covered: np.ndarray,
                     cache: FrameCache, *, n_avg: int = 4,
                     match: DriftMatch = DriftMatch()) -> tuple[float, float, float]:
    """V0 from the texture's drift over whole stick-slip cycles, chained over the stick phases.

    Each step registers the first ``n_avg`` frames of a stick phase (just after a
    wave that crossed the whole view) against those of the next one; the steps are
    summed over the longest run of unambiguous steps, and divided by the time
    between its two ends.

    Parameters
    ----------
    mm : MaskModel
    times : ndarray (n_frames,)
        Frame times (s).
    covered : ndarray (n_frames, width) bool
        Columns covered by a wave zone, per frame (:func:`pipeline.slip.coverage`).
    cache : FrameCache
    n_avg : int
        Frames averaged at each end of a step.
    match : DriftMatch
        When a step counts as unambiguous.

    Returns
    -------
    v_px_s : float
        Drift speed along the strip (px/s, signed along +x); NaN when fewer than
        two stick phases follow a wave, or no step matched unambiguously.
    span_s : float
        Time span of the chain used (s).
    stderr_px_s : float
        Standard error of ``v_px_s`` (the steps' errors in quadrature over the span).

    Examples
    --------
    >>> from pipeline.measure import ArrayRecording
    >>> from pipeline.masks import build_mask_model
    >>> img = np.full((6, 40, 64), 200, np.uint16); img[:, 12:28] = 2000
    >>> rec = ArrayRecording(img, 1e-6, 1e-3)
    >>> mm = build_mask_model(rec)
    >>> texture_drift_v0(mm, np.arange(6) * 1e-3, np.zeros((6, 64), bool),
    ...                  FrameCache(rec, mm, 0, 40, gains=np.ones(6)))
    (nan, nan, nan)
    """
    nan3 = (float("nan"), float("nan"), float("nan"))
    starts = _cycle_starts(covered, n_avg)
    if len(starts) < 2:
        return nan3
    steps = [register_step(mm, cache, a, b, match=match) for a, b in zip(starts[:-1], starts[1:])]
    i0, i1 = _longest_run([bool(np.isfinite(s)) for s, _ in steps])
    if i1 <= i0:
        return nan3
    total = sum(steps[i][0] for i in range(i0, i1))
    var = sum(steps[i][1] ** 2 for i in range(i0, i1))
    t_at = [float(np.mean(times[st])) for st in starts]
    span = t_at[i1] - t_at[i0]
    if not span > 0:
        return nan3
    v = total / span
    se2 = var / span ** 2
    if i1 - i0 >= 2:
        # irregular wave times (the phase of each end within its cycle): the scatter of
        # the steps' own speeds, weighted by their durations
        dts = np.diff(t_at[i0:i1 + 1])
        vs = np.array([steps[i][0] for i in range(i0, i1)]) / dts
        se2 += float(np.sum(dts ** 2 * (vs - v) ** 2) / span ** 2) * (i1 - i0) / (i1 - i0 - 1)
    return float(v), float(span), float(np.sqrt(se2))


def _cycle_starts(covered: np.ndarray, n_avg: int) -> list[np.ndarray]:
    """The first ``n_avg`` frames of every stick phase that follows a wave which crossed
    the whole view (its cover touched both ends): the same phase of every cycle. After
    a wave nucleated (or stopped) inside the view the stick phase starts earlier or
    later in the cycle."""
    phases = stick_phases(covered)
    starts = []
    for p in phases:
        if p[0] == 0:
            continue
        prev = [q for q in phases if q[-1] < p[0]]
        busy = covered[(prev[-1][-1] + 1 if prev else 0):p[0]]
        if busy[:, 0].any() and busy[:, -1].any():
            starts.append(p[:n_avg])
    return starts


def _longest_run(ok: list[bool]) -> tuple[int, int]:
    """``(i0, i1)``: the first longest run of consecutive True, ``ok[i0:i1]`` ((0, 0) if none)."""
    best, run0 = (0, 0), None
    for i, good in enumerate(list(ok) + [False]):
        if good and run0 is None:
            run0 = i
        elif not good and run0 is not None:
            if i - run0 > best[1] - best[0]:
                best = (run0, i)
            run0 = None
    return best
