"""Unit slip Δx of each wave from the shift of the material texture, and slip profiles u_x(t).

Points of the interface are stationary before and after a detachment wave and
have moved by the unit slip Δx once it has passed. For windows along x that the
wave fully crossed, we average a few *clean* frames (no dark zone in the window)
just before the zone reaches the window, and a few just after it (and its wake)
has left, and measure the texture's displacement between the two by sub-pixel
cross-correlation (skimage's upsampled DFT registration, after a band-pass that
removes illumination and pixel noise). The displacement is projected on the
strip's axis (the strip may be tilted). Δx is the median over windows, its
standard error from their scatter (with a floor for the registration's own
precision).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pandas as pd
from scipy.ndimage import gaussian_filter1d

from .masks import MaskModel, smooth
from .spacetime import read_rows

__all__ = ["WaveGeometry", "FrameCache", "texture_shift", "shift_scores", "prepare_texture", "clean_frames", "coverage",
           "window_plan", "measure_slip", "slip_profile"]


@dataclass
class WaveGeometry:
    """Where a wave is: centre ``x(t) = x0 + v (t - t_ref)`` (px, px/s), half-width (px),
    and the range of centre positions where it was observed."""

    x0: float
    v: float
    t_ref: float
    half_width: float
    x_seen_min: float
    x_seen_max: float
    frame_first: int
    frame_last: int

    def x(self, t):
        return self.x0 + self.v * (np.asarray(t, float) - self.t_ref)

    def t_at(self, x):
        return self.t_ref + (np.asarray(x, float) - self.x0) / self.v


class FrameCache:
    """Reads channel rows of single frames through ``rec.rows`` and keeps the last few."""

    def __init__(self, rec, mm: MaskModel, r0: int, r1: int, max_frames: int = 96):
        self.rec, self.mm, self.r0, self.r1 = rec, mm, r0, r1
        self.max_frames = max_frames
        self._d: dict[int, np.ndarray] = {}

    def get(self, frames) -> np.ndarray:
        frames = [int(f) for f in frames]
        missing = [f for f in frames if f not in self._d]
        if missing:
            block = read_rows(self.rec, self.r0, self.r1, missing)
            for f, img in zip(missing, block):
                raw = np.asarray(img, np.float32)
                # flicker-corrected intensity (texture contrast kept, gain removed)
                g = self.mm.gain(smooth(raw, *self.mm.sigma_px), self.r0, presmoothed=True)
                img = raw / g
                img.flags.writeable = False     # handed out without a copy (see below)
                self._d[f] = img
        # one frame (the per-frame loops of the slip and marker profiles): a read-only
        # view, not a copy of the channel's rows
        out = self._d[frames[0]][None] if len(frames) == 1 else np.stack([self._d[f] for f in frames])
        want = set(frames)
        for f in list(self._d):
            if len(self._d) <= self.max_frames:
                break
            if f not in want:
                self._d.pop(f)
        return out


def prepare_texture(img: np.ndarray, valid: np.ndarray | None = None, taper: bool = True) -> np.ndarray:
    """Band-pass a texture window for registration.

    A 3 x 3 median removes isolated hot pixels (static: they would pin the
    registration to zero shift); the smooth illumination is subtracted, pixel
    noise damped, outliers clipped at 4 robust sigmas, and the window tapered.
    """
    img = np.asarray(img, np.float32)
    if min(img.shape) >= 3:
        img = cv2.medianBlur(np.ascontiguousarray(img), 3)
    hp = img - smooth(img, 6.0, 6.0)
    bp = smooth(hp, 0.8, 0.8)
    if valid is not None:
        bp = np.where(valid, bp, 0.0)
    s = 1.4826 * float(np.median(np.abs(bp - np.median(bp)))) + 1e-12
    bp = np.clip(bp, -4 * s, 4 * s)
    if not taper:
        return bp.astype(np.float32)
    wy = np.hanning(bp.shape[0] + 2)[1:-1]
    wx = np.hanning(bp.shape[1] + 2)[1:-1]
    return (bp * wy[:, None] * wx[None, :]).astype(np.float32)


def _upsampled_peak(X: np.ndarray, y0: float, x0: float, up: int, half: float = 1.0) -> tuple[float, float, float]:
    """Maximum of the inverse DFT of ``X`` on a fine grid (step 1/up px) around (y0, x0)."""
    H, W = X.shape
    n = int(round(2 * half * up)) + 1
    oy = y0 + (np.arange(n) - (n - 1) / 2) / up
    ox = x0 + (np.arange(n) - (n - 1) / 2) / up
    ky = np.fft.fftfreq(H)
    kx = np.fft.fftfreq(W)
    Ey = np.exp(2j * np.pi * oy[:, None] * ky[None, :])       # (n, H)
    Ex = np.exp(2j * np.pi * kx[:, None] * ox[None, :])       # (W, n)
    # einsum (not BLAS): tiny products, and BLAS threads contend on a busy machine
    C = np.einsum("aw,wb->ab", np.einsum("ah,hw->aw", Ey, X), Ex).real
    iy, ix = np.unravel_index(int(np.argmax(C)), C.shape)
    # parabolic refinement on the fine grid
    def para(a, b, c):
        d = a - 2 * b + c
        return 0.0 if d >= 0 else 0.5 * (a - c) / d
    fy = para(C[iy - 1, ix], C[iy, ix], C[iy + 1, ix]) if 0 < iy < n - 1 else 0.0
    fx = para(C[iy, ix - 1], C[iy, ix], C[iy, ix + 1]) if 0 < ix < n - 1 else 0.0
    return float(oy[iy] + fy / up), float(ox[ix] + fx / up), float(C[iy, ix])


def shift_scores(before: np.ndarray, after_wide: np.ndarray, x_off: int, y_off: int, search: int,
                 y_trim: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Normalised correlation of a before-window with an after-strip for every integer
    x-shift in ``[-search, search]`` (NaN where the shifted window leaves the strip),
    maximised over row shifts of up to ``y_trim``; returns (scores, row shift per x-shift).

    ``x_off``/``y_off``: column/row of the window's origin inside ``after_wide``.
    """
    y_pad = y_trim
    tpl = np.ascontiguousarray(before[y_trim:before.shape[0] - y_trim], np.float32)
    img = np.ascontiguousarray(after_wide, np.float32)
    scores = np.full(2 * search + 1, np.nan)
    dys = np.zeros(2 * search + 1, int)
    if tpl.shape[0] < 3 or img.shape[1] < tpl.shape[1] or img.shape[0] < tpl.shape[0]:
        return scores, dys
    res = cv2.matchTemplate(img, tpl, cv2.TM_CCORR_NORMED)     # (ny, nx)
    kx = np.arange(res.shape[1]) - x_off
    ok = np.abs(kx) <= search
    scores[kx[ok] + search] = res.max(axis=0)[ok]
    # template row 0 is window row y_trim, i.e. strip row y_off + y_trim at zero shift
    dys[kx[ok] + search] = res.argmax(axis=0)[ok] - (y_off + y_pad)
    return scores, dys


