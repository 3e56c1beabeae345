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

The coarse shift search covers the whole range only in a few windows and near
their common shift in the others, falling back to the whole range wherever the
windows do not agree.
"""
from __future__ import annotations

import numpy as np

from ..masks import MaskModel
from .framecache import FrameCache
from .registration import hann_taper, prepare_texture_stack, shift_scores, texture_shift_stack
from .windows import WaveGeometry, _pick, clean_frames, window_plan

__all__ = ["measure_slip"]


def measure_slip(rec, mm: MaskModel, geom: WaveGeometry, times: np.ndarray,
                 covered: np.ndarray, cache: FrameCache, *,
                 win: int | None = None, n_avg: int = 8, rows_frac=(0.12, 0.88),
                 two_stage: bool = True, refine_px: int = 8) -> dict:
    """Unit slip of one wave from texture shifts in windows it crossed.

    For each window: the mean of up to ``n_avg`` clean frames just before the
    zone arrives and just after it (and its wake) left; a coarse integer shift
    by template matching of the before-window in a wider after-strip; windows
    disagreeing with the best-matching window, or whose displaced window would
    leave the image, are dropped; the rest are refined to sub-pixel precision.

    With ``two_stage`` the full shift range is searched only in a few windows spread
    along the crossing; when they agree on a common shift, the other windows are
    searched within ``refine_px`` of it. Whenever that shortcut is not trustworthy
    (the first windows disagree, a refined window's best match is not the common
    shift or correlates much worse than the first windows' matches, the final vote
    moves away) the windows concerned, or all, are searched over the full range:
    the result is that of the full search (``two_stage=False``) unless the
    band-pass of a narrower strip moves a window's integer match.

    Returns
    -------
    dict
        ``dx_px`` (along the strip, signed along +x), ``dx_stderr_px``, ``n_windows``,
        ``windows`` (list of per-window dicts: frames, shifts, the before/after
        mean images used by :func:`pipeline.tracks.particle_step`).
    """
    ch = mm.channel
    w = ch.width
    hw = geom.half_width
    if win is None:
        win = int(np.clip(w // 5, 48, 96))
        win = min(win, w)
    # the slip is of the order of the zone width (paper); search generously
    search = int(max(3 * 2 * hw, 40))
    guard = max(4.0, 0.5 * hw)
    wake = max(2.0 * hw, 12.0)
    plans = window_plan(geom, times, w, win, guard, wake)
    slope = ch.slope
    cos = ch.cos_tilt
    y_pad = 2
    cands = []
    for p in plans:
        clean = clean_frames(covered, p["xa"] - 2, p["xb"] + 2)
        fb = _pick(clean, p["i_before"], -1, n_avg)
        fa = _pick(clean, p["i_after"], +1, n_avg)
        if not fb or not fa:
            continue
        xa, xb = p["xa"], p["xb"]
        xs = np.array([xa, xb - 1], float)
        ra = int(np.ceil(max(ch.line_rows(rows_frac[0], xs)))) - cache.r0
        rb = int(np.floor(min(ch.line_rows(rows_frac[1], xs)))) + 1 - cache.r0
        if rb - ra < 4:
            ra = int(np.ceil(max(ch.top(xs)))) - cache.r0
            rb = int(np.floor(min(ch.bottom(xs)))) + 1 - cache.r0
        if rb - ra < 3:
            continue
        hc = cache.r1 - cache.r0
        r_lo, r_hi = max(ra - y_pad, 0), min(rb + y_pad, hc)
        s0, s1 = max(0, xa - search), min(w, xb + search)
        a0, a1 = max(r_lo - y_pad, 0), min(r_hi + y_pad, hc)
        valid = mm.valid_mask[cache.r0 + ra:cache.r0 + rb, xa:xb]
        cands.append(dict(p, fb=fb, fa=fa, ra=ra, rb=rb, a0=a0, a1=a1, s0=s0, s1=s1, valid=valid,
                          r_lo=r_lo, r_hi=r_hi))
    # the mean images, only the rows/columns used: the before-window, and the after-strip
    # searched (with the rows a row shift of the match may reach); every frame of one
    # request batch read once. The after-strips are read as the search needs them: whole
    # for the full range, only the columns near the common shift (and the window's own,
    # for the particles) for the refined windows
    def load(idx, k_lo=None, k_hi=None):
        # the before-windows of these windows (of all, with no windows given: the last call)
        # along with their after-strips, the frames of both read in one pass: the windows of
        # the first search stage, then the others, each frame read (about) once
        need_b = [i for i in (idx if len(idx) else range(len(cands))) if "ib" not in cands[i]]
        reqs = [(cands[i]["fb"], (cands[i]["ra"], cands[i]["rb"]), (cands[i]["xa"], cands[i]["xb"]))
                for i in need_b]
        todo = []
        for i in idx:
            c = cands[i]
            xa, xb = c["xa"], c["xb"]
            if k_lo is None:
                s0, s1 = max(0, xa - search), min(w, xb + search)
            else:
                s0, s1 = max(0, xa + min(k_lo, 0)), min(w, xb + max(k_hi, 0))
            if "stack_a" in c and c["s0"] <= s0 and s1 <= c["s1"]:
                continue
            c["s0"], c["s1"] = s0, s1
            todo.append(i)
            reqs.append((c["fa"], (c["a0"], c["a1"]), (s0, s1)))
        if not reqs:
            return
        means = cache.means(reqs)
        n_b = len(need_b)
        if n_b:
            for i, m in zip(need_b, means[:n_b]):
                cands[i]["ib"] = m
            # band-pass the before-windows of equal shape together (the same as one by one)
            _prep_batched(cands, [(i, cands[i]["ib"]) for i in need_b], "pb", with_valid=True)
        for i, m in zip(todo, means[n_b:]):
            cands[i]["stack_a"] = m

    # coarse integer shift: the before-window searched in a wider after-strip (the slip may
    # be comparable to the window: a windowed correlation alone fails)
    _coarse_search(cands, search, y_pad, two_stage, refine_px, load)
    load([])
    k_ref = None
    if cands:
        # the common slip: the shift all windows agree on (mean correlation over windows;
        # a window whose true match would leave the image only adds noise there)
        # each window votes with its correlation in robust z-units (a window whose true
        # match would leave the image has NaN there and does not vote)
        k_ref = _vote(cands, search)
        for c in cands:
            sc = c["scores"]
            if k_ref is None:
                c["kx"], c["ky"], c["cq"] = 0, 0, np.nan
                continue
            lo, hi = k_ref - 2 + search, k_ref + 2 + search + 1
            loc = sc[max(lo, 0):min(hi, sc.size)]
            if not np.isfinite(loc).any():
                c["kx"], c["ky"], c["cq"] = 10 ** 6, 0, np.nan
                continue
            j = max(lo, 0) + int(np.nanargmax(loc))
            c["kx"], c["ky"], c["cq"] = j - search, int(c["dys"][j]), float(sc[j])
            # this window's own best match should be (close to) the common one
            c["own_best"] = int(np.nanargmax(sc)) - search if np.isfinite(sc).any() else None
    results = []
    why = {"plans": len(plans), "with_clean_frames": len(cands), "not_common_slip": 0,
           "leaves_image": 0, "refine_failed": 0}
    if cands and k_ref is not None:
        fine = []
        for c in cands:
            xa, xb, ra, rb, ky, kx = c["xa"], c["xb"], c["ra"], c["rb"], c["ky"], c["kx"]
            if abs(kx - k_ref) > 3:
                why["not_common_slip"] += 1
                continue   # the match in this window is not the common slip
            stack_a, a0, s0 = c["stack_a"], c["a0"], c["s0"]
            if not (0 <= xa + kx and xb + kx <= w and 0 <= ra + ky and rb + ky <= cache.r1 - cache.r0):
                why["leaves_image"] += 1
                continue   # the displaced window leaves the image
            # sub-pixel: the after-window taken where the texture went, so both overlap
            ia = stack_a[ra + ky - a0:rb + ky - a0, xa + kx - s0:xb + kx - s0]
            va = mm.valid_mask[cache.r0 + ra + ky:cache.r0 + rb + ky, xa + kx:xb + kx]
            fine.append((c, ia, c["valid"] & va))
        # the sub-pixel registrations, windows of equal shape in one batch
        reg = {}
        groups: dict = {}
        for j, (c, ia, v) in enumerate(fine):
            groups.setdefault(ia.shape, []).append(j)
        for members in groups.values():
            ias = prepare_texture_stack(np.stack([fine[j][1] for j in members]),
                                        np.stack([fine[j][2] for j in members]))
            pbs = np.stack([hann_taper(fine[j][0]["pb"]) for j in members])
            for j, r in zip(members, texture_shift_stack(pbs, ias)):
                reg[j] = r
        for j, (c, ia, v) in enumerate(fine):
            xa, xb, ra, rb, ky, kx = c["xa"], c["xb"], c["ra"], c["rb"], c["ky"], c["kx"]
            stack_a, a0, s0 = c["stack_a"], c["a0"], c["s0"]
            ry, rx, q = (float(t) for t in reg[j])
            if abs(rx) > 2 or abs(ry) > 2:
                why["refine_failed"] += 1
                continue  # inconsistent: registration failed in this window
            dy, dx = ky + ry, kx + rx
            s_along = (dx + dy * slope) * cos     # projection on the strip's axis
            results.append({"xa": xa, "xb": xb, "i_before": c["i_before"], "i_after": c["i_after"],
                            "frames_before": c["fb"], "frames_after": c["fa"], "dy_px": dy, "dx_px": dx,
                            "s_px": s_along, "quality": q, "coarse_quality": c["cq"],
                            "rows": (cache.r0 + ra, cache.r0 + rb),
                            "before": c["ib"], "after": stack_a[ra - a0:rb - a0, xa - s0:xb - s0].copy()})
    if not results:
        return {"dx_px": np.nan, "dx_stderr_px": np.nan, "n_windows": 0, "windows": [], "why": why}
    s = np.array([r["s_px"] for r in results])
    med = float(np.median(s))
    # drop windows whose registration failed (far from the others)
    mad = 1.4826 * np.median(np.abs(s - med)) if s.size >= 3 else 0.0
    keep = np.abs(s - med) <= max(4 * mad, 0.5) if s.size >= 3 else np.ones(s.size, bool)
    sk = s[keep]
    med = float(np.median(sk))
    if sk.size >= 3:
        se = 1.2533 * float(np.std(sk, ddof=1)) / np.sqrt(sk.size)
    elif sk.size == 2:
        se = abs(sk[0] - sk[1]) / 2
    else:
        se = 0.15
    se = float(np.hypot(se, 0.03))   # floor: registration precision of the upsampled DFT
    return {"dx_px": med, "dx_stderr_px": se, "n_windows": int(sk.size), "windows": results, "why": why}


def _prep_batched(cands: list[dict], items: list, dst: str, with_valid: bool) -> None:
    """``cands[i][dst] = prepare_texture(img)`` (untapered) for ``(i, img)`` items, the
    images of equal shape band-passed a few at a time in one stack (same result)."""
    groups: dict = {}
    for i, img in items:
        groups.setdefault(img.shape, []).append((i, img))
    for group in groups.values():
        for k in range(0, len(group), 4):        # a few at a time: bounded temporaries
            members = group[k:k + 4]
            stack = np.stack([img for _, img in members])
            valid = np.stack([cands[i]["valid"] for i, _ in members]) if with_valid else None
            prep = prepare_texture_stack(stack, valid, taper=False)
            for (i, _), pr in zip(members, prep):
                cands[i][dst] = pr


def _scores_in(cands: list[dict], idx: list[int], search: int, y_pad: int, k_lo: int | None = None,
               k_hi: int | None = None) -> None:
    """Coarse scores of the windows ``idx`` for x-shifts ``k_lo..k_hi`` (all of
    ``±search`` when None): the after-strip's columns those shifts reach, band-passed,
    then :func:`shift_scores` (NaN at the shifts not searched)."""
    items, cols = [], {}
    for i in idx:
        c = cands[i]
        strip = c["stack_a"][c["r_lo"] - c["a0"]:c["r_hi"] - c["a0"]]
        n0, n1 = 0, strip.shape[1]
        if k_lo is not None:
            n0 = max(n0, c["xa"] + k_lo - c["s0"])
            n1 = min(n1, c["xb"] + k_hi - c["s0"])
            if n1 - n0 < c["xb"] - c["xa"]:
                n0, n1 = 0, strip.shape[1]   # the range leaves the strip: search it all
        cols[i] = n0
        items.append((i, strip[:, n0:n1]))
    _prep_batched(cands, items, "wide", with_valid=False)
    for i in idx:
        c = cands[i]
        c["scores"], c["dys"] = shift_scores(c["pb"], c.pop("wide"), c["xa"] - c["s0"] - cols[i],
                                             c["ra"] - c["r_lo"], search, y_pad)


def _vote(cands: list[dict], search: int) -> int | None:
    """The common integer shift: each window votes with its correlation in robust z-units
    (NaN shifts — not searched, or the match would leave the image — do not vote)."""
    Z = []
    for c in cands:
        sc = c["scores"]
        f = np.isfinite(sc)
        if f.sum() < 5:
            continue
        med = np.median(sc[f])
        mad = 1.4826 * np.median(np.abs(sc[f] - med)) + 1e-6
        Z.append(np.where(f, (sc - med) / mad, 0.0))
    total = np.sum(Z, axis=0) if Z else np.full(2 * search + 1, np.nan)
    return int(np.nanargmax(total)) - search if np.isfinite(total).any() else None


def _own_best(c: dict, search: int):
    """(shift, score) of a window's own best coarse match, or (None, nan)."""
    sc = c["scores"]
    if not np.isfinite(sc).any():
        return None, np.nan
    j = int(np.nanargmax(sc))
    return j - search, float(sc[j])


