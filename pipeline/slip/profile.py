"""Slip profile u_x(t) of the material at one window during a wave's passage (texture)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..masks import MaskModel
from .framecache import FrameCache
from .registration import hann_taper, prepare_texture, prepare_texture_stack, shift_scores_stack, texture_shift_stack
from .windows import WaveGeometry

__all__ = ["slip_profile"]


def slip_profile(mm: MaskModel, geom: WaveGeometry, times: np.ndarray,
                 cache: FrameCache, window, pixel_size_m: float, *,
                 max_frames: int = 60, win: int = 40, min_quality: float = 0.5,
                 through_zone: bool = False) -> pd.DataFrame:
    """u_x(t) of the material at one window during a wave's passage.

    Each frame between the window's before- and after-frames is registered
    against the before-image (coarse integer shift within the range
    ``[0, Δx]`` of that window, ± 3 px, then sub-pixel); frames where the zone
    covers the window are registered too when ``through_zone`` (the texture may
    show, weakly, through a detached zone) and kept only when the correlation
    quality reaches ``min_quality``; the column ``in_zone`` flags them.

    Parameters
    ----------
    mm : MaskModel
    geom : WaveGeometry
        The wave (where its zone hides the window).
    times : ndarray (n_frames,)
        Frame times (s).
    cache : FrameCache
    window : SlipWindow
        From :func:`pipeline.slip.measure_slip` (its frames, rows and shift ``dx_px``).
    pixel_size_m : float
    max_frames : int
        Frames sampled between the window's before- and after-frames.
    win : int
        Width (px) of the registered window, centred on ``window``.
    min_quality, through_zone
        See above.

    Returns
    -------
    DataFrame
        ``t_s, x_m, ux_m, frame, in_zone``; ``ux_m`` along +x, NaN where not measured.

    Examples
    --------
    >>> from pipeline.masks import build_mask_model
    >>> from pipeline.measure import ArrayRecording
    >>> from pipeline.slip import FrameCache, SlipWindow, WaveGeometry
    >>> tex = np.repeat(np.random.default_rng(0).normal(size=(16, 50)), 2, axis=1)
    >>> img = np.full((10, 40, 100), 300.0); img[:, 12:28] = 2000 * (1 + 0.1 * tex)   # at rest
    >>> rec = ArrayRecording(img.astype(np.uint16), 1e-6, 1e-3)
    >>> mm = build_mask_model(rec)
    >>> cache = FrameCache(rec, mm, 0, 40, gains=np.ones(10))
    >>> far = WaveGeometry(1e4, 1e5, 0.0, 3.0, 1e4, 1e4, 0, 9)       # a wave far out of view
    >>> w = SlipWindow(30, 70, (14, 26), [0, 1], [8, 9], None, None, dx_px=0.0)
    >>> prof = slip_profile(mm, far, np.arange(10) * 1e-3, cache, w, 1e-6)
    >>> len(prof), bool(np.all(np.abs(prof["ux_m"]) < 0.05e-6))
    (8, True)
    """
    ch = mm.channel
    xc = 0.5 * (window.xa + window.xb)
    xa = int(max(0, round(xc - win / 2)))
    xb = min(ch.width, xa + win)
    ra, rb = window.rows[0] - cache.r0, window.rows[1] - cache.r0
    f0 = window.frames_before[-1]
    f1 = window.frames_after[0]
    frames = np.unique(np.round(np.linspace(f0, f1, min(max_frames, f1 - f0 + 1))).astype(int))
    ref = cache.mean(window.frames_before, (ra, rb), (xa, xb))
    valid = mm.valid_mask[cache.r0 + ra:cache.r0 + rb, xa:xb]
    pref_flat = prepare_texture(ref, valid, taper=False)
    d_hint = float(window.dx_px)
    k_lo, k_hi = int(np.floor(min(0.0, d_hint))) - 3, int(np.ceil(max(0.0, d_hint))) + 3
    xc_t = geom.x(times)
    g = geom.half_width + max(4.0, 0.5 * geom.half_width)   # zone, chevron arms, blur
    hidden = ~((xc_t + g < xa - 1) | (xc_t - g > xb + 1))
    u_px = {int(f): np.nan for f in frames}
    todo = [int(f) for f in frames if through_zone or not hidden[f]]
    if todo:
        shifts = _register_frames(cache, todo, pref_flat, valid, (xa, xb), (ra, rb), (k_lo, k_hi), ch.width)
        for f, (dx, dy, q) in shifts.items():
            if hidden[f] and not q >= min_quality:
                continue
            u = (dx + dy * ch.slope) * ch.cos_tilt
            if not (min(0.0, d_hint) - 1.5 <= u <= max(0.0, d_hint) + 1.5):
                u = np.nan     # the material only moves between 0 and the unit slip
            u_px[f] = u
    return _profile_frame(times, frames, u_px, hidden, xc, pixel_size_m)


def _register_frames(cache: FrameCache, todo: list[int], pref_flat: np.ndarray, valid: np.ndarray, cols, rows,
                     shifts, width: int) -> dict:
    """Frame -> (dx, dy, quality) of the window ``cols`` x ``rows`` against the band-passed
    before-window: the best integer shift in ``shifts`` (x range) by template matching,
    then sub-pixel; frames whose match leaves the image, or whose refinement moves more
    than 2 px, are left out. Every frame's after-strip at once: one band-pass, one
    template matching, one batch of sub-pixel registrations."""
    (xa, xb), (ra, rb), (k_lo, k_hi) = cols, rows, shifts
    search = max(abs(k_lo), abs(k_hi))
    y_pad = 2
    hc = cache.r1 - cache.r0
    # only the columns the searched shifts k_lo..k_hi reach (the material moves one way)
    s0, s1 = max(0, xa + k_lo), min(width, xb + k_hi)
    r_lo, r_hi = max(ra - y_pad, 0), min(rb + y_pad, hc)
    a0, a1 = max(r_lo - y_pad, 0), min(r_hi + y_pad, hc)     # rows a row shift may reach
    crops = cache.crop(todo, (a0, a1), (s0, s1))
    sc, dys = shift_scores_stack(pref_flat, prepare_texture_stack(crops[:, r_lo - a0:r_hi - a0], None, taper=False),
                                 xa - s0, ra - r_lo, search, y_trim=y_pad)
    ks = np.arange(-search, search + 1)
    sc = np.where(((ks >= k_lo) & (ks <= k_hi))[None], sc, np.nan)
    sel, kxy = [], []
    for i in range(len(todo)):
        if not np.isfinite(sc[i]).any():
            continue
        j = int(np.nanargmax(sc[i]))
        kx, ky = int(ks[j]), int(dys[i, j])
        if not (0 <= xa + kx and xb + kx <= width and 0 <= ra + ky and rb + ky <= hc):
            continue
        sel.append(i)
        kxy.append((kx, ky))
    out = {}
    if sel:
        wins = np.stack([crops[i, ra + ky - a0:rb + ky - a0, xa + kx - s0:xb + kx - s0]
                         for i, (kx, ky) in zip(sel, kxy)])
        # prepare_texture(ref, valid) without doing it twice
        reg = texture_shift_stack(hann_taper(pref_flat), prepare_texture_stack(wins, valid))
        for i, (kx, ky), (ry, rx, q) in zip(sel, kxy, reg):
            if abs(rx) > 2 or abs(ry) > 2:
                continue
            out[todo[i]] = (kx + rx, ky + ry, q)
    return out


def _profile_frame(times, frames, u_px: dict, hidden, xc: float, pixel_size_m: float) -> pd.DataFrame:
    """The table of :func:`slip_profile` (t_s, x_m, ux_m, frame, in_zone), built column by
    column (the same values and dtypes as from its rows)."""
    frames = np.asarray(frames, int)
    ux = np.array([u_px[int(f)] for f in frames], float)
    return pd.DataFrame({"t_s": np.asarray(times)[frames],
                         "x_m": np.full(frames.size, xc * pixel_size_m),
                         "ux_m": ux * pixel_size_m,
                         "frame": frames.astype(np.int64),
                         "in_zone": np.asarray(hidden, bool)[frames]})