def texture_shift(before: np.ndarray, after: np.ndarray, upsample: int = 20) -> tuple[float, float, float]:
    """Displacement (dy, dx) of the texture from ``before`` to ``after`` (px), and a quality.

    ``after(x) ≈ before(x - d)`` gives ``d``. Plain (not phase-normalised)
    cross-correlation — with a weak texture in noise it is the more robust —
    located to the pixel by FFT, then refined by an upsampled DFT (Guizar-Sicairos
    et al. 2008, as in ``skimage.registration``) and a parabola on the fine grid.
    The quality is the normalised correlation at the peak (1 = identical).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> a = rng.normal(size=(40, 80)).astype(np.float32)
    >>> from scipy.ndimage import shift
    >>> b = shift(a, (0, 3.3), order=3, mode="wrap")
    >>> dy, dx, q = texture_shift(prepare_texture(a), prepare_texture(b))
    >>> round(dx, 1)
    3.3
    """
    A = np.fft.fft2(before)
    B = np.fft.fft2(after)
    X = B * np.conj(A)
    cc = np.fft.ifft2(X).real
    H, W = cc.shape
    iy, ix = np.unravel_index(int(np.argmax(cc)), cc.shape)
    y0 = iy if iy <= H // 2 else iy - H
    x0 = ix if ix <= W // 2 else ix - W
    dy, dx, peak = _upsampled_peak(X, float(y0), float(x0), upsample)
    norm = np.sqrt(float(np.sum(before ** 2)) * float(np.sum(after ** 2))) * H * W
    q = peak / norm if norm > 0 else float("nan")
    return dy, dx, float(q)