def _coarse_search(cands: list[dict], search: int, y_pad: int, two_stage: bool, refine_px: int,
                   load=None, n_first: int = 4, tol: int = 2) -> None:
    """``scores``/``dys`` of every window: the full range, or (``two_stage``) the full
    range in ``n_first`` windows spread along the crossing and ``±refine_px`` around
    their common shift in the others, with a fall back to the full range wherever the
    common shift is not trustworthy (see :func:`measure_slip`). ``load(idx, k_lo, k_hi)``
    (None: the windows are loaded) reads the windows' after-strips for those shifts
    (all of ``±search`` when ``k_lo`` is None)."""
    def scores_in(cands, idx, search, y_pad, k_lo=None, k_hi=None):
        if load is not None:
            load(idx, k_lo, k_hi)
        _scores_in(cands, idx, search, y_pad, k_lo, k_hi)

    n = len(cands)
    if not two_stage or n < n_first + 3 or refine_px >= search:
        scores_in(cands, list(range(n)), search, y_pad)
        return
    first = sorted({int(round(q * (n - 1))) for q in np.linspace(0, 1, n_first)})
    scores_in(cands, first, search, y_pad)
    k1 = _vote([cands[i] for i in first], search)
    rest = [i for i in range(n) if i not in first]
    if k1 is None:
        scores_in(cands, rest, search, y_pad)
        return
    bests = [_own_best(cands[i], search) for i in first]
    agree = [q for k, q in bests if k is not None and abs(k - k1) <= tol]
    if len(agree) < max(3, int(np.ceil(2 * len(first) / 3))):
        scores_in(cands, rest, search, y_pad)        # the first windows disagree
        return
    q_ref = float(np.median(agree))
    scores_in(cands, rest, search, y_pad, k1 - refine_px, k1 + refine_px)
    # a refined window whose best match (in its range) is not the common shift, or that
    # correlates much worse than the first windows: its true match may lie outside
    doubt = []
    for i in rest:
        k, q = _own_best(cands[i], search)
        if k is None or abs(k - k1) > tol or not q >= 0.5 * q_ref:
            doubt.append(i)
    if len(doubt) > max(1, len(rest) // 4):
        scores_in(cands, rest, search, y_pad)        # not one common shift: full search
        return
    if doubt:
        scores_in(cands, doubt, search, y_pad)
    k_ref = _vote(cands, search)
    if k_ref is None or abs(k_ref - k1) > tol:
        scores_in(cands, [i for i in rest if i not in doubt], search, y_pad)

