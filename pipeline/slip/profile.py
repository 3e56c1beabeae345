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
    """
    ch = mm.channel
    w = ch.width
    xc = 0.5 * (window.xa + window.xb)
    xa = int(max(0, round(xc - win / 2)))
    xb = min(w, xa + win)
    ra, rb = window.rows[0] - cache.r0, window.rows[1] - cache.r0
    f0 = window.frames_before[-1]
    f1 = window.frames_after[0]
    frames = np.unique(np.round(np.linspace(f0, f1, min(max_frames, f1 - f0 + 1))).astype(int))
    ref = cache.mean(window.frames_before, (ra, rb), (xa, xb))
    valid = mm.valid_mask[cache.r0 + ra:cache.r0 + rb, xa:xb]
    pref_flat = prepare_texture(ref, valid, taper=False)
    pref = hann_taper(pref_flat)               # prepare_texture(ref, valid), without doing it twice
    d_hint = float(window.dx_px)
    k_lo, k_hi = int(np.floor(min(0.0, d_hint))) - 3, int(np.ceil(max(0.0, d_hint))) + 3
    search = max(abs(k_lo), abs(k_hi))
    xc_t = geom.x(times)
    g = geom.half_width + max(4.0, 0.5 * geom.half_width)   # zone, chevron arms, blur
    hidden = ~((xc_t + g < xa - 1) | (xc_t - g > xb + 1))
    y_pad = 2
    hc = cache.r1 - cache.r0
    # only the columns the searched shifts k_lo..k_hi reach (the material moves one way)
    s0, s1 = max(0, xa + k_lo), min(w, xb + k_hi)
    r_lo, r_hi = max(ra - y_pad, 0), min(rb + y_pad, hc)
    a0, a1 = max(r_lo - y_pad, 0), min(r_hi + y_pad, hc)     # rows a row shift may reach
    u_px = {int(f): np.nan for f in frames}
    todo = [int(f) for f in frames if through_zone or not hidden[f]]
    if todo:
        # every frame's after-strip at once: one band-pass, one template matching,
        # one batch of sub-pixel registrations
        crops = cache.crop(todo, (a0, a1), (s0, s1))
        sc, dys = shift_scores_stack(pref_flat, prepare_texture_stack(crops[:, r_lo - a0:r_hi - a0], None, taper=False),
                                     xa - s0, ra - r_lo, search, y_trim=y_pad)
        ks = np.arange(-search, search + 1)
        sc = np.where(((ks >= k_lo) & (ks <= k_hi))[None], sc, np.nan)
        sel, kxy = [], []
        for i, f in enumerate(todo):
            if not np.isfinite(sc[i]).any():
                continue
            j = int(np.nanargmax(sc[i]))
            kx, ky = int(ks[j]), int(dys[i, j])
            if not (0 <= xa + kx and xb + kx <= w and 0 <= ra + ky and rb + ky <= hc):
                continue
            sel.append(i)
            kxy.append((kx, ky))
        if sel:
            wins = np.stack([crops[i, ra + ky - a0:rb + ky - a0, xa + kx - s0:xb + kx - s0]
                             for i, (kx, ky) in zip(sel, kxy)])
            reg = texture_shift_stack(pref, prepare_texture_stack(wins, valid))
            for i, (kx, ky), (ry, rx, q) in zip(sel, kxy, reg):
                f = todo[i]
                if abs(rx) > 2 or abs(ry) > 2 or (hidden[f] and not q >= min_quality):
                    continue
                dx, dy = kx + rx, ky + ry
                u = (dx + dy * ch.slope) * ch.cos_tilt
                if not (min(0.0, d_hint) - 1.5 <= u <= max(0.0, d_hint) + 1.5):
                    u = np.nan     # the material only moves between 0 and the unit slip
                u_px[f] = u
    return _profile_frame(times, frames, u_px, hidden, xc, pixel_size_m)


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