def clean_frames(covered: np.ndarray, x0: int, x1: int) -> np.ndarray:
    """Per frame, True when no wave zone (nor its guard / wake) covers columns ``x0:x1``."""
    sub = covered[:, max(x0, 0):max(x1, x0 + 1)]
    return ~sub.any(axis=1)


def coverage(geoms: list["WaveGeometry"], times: np.ndarray, width: int, guard_px: float = 4.0,
             wake_px: float | None = None, exposure_s: float = 0.0) -> np.ndarray:
    """(n_frames, width) bool: columns covered by some wave's zone (blurred extent, guard,
    and a wake behind it) in each frame, from the fitted laws of the waves."""
    cov = np.zeros((times.size, width), bool)
    xs = np.arange(width)
    for g in geoms:
        wake = max(2.0 * g.half_width, 12.0) if wake_px is None else wake_px
        f0 = max(g.frame_first - 2, 0)
        # the wake lingers after the zone has left the view: extend by the time it needs
        f1 = times.size - 1
        t = times[f0:f1 + 1]
        xc = g.x(t)
        blur = abs(g.v) * exposure_s / 2
        lo = xc - g.half_width - guard_px - blur
        hi = xc + g.half_width + guard_px + blur
        if g.v > 0:
            lo = lo - wake
        else:
            hi = hi + wake
        # a zone only exists from its first sighting (it may nucleate in view)
        m = (xs[None, :] >= lo[:, None]) & (xs[None, :] <= hi[:, None])
        # and it stops existing after its last sighting plus the time to cross the wake
        t_end = times[min(g.frame_last, times.size - 1)] + (wake + 2 * g.half_width) / max(abs(g.v), 1e-12)
        m[t > t_end] = False
        cov[f0:f1 + 1] |= m
    return cov


def _pick(clean: np.ndarray, start: int, step: int, k: int) -> list[int]:
    """Up to ``k`` contiguous clean frames from ``start`` walking by ``step``."""
    out = []
    i = start
    n = clean.size
    while 0 <= i < n and len(out) < k:
        if not clean[i]:
            if out:
                break
        else:
            out.append(i)
        i += step
        if not out and abs(i - start) > 3 * k + 10:
            break
    return sorted(out)


