"""Unit slip Δx of a wave from the shift of the material texture between before and after it.

Points of the interface are stationary before and after a detachment wave and
have moved by the unit slip Δx once it has passed. For windows along x that the
wave fully crossed, we average a few *clean* frames (no dark zone in the window)
just before the zone reaches the window, and a few just after it (and its wake)
has left, and measure the texture's displacement between the two by sub-pixel
cross-correlation (:mod:`pipeline.slip.registration`). The displacement is
projected on the strip's axis (the strip may be tilted). Δx is the median over
windows, its standard error from their scatter (with a floor for the
registration's own precision).

The steps of :func:`measure_slip`, each a function here: plan the windows
(:func:`pipeline.slip.windows.texture_windows`), read their mean images
(:func:`_read_means`), find each window's integer shift (:func:`coarse_search`,
:func:`common_shift`, :func:`_pick_coarse`), refine it to sub-pixel
(:func:`_refine`) and combine the windows (:func:`_combine`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial

import numpy as np

from ..masks import MaskModel
from .framecache import FrameCache
from .._stats import mad, median_1d
from .registration import hann_taper, prepare_texture_stack, robust_z, shift_scores, texture_shift_stack
from .windows import TextureWindow, WaveGeometry, texture_windows, window_plan

__all__ = ["SlipWindow", "SlipResult", "measure_slip", "coarse_search", "common_shift"]

#: largest row shift (px) of a match: the strip may be slightly tilted or bent
Y_PAD = 2


@dataclass(frozen=True)
class SlipWindow:
    """One window's texture shift across a wave (px; rows in image coordinates).

    ``xa:xb`` the columns, ``rows`` the rows, ``frames_before``/``frames_after`` the
    frames averaged into the mean images ``before``/``after`` (the after-image at
    the window's own place), ``i_before``/``i_after`` the plan's frames;
    ``dy_px, dx_px`` the registered shift, ``s_px`` its projection on the strip's
    axis, ``quality`` the normalised correlation of the sub-pixel match and
    ``coarse_quality`` that of the integer match.
    """

    xa: int
    xb: int
    rows: tuple
    frames_before: list
    frames_after: list
    before: np.ndarray = field(repr=False)
    after: np.ndarray = field(repr=False)
    i_before: int = -1
    i_after: int = -1
    dy_px: float = float("nan")
    dx_px: float = float("nan")
    s_px: float = float("nan")
    quality: float = float("nan")
    coarse_quality: float = float("nan")


@dataclass(frozen=True)
class SlipResult:
    """The unit slip of one wave: ``dx_px`` (along the strip, signed along +x), its
    standard error, the number of windows combined, every registered window, and
    ``why``: how many windows were planned (``plans``), had clean frames on both
    sides (``with_clean_frames``), and were dropped for each reason."""

    dx_px: float
    dx_stderr_px: float
    n_windows: int
    windows: list
    why: dict


def measure_slip(rec, mm: MaskModel, geom: WaveGeometry, times: np.ndarray,
                 covered: np.ndarray, cache: FrameCache, *,
                 win: int | None = None, n_avg: int = 8, rows_frac=(0.12, 0.88),
                 two_stage: bool = True, refine_px: int = 8) -> SlipResult:
    """Unit slip of one wave from texture shifts in windows it crossed.

    For each window: the mean of up to ``n_avg`` clean frames just before the
    zone arrives and just after it (and its wake) left; a coarse integer shift
    by template matching of the before-window in a wider after-strip; windows
    disagreeing with the common shift of all windows, or whose displaced window
    would leave the image, are dropped; the rest are refined to sub-pixel precision.

    With ``two_stage`` the full shift range is searched only in a few windows spread
    along the crossing; when they agree on a common shift, the other windows are
    searched within ``refine_px`` of it. Whenever that shortcut is not trustworthy
    (the first windows disagree, a refined window's best match is not the common
    shift or correlates much worse than the first windows' matches, the final vote
    moves away) the windows concerned, or all, are searched over the full range:
    the result is that of the full search (``two_stage=False``) unless the
    band-pass of a narrower strip moves a window's integer match.

    Parameters
    ----------
    rec : Recording-like
        The recording (read through ``cache``).
    mm : MaskModel
        Channel geometry and valid mask.
    geom : WaveGeometry
        The wave.
    times : ndarray (n_frames,)
        Frame times (s).
    covered : ndarray (n_frames, width) bool
        Columns covered by some wave's zone, per frame (:func:`pipeline.slip.coverage`).
    cache : FrameCache
        The frames, flicker-corrected.
    win : int, optional
        Window width (px); default a fifth of the image, 48–96 px.
    n_avg : int
        Clean frames averaged on either side of the wave.
    rows_frac : (float, float)
        Fractions across the channel bounding the windows' rows.
    two_stage, refine_px
        The two-stage coarse search (above).

    Returns
    -------
    SlipResult

    Examples
    --------
    >>> from pipeline.measure import ArrayRecording
    >>> from pipeline.masks import build_mask_model
    >>> img = np.full((6, 40, 64), 200, np.uint16); img[:, 12:28] = 2000
    >>> rec = ArrayRecording(img, 1e-6, 1e-3)
    >>> mm = build_mask_model(rec)
    >>> g = WaveGeometry(0.0, 1e5, 0.0, 3.0, 0.0, 64.0, 0, 5)       # crosses in < 1 frame
    >>> r = measure_slip(rec, mm, g, np.arange(6) * 1e-3, np.zeros((6, 64), bool),
    ...                  FrameCache(rec, mm, 0, 40, gains=np.ones(6)))
    >>> r.n_windows, r.why["plans"]
    (0, 0)
    """
    w = mm.channel.width
    hw = geom.half_width
    if win is None:
        win = min(int(np.clip(w // 5, 48, 96)), w)
    # the slip is of the order of the zone width (paper); search generously
    search = int(max(3 * 2 * hw, 40))
    plans = window_plan(geom, times, w, win, max(4.0, 0.5 * hw), max(2.0 * hw, 12.0))
    cands = texture_windows(plans, mm, covered, (cache.r0, cache.r1), search=search, n_avg=n_avg,
                            rows_frac=rows_frac, y_pad=Y_PAD)
    load = partial(_read_means, cands, cache, search, w)
    # coarse integer shift: the before-window searched in a wider after-strip (the slip may
    # be comparable to the window: a windowed correlation alone fails)
    coarse_search(cands, search, y_pad=Y_PAD, two_stage=two_stage, refine_px=refine_px, load=load)
    load([])
    why = {"plans": len(plans), "with_clean_frames": len(cands), "not_common_slip": 0,
           "leaves_image": 0, "refine_failed": 0}
    k_ref = _pick_coarse(cands, search)
    windows = _refine(cands, mm, cache, k_ref, why) if k_ref is not None else []
    return _combine(windows, why)


def _read_means(cands: list[TextureWindow], cache: FrameCache, search: int, width: int,
                idx, k_lo: int | None = None, k_hi: int | None = None) -> None:
    """Read the mean images the windows ``idx`` need for x-shifts ``k_lo..k_hi`` (all of
    ``±search`` when None): their after-strips (rows with the row shifts a match may
    reach, columns those shifts reach) and, with them, the before-windows not yet read
    (of every window when ``idx`` is empty: the last call), every frame of one batch of
    requests read once. The strips are read as the search needs them: whole for the
    full range, only the columns near the common shift (and the window's own, for the
    particles) for the refined windows."""
    need_b = [i for i in (idx if len(idx) else range(len(cands))) if cands[i].before is None]
    reqs = [(cands[i].frames_before, (cands[i].ra, cands[i].rb), (cands[i].xa, cands[i].xb)) for i in need_b]
    todo = []
    for i in idx:
        c = cands[i]
        if k_lo is None:
            s0, s1 = max(0, c.xa - search), min(width, c.xb + search)
        else:
            s0, s1 = max(0, c.xa + min(k_lo, 0)), min(width, c.xb + max(k_hi, 0))
        if c.after is not None and c.s0 <= s0 and s1 <= c.s1:
            continue
        c.s0, c.s1 = s0, s1
        todo.append(i)
        reqs.append((c.frames_after, (c.a0, c.a1), (s0, s1)))
    if not reqs:
        return
    means = cache.means(reqs)
    n_b = len(need_b)
    if n_b:
        for i, m in zip(need_b, means[:n_b]):
            cands[i].before = m
        # band-pass the before-windows of equal shape together (the same as one by one)
        bps = _prep_batched([(cands[i].before, cands[i].valid) for i in need_b])
        for i, bp in zip(need_b, bps):
            cands[i].before_bp = bp
    for i, m in zip(todo, means[n_b:]):
        cands[i].after = m


def _prep_batched(items: list) -> list[np.ndarray]:
    """``prepare_texture(img, valid, taper=False)`` of ``(img, valid)`` items (``valid``
    may be None), the images of equal shape band-passed a few at a time in one stack
    (the same result as one by one)."""
    out: list = [None] * len(items)
    groups: dict = {}
    for i, (img, _) in enumerate(items):
        groups.setdefault(img.shape, []).append(i)
    for group in groups.values():
        for k in range(0, len(group), 4):        # a few at a time: bounded temporaries
            members = group[k:k + 4]
            stack = np.stack([items[i][0] for i in members])
            with_valid = items[members[0]][1] is not None
            valid = np.stack([items[i][1] for i in members]) if with_valid else None
            for i, pr in zip(members, prepare_texture_stack(stack, valid, taper=False)):
                out[i] = pr
    return out


def _scores_in(cands: list[TextureWindow], idx: list[int], search: int, y_pad: int,
               k_lo: int | None = None, k_hi: int | None = None) -> None:
    """Coarse scores of the windows ``idx`` for x-shifts ``k_lo..k_hi`` (all of
    ``±search`` when None): the after-strip's columns those shifts reach, band-passed,
    then :func:`shift_scores` (NaN at the shifts not searched)."""
    strips, cols = [], {}
    for i in idx:
        c = cands[i]
        strip = c.after[c.r_lo - c.a0:c.r_hi - c.a0]
        n0, n1 = 0, strip.shape[1]
        if k_lo is not None:
            n0 = max(n0, c.xa + k_lo - c.s0)
            n1 = min(n1, c.xb + k_hi - c.s0)
            if n1 - n0 < c.xb - c.xa:
                n0, n1 = 0, strip.shape[1]   # the range leaves the strip: search it all
        cols[i] = n0
        strips.append((strip[:, n0:n1], None))
    for i, wide in zip(idx, _prep_batched(strips)):
        c = cands[i]
        c.scores, c.dys = shift_scores(c.before_bp, wide, c.xa - c.s0 - cols[i], c.ra - c.r_lo, search,
                                      y_trim=y_pad)


def common_shift(cands: list[TextureWindow], search: int) -> int | None:
    """The common integer shift of the windows' coarse ``scores``: each window votes with
    its correlation in robust z-units (NaN shifts — not searched, or the match would
    leave the image — do not vote); None when no window has 5 scored shifts.

    Examples
    --------
    >>> from pipeline.slip.windows import TextureWindow
    >>> def tw(scores):
    ...     t = TextureWindow(0, 1, 0, 0, [], [], 0, 1, 0, 1, 0, 1, 0, 1, np.ones((1, 1), bool))
    ...     t.scores = np.asarray(scores, float)
    ...     return t
    >>> common_shift([tw([0, 1, 5, 1, 0]), tw([0, 2, 6, 1, 1])], 2)
    0
    """
    Z = [z for z in (robust_z(c.scores) for c in cands) if z is not None]
    total = np.sum(Z, axis=0) if Z else np.full(2 * search + 1, np.nan)
    return int(np.nanargmax(total)) - search if np.isfinite(total).any() else None


def _own_best(c: TextureWindow, search: int):
    """(shift, score) of a window's own best coarse match, or (None, nan)."""
    sc = c.scores
    if not np.isfinite(sc).any():
        return None, np.nan
    j = int(np.nanargmax(sc))
    return j - search, float(sc[j])


def coarse_search(cands: list[TextureWindow], search: int, *, y_pad: int = Y_PAD, two_stage: bool = True,
                  refine_px: int = 8, load=None, n_first: int = 4, tol: int = 2) -> None:
    """Set ``scores``/``dys`` of every window: the coarse correlation per x-shift in ``±search``.

    The full range in every window, or (``two_stage``) the full range in ``n_first``
    windows spread along the crossing and ``±refine_px`` around their common shift
    in the others, falling back to the full range wherever the common shift is not
    trustworthy (see :func:`measure_slip`).

    Parameters
    ----------
    cands : list of TextureWindow
        With ``before_bp``, and ``after`` unless ``load`` reads it.
    search : int
        Largest x-shift (px).
    y_pad : int
        Largest row shift of a match.
    two_stage : bool
        Search the full range only where needed.
    refine_px : int
        Half-width of the refined range (px).
    load : callable, optional
        ``load(idx, k_lo, k_hi)`` reads the windows' after-strips for those shifts
        (all of ``±search`` when ``k_lo`` is None); None: they are read.
    n_first : int
        Windows searched in full first.
    tol : int
        Distance (px) within which two integer matches agree.

    Examples
    --------
    >>> coarse_search([], 40)        # no window: nothing to search
    """
    def scores_in(idx, k_lo=None, k_hi=None):
        if load is not None:
            load(idx, k_lo, k_hi)
        _scores_in(cands, idx, search, y_pad, k_lo, k_hi)

    n = len(cands)
    if not two_stage or n < n_first + 3 or refine_px >= search:
        scores_in(list(range(n)))
        return
    first = sorted({int(round(q * (n - 1))) for q in np.linspace(0, 1, n_first)})
    scores_in(first)
    k1 = common_shift([cands[i] for i in first], search)
    rest = [i for i in range(n) if i not in first]
    if k1 is None:
        scores_in(rest)
        return
    bests = [_own_best(cands[i], search) for i in first]
    agree = [q for k, q in bests if k is not None and abs(k - k1) <= tol]
    if len(agree) < max(3, int(np.ceil(2 * len(first) / 3))):
        scores_in(rest)        # the first windows disagree
        return
    q_ref = float(np.median(agree))
    scores_in(rest, k1 - refine_px, k1 + refine_px)
    # a refined window whose best match (in its range) is not the common shift, or that
    # correlates much worse than the first windows: its true match may lie outside
    doubt = []
    for i in rest:
        k, q = _own_best(cands[i], search)
        if k is None or abs(k - k1) > tol or not q >= 0.5 * q_ref:
            doubt.append(i)
    if len(doubt) > max(1, len(rest) // 4):
        scores_in(rest)        # not one common shift: full search
        return
    if doubt:
        scores_in(doubt)
    k_ref = common_shift(cands, search)
    if k_ref is None or abs(k_ref - k1) > tol:
        scores_in([i for i in rest if i not in doubt])


def _pick_coarse(cands: list[TextureWindow], search: int) -> int | None:
    """The common slip of the windows (:func:`common_shift`), and each window's best
    integer match within ±2 px of it (``kx``, ``ky``, ``coarse_quality``; ``kx`` far
    off when the window has no score there)."""
    k_ref = common_shift(cands, search) if cands else None
    if k_ref is None:
        return None
    for c in cands:
        sc = c.scores
        lo, hi = k_ref - 2 + search, k_ref + 2 + search + 1
        loc = sc[max(lo, 0):min(hi, sc.size)]
        if not np.isfinite(loc).any():
            c.kx, c.ky, c.coarse_quality = 10 ** 6, 0, np.nan
            continue
        j = max(lo, 0) + int(np.nanargmax(loc))
        c.kx, c.ky, c.coarse_quality = j - search, int(c.dys[j]), float(sc[j])
    return k_ref


def _refine(cands: list[TextureWindow], mm: MaskModel, cache: FrameCache, k_ref: int,
            why: dict) -> list[SlipWindow]:
    """Sub-pixel shift of every window whose integer match is the common slip and stays
    in the image (the others counted in ``why``): the after-window taken where the
    texture went, so both overlap; windows of equal shape registered in one batch."""
    w = mm.channel.width
    fine = []
    for c in cands:
        ra, rb, ky, kx = c.ra, c.rb, c.ky, c.kx
        if abs(kx - k_ref) > 3:
            why["not_common_slip"] += 1
            continue
        if not (0 <= c.xa + kx and c.xb + kx <= w and 0 <= ra + ky and rb + ky <= cache.r1 - cache.r0):
            why["leaves_image"] += 1
            continue
        ia = c.after[ra + ky - c.a0:rb + ky - c.a0, c.xa + kx - c.s0:c.xb + kx - c.s0]
        va = mm.valid_mask[cache.r0 + ra + ky:cache.r0 + rb + ky, c.xa + kx:c.xb + kx]
        fine.append((c, ia, c.valid & va))
    reg = {}
    groups: dict = {}
    for j, (c, ia, v) in enumerate(fine):
        groups.setdefault(ia.shape, []).append(j)
    for members in groups.values():
        ias = prepare_texture_stack(np.stack([fine[j][1] for j in members]),
                                    np.stack([fine[j][2] for j in members]))
        pbs = np.stack([hann_taper(fine[j][0].before_bp) for j in members])
        for j, r in zip(members, texture_shift_stack(pbs, ias)):
            reg[j] = r
    ch = mm.channel
    out = []
    for j, (c, ia, v) in enumerate(fine):
        ry, rx, q = (float(t) for t in reg[j])
        if abs(rx) > 2 or abs(ry) > 2:
            why["refine_failed"] += 1
            continue  # inconsistent: registration failed in this window
        dy, dx = c.ky + ry, c.kx + rx
        s_along = (dx + dy * ch.slope) * ch.cos_tilt     # projection on the strip's axis
        after = c.after[c.ra - c.a0:c.rb - c.a0, c.xa - c.s0:c.xb - c.s0].copy()
        out.append(SlipWindow(c.xa, c.xb, (cache.r0 + c.ra, cache.r0 + c.rb), c.frames_before, c.frames_after,
                              c.before, after, c.i_before, c.i_after, dy, dx, s_along, q, c.coarse_quality))
    return out


def _combine(windows: list[SlipWindow], why: dict) -> SlipResult:
    """Δx: the median of the windows' shifts along the strip, after dropping those far
    from the others (failed registrations); its standard error from their scatter."""
    if not windows:
        return SlipResult(np.nan, np.nan, 0, [], why)
    s = np.array([r.s_px for r in windows])
    med = float(median_1d(s))
    spread = mad(s, centre=med) if s.size >= 3 else 0.0
    keep = np.abs(s - med) <= max(4 * spread, 0.5) if s.size >= 3 else np.ones(s.size, bool)
    sk = s[keep]
    med = float(median_1d(sk))
    if sk.size >= 3:
        se = 1.2533 * float(np.std(sk, ddof=1)) / np.sqrt(sk.size)
    elif sk.size == 2:
        se = abs(sk[0] - sk[1]) / 2
    else:
        se = 0.15
    se = float(np.hypot(se, 0.03))   # floor: registration precision of the upsampled DFT
    return SlipResult(med, se, int(sk.size), windows, why)
