"""Random fields and particles painted into the material and the glass: the scene's texture.

The polymer's surface texture is band-limited noise (:func:`band_limited_noise`)
over a smooth, coarser one (:func:`smooth_noise`); marker particles, dirt and
glass dust are soft dark disks or blobs (:func:`paint_particles`). All draw from
the generator they are given, in a fixed order, so a seed gives the same scene.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

__all__ = ["band_limited_noise", "smooth_noise", "paint_particles"]


def band_limited_noise(rng: np.random.Generator, shape: tuple[int, int], scale_px: float,
                       octave: float = 1.0) -> np.ndarray:
    """Zero-mean, unit-std random field with features of about `scale_px`.

    A Gaussian annulus in the Fourier domain centred on 1/scale (one octave
    wide by default) — a stand-in for the polymer's surface texture.

    Examples
    --------
    >>> f = band_limited_noise(np.random.default_rng(0), (32, 64), 3.0)
    >>> f.shape, round(float(f.std()), 12), abs(float(f.mean())) < 1e-12
    ((32, 64), 1.0, True)
    """
    h, w = shape
    white = rng.standard_normal(shape)
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    f = np.sqrt(fx ** 2 + fy ** 2)
    f0 = 1.0 / (2.0 * scale_px)
    bw = f0 * octave / 2.355 * 2
    filt = np.exp(-0.5 * ((f - f0) / bw) ** 2)
    out = np.fft.irfft2(np.fft.rfft2(white) * filt, s=shape)
    out -= out.mean()
    sd = out.std()
    return out / sd if sd > 0 else out


def smooth_noise(rng: np.random.Generator, shape: tuple[int, int], scale_px: float) -> np.ndarray:
    """Unit-std low-pass random field (Gaussian spectrum of width 1/scale).

    Examples
    --------
    >>> round(float(smooth_noise(np.random.default_rng(0), (32, 32), 4.0).std()), 12)
    1.0
    """
    h, w = shape
    white = rng.standard_normal(shape)
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    filt = np.exp(-0.5 * (fx ** 2 + fy ** 2) * (2 * math.pi * scale_px) ** 2)
    out = np.fft.irfft2(np.fft.rfft2(white) * filt, s=shape)
    out -= out.mean()
    sd = out.std()
    return out / sd if sd > 0 else out


def paint_particles(canvas: np.ndarray, rng: np.random.Generator, n: int, radius: tuple[float, float],
                    darkness: tuple[float, float], y_pdf: Callable[[np.ndarray], np.ndarray] | None,
                    irregular: bool) -> list[dict]:
    """Paint `n` soft dark disks (or blobs) into `canvas` (max-combined darkness).

    Returns the particles painted (centre, radius, darkness), in canvas pixels.

    Examples
    --------
    >>> canvas = np.zeros((20, 20))
    >>> p = paint_particles(canvas, np.random.default_rng(1), 3, (1.5, 2.5), (0.5, 0.8), None, irregular=False)
    >>> len(p) <= 3, float(canvas.max()) <= 0.8
    (True, True)
    """
    h, w = canvas.shape
    out = []
    for _ in range(n):
        x0 = rng.uniform(0, w)
        if y_pdf is None:
            y0 = rng.uniform(0, h)
        else:  # rejection sampling along rows
            for _try in range(50):
                y0 = rng.uniform(0, h)
                if rng.uniform() < y_pdf(np.array([y0]))[0]:
                    break
        rad = math.exp(rng.uniform(math.log(radius[0]), math.log(radius[1])))
        dark = rng.uniform(*darkness)
        lobes = [(x0, y0, rad)]
        if irregular:  # dirt: 2-3 overlapping lobes, elongated
            for _k in range(int(rng.integers(1, 3))):
                ang = rng.uniform(0, 2 * math.pi)
                lobes.append((x0 + 0.8 * rad * math.cos(ang), y0 + 0.8 * rad * math.sin(ang),
                              rad * rng.uniform(0.5, 0.9)))
        r_max = max(lr for _, _, lr in lobes) + 2 * rad + 3
        xa, xb = int(max(0, x0 - r_max)), int(min(w, x0 + r_max + 1))
        ya, yb = int(max(0, y0 - r_max)), int(min(h, y0 + r_max + 1))
        if xa >= xb or ya >= yb:
            continue
        yy, xx = np.mgrid[ya:yb, xa:xb]
        blob = np.zeros(yy.shape)
        for lx, ly, lr in lobes:
            d = np.hypot(xx - lx, yy - ly)
            blob = np.maximum(blob, np.clip(lr + 0.5 - d, 0, 1))  # 1-px anti-aliased edge
        canvas[ya:yb, xa:xb] = np.maximum(canvas[ya:yb, xa:xb], dark * blob)
        out.append({"x_px": x0, "y_px": y0, "radius_px": rad, "darkness": dark})
    return out