def window_plan(geom: WaveGeometry, times: np.ndarray, width: int, win: int,
                guard_px: float, wake_px: float, guard_frames: int = 2) -> list[dict]:
    """Windows [xa, xb) the wave fully crossed, with the frame index just before the zone
    reaches each and just after it (and its wake) left."""
    lo = max(geom.x_seen_min, 0.0)
    hi = min(geom.x_seen_max, width)
    plans = []
    if hi - lo < win:
        # narrow crossing: one window centred on it (if it fits in the image)
        c = 0.5 * (lo + hi)
        starts = [int(round(c - win / 2))]
    else:
        starts = list(range(int(np.ceil(lo)), int(hi - win) + 1, max(win // 2, 1)))
    for xa in starts:
        xb = xa + win
        if xa < 0 or xb > width:
            continue
        if geom.v > 0:
            t_in = geom.t_at(xa - geom.half_width - guard_px)
            t_out = geom.t_at(xb + geom.half_width + wake_px)
        else:
            t_in = geom.t_at(xb + geom.half_width + guard_px)
            t_out = geom.t_at(xa - geom.half_width - wake_px)
        i_in = int(np.searchsorted(times, t_in)) - 1 - guard_frames
        i_out = int(np.searchsorted(times, t_out)) + guard_frames
        if i_in < 0 or i_out >= times.size:
            continue
        plans.append({"xa": xa, "xb": xb, "i_before": i_in, "i_after": i_out})
    return plans


def measure_slip(rec, mm: MaskModel, geom: WaveGeometry, times: np.ndarray,
                 covered: np.ndarray, cache: FrameCache, *,
                 win: int | None = None, n_avg: int = 8, rows_frac=(0.12, 0.88)) -> dict:
    """Unit slip of one wave from texture shifts in windows it crossed.

    For each window: the mean of up to ``n_avg`` clean frames just before the
    zone arrives and just after it (and its wake) left; a coarse integer shift
    by template matching of the before-window in a wider after-strip; windows
    disagreeing with the best-matching window, or whose displaced window would
    leave the image, are dropped; the rest are refined to sub-pixel precision.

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
        stack_b = cache.get(fb).mean(axis=0)
        stack_a = cache.get(fa).mean(axis=0)
        ib = stack_b[ra:rb, xa:xb]
        valid = mm.valid_mask[cache.r0 + ra:cache.r0 + rb, xa:xb]
        # coarse integer shift: the before-window searched in a wider after-strip
        # (the slip may be comparable to the window: a windowed correlation alone fails)
        s0, s1 = max(0, xa - search), min(w, xb + search)
        r_lo, r_hi = max(ra - y_pad, 0), min(rb + y_pad, stack_a.shape[0])
        wide = prepare_texture(stack_a[r_lo:r_hi, s0:s1], None, taper=False)
        sc, dys = shift_scores(prepare_texture(ib, valid, taper=False), wide, xa - s0, ra - r_lo, search, y_pad)
        cands.append(dict(p, fb=fb, fa=fa, ra=ra, rb=rb, ib=ib, stack_a=stack_a, valid=valid,
                          scores=sc, dys=dys))
    k_ref = None
    if cands:
        # the common slip: the shift all windows agree on (mean correlation over windows;
        # a window whose true match would leave the image only adds noise there)
        # each window votes with its correlation in robust z-units (a window whose true
        # match would leave the image has NaN there and does not vote)
        Z = []
        for c in cands:
            sc = c["scores"]
            f = np.isfinite(sc)
            if f.sum() < 5:
                continue
            med = np.median(sc[f])
            mad = 1.4826 * np.median(np.abs(sc[f] - med)) + 1e-6
            Z.append(np.where(f, (sc - med) / mad, 0.0))
        mean = np.sum(Z, axis=0) if Z else np.full(2 * search + 1, np.nan)
        if np.isfinite(mean).any():
            k_ref = int(np.nanargmax(mean)) - search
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
        for c in cands:
            xa, xb, ra, rb, ky, kx = c["xa"], c["xb"], c["ra"], c["rb"], c["ky"], c["kx"]
            if abs(kx - k_ref) > 3:
                why["not_common_slip"] += 1
                continue   # the match in this window is not the common slip
            stack_a = c["stack_a"]
            if not (0 <= xa + kx and xb + kx <= w and 0 <= ra + ky and rb + ky <= stack_a.shape[0]):
                why["leaves_image"] += 1
                continue   # the displaced window leaves the image
            # sub-pixel: the after-window taken where the texture went, so both overlap
            ia = stack_a[ra + ky:rb + ky, xa + kx:xb + kx]
            va = mm.valid_mask[cache.r0 + ra + ky:cache.r0 + rb + ky, xa + kx:xb + kx]
            ry, rx, q = texture_shift(prepare_texture(c["ib"], c["valid"]),
                                      prepare_texture(ia, c["valid"] & va))
            if abs(rx) > 2 or abs(ry) > 2:
                why["refine_failed"] += 1
                continue  # inconsistent: registration failed in this window
            dy, dx = ky + ry, kx + rx
            s_along = (dx + dy * slope) * cos     # projection on the strip's axis
            results.append({"xa": xa, "xb": xb, "i_before": c["i_before"], "i_after": c["i_after"],
                            "frames_before": c["fb"], "frames_after": c["fa"], "dy_px": dy, "dx_px": dx,
                            "s_px": s_along, "quality": q, "coarse_quality": c["cq"],
                            "rows": (cache.r0 + ra, cache.r0 + rb),
                            "before": c["ib"], "after": stack_a[ra:rb, xa:xb]})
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


def slip_profile(mm: MaskModel, geom: WaveGeometry, times: np.ndarray,
                 cache: FrameCache, window: dict, pixel_size_m: float,
                 max_frames: int = 60, win: int = 40, min_quality: float = 0.5,
                 through_zone: bool = False) -> pd.DataFrame:
    """u_x(t) of the material at one window during a wave's passage.

    Each frame between the window's before- and after-frames is registered
    against the before-image (coarse integer shift within the range
    ``[0, Δx]`` of that window, ± 3 px, then sub-pixel); frames where the zone
    covers the window are registered too when ``through_zone`` (the texture may
    show, weakly, through a detached zone) and kept only when the correlation
    quality reaches ``min_quality``; the column ``in_zone`` flags them.
    """
    ch = mm.channel
    w = ch.width
    xc = 0.5 * (window["xa"] + window["xb"])
    xa = int(max(0, round(xc - win / 2)))
    xb = min(w, xa + win)
    ra, rb = window["rows"][0] - cache.r0, window["rows"][1] - cache.r0
    f0 = window["frames_before"][-1]
    f1 = window["frames_after"][0]
    frames = np.unique(np.round(np.linspace(f0, f1, min(max_frames, f1 - f0 + 1))).astype(int))
    ref = cache.get(window["frames_before"])[:, ra:rb, xa:xb].mean(axis=0)
    valid = mm.valid_mask[cache.r0 + ra:cache.r0 + rb, xa:xb]
    pref = prepare_texture(ref, valid)
    pref_flat = prepare_texture(ref, valid, taper=False)
    d_hint = float(window.get("dx_px", 0.0))
    k_lo, k_hi = int(np.floor(min(0.0, d_hint))) - 3, int(np.ceil(max(0.0, d_hint))) + 3
    search = max(abs(k_lo), abs(k_hi))
    xc_t = geom.x(times)
    g = geom.half_width + max(4.0, 0.5 * geom.half_width)   # zone, chevron arms, blur
    hidden = ~((xc_t + g < xa - 1) | (xc_t - g > xb + 1))
    y_pad = 2
    out = []
    for f in frames:
        if hidden[f] and not through_zone:
            out.append((times[f], np.nan, f, True))
            continue
        img = cache.get([f])[0]
        s0, s1 = max(0, xa - search), min(w, xb + search)
        r_lo, r_hi = max(ra - y_pad, 0), min(rb + y_pad, img.shape[0])
        sc, dys = shift_scores(pref_flat, prepare_texture(img[r_lo:r_hi, s0:s1], None, taper=False),
                               xa - s0, ra - r_lo, search, y_pad)
        ks = np.arange(-search, search + 1)
        sc = np.where((ks >= k_lo) & (ks <= k_hi), sc, np.nan)
        if not np.isfinite(sc).any():
            out.append((times[f], np.nan, f, bool(hidden[f])))
            continue
        j = int(np.nanargmax(sc))
        kx, ky = int(ks[j]), int(dys[j])
        if not (0 <= xa + kx and xb + kx <= w and 0 <= ra + ky and rb + ky <= img.shape[0]):
            out.append((times[f], np.nan, f, bool(hidden[f])))
            continue
        ry, rx, q = texture_shift(pref, prepare_texture(img[ra + ky:rb + ky, xa + kx:xb + kx], valid))
        if abs(rx) > 2 or abs(ry) > 2 or (hidden[f] and not q >= min_quality):
            out.append((times[f], np.nan, f, bool(hidden[f])))
            continue
        dx, dy = kx + rx, ky + ry
        u = (dx + dy * ch.slope) * ch.cos_tilt
        if not (min(0.0, d_hint) - 1.5 <= u <= max(0.0, d_hint) + 1.5):
            u = np.nan     # the material only moves between 0 and the unit slip
        out.append((times[f], u, f, bool(hidden[f])))
    df = pd.DataFrame(out, columns=["t_s", "ux_px", "frame", "in_zone"])
    df.insert(1, "x_m", xc * pixel_size_m)
    df["ux_m"] = df.pop("ux_px") * pixel_size_m
    return df[["t_s", "x_m", "ux_m", "frame", "in_zone"]]
