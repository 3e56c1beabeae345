"""A second, deliberately simple renderer of detachment waves — not pipeline.synth.

It shares no code and few conventions with the project's forward model: a
strip with an erf profile across y, a smoothed-Gaussian texture carried by the
material, a zone drawn as a soft dark ellipse that moves at constant speed
from outside the view to outside the view, the material behind it slipped by
Δx (a linear ramp across the zone), and Poisson-like noise. Detection tuned to
pipeline.synth's look (chevrons, wakes, vignetting...) would show here.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter, map_coordinates
from scipy.special import erf


def render(c_px_frame: float, dx_px: float, zone_px: float, *, sign: int = +1, width: int = 512,
           height: int = 96, seed: int = 0, depth: float = 0.7, texture: float = 0.08,
           n_waves: int = 1, gap_frames: int = 0, dark: float = 300.0, light: float = 2500.0,
           noise: float = 1.0, full_scale: int = 4095, x_end: float | None = None) -> np.ndarray:
    """Frames (n, height, width) uint16 of ``n_waves`` waves crossing the whole view in turn.

    ``sign`` +1: the zones move along +x (with V0, '+' branch); -1: against it.
    The material always slips by +``dx_px`` per wave. ``gap_frames``: frames between
    one zone leaving the view and the next entering. ``noise`` scales the
    Poisson-like noise; ``dark``/``light`` are the background and contact levels.
    ``x_end`` (one wave only): the zone heals at once when it reaches this column;
    the material beyond never slips; 40 still frames follow.
    """
    if x_end is not None and n_waves != 1:
        raise ValueError("x_end needs n_waves=1")
    rng = np.random.default_rng(seed)
    y = np.arange(height)[:, None]
    x = np.arange(width)[None, :]
    top, bottom = 0.31 * height, 0.69 * height
    strip = 0.5 * (erf((y - top) / 2.0) - erf((y - bottom) / 2.0))
    pad = int(dx_px * n_waves) + 8
    tex = gaussian_filter(rng.normal(size=(height, width + 2 * pad)), 1.5)
    tex *= texture / tex.std()
    per_wave = int((width + 3 * zone_px) / c_px_frame) + 1 + gap_frames
    n = per_wave * n_waves + 10
    x_first = -zone_px if sign > 0 else width + zone_px
    k_end = None
    if x_end is not None:
        k_end = int(abs(x_end - x_first) / c_px_frame)
        n = k_end + 40
    yy = np.broadcast_to(y, (height, width)).astype(float)
    frames = np.empty((n, height, width), np.uint16)
    for k in range(n):
        j = min(k // per_wave, n_waves - 1)          # the wave in view (or last seen)
        kk = k - j * per_wave
        healed = k_end is not None and kk > k_end
        if k_end is not None:
            kk = min(kk, k_end)
        xc = x_first + sign * c_px_frame * kk
        ramp = (xc + zone_px / 2 - x) if sign > 0 else (x - (xc - zone_px / 2))
        u = dx_px * (j + np.clip(ramp / zone_px, 0.0, 1.0))
        if x_end is not None:
            u = u * ((x <= x_end) if sign > 0 else (x >= x_end))
        r = np.hypot((x - xc) / (zone_px / 2), (y - 0.5 * height) / (0.23 * height))
        zone = 0.0 if healed else depth * 0.5 * (1 - np.tanh((r - 1) / 0.15))
        t = map_coordinates(tex, [yy, np.broadcast_to(x - u + pad, (height, width)).astype(float)], order=1)
        img = dark + (light - dark) * strip * (1 - zone) * (1 + t)
        img = img + noise * rng.normal(size=img.shape) * np.sqrt(img + 25.0)
        frames[k] = np.clip(np.round(img), 0, full_scale)
    return frames
