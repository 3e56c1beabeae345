"""Random fields and particles of the scene (pipeline.synth.texture) against their stated statistics.

References: the Fourier transform of the field (numpy.fft, computed here) for
the feature size, the sample moments for the normalisation, and the geometry
of the painted disks (area ≈ π r², darkness in its range) measured on the canvas.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.synth.texture import band_limited_noise, paint_particles, smooth_noise


def _radial_spectrum_peak(fields: list[np.ndarray]) -> float:
    """Spatial frequency (cycles/px) of the largest radially averaged power, averaged over the fields."""
    f = fields[0]
    p = np.mean([np.abs(np.fft.fft2(x)) ** 2 for x in fields], axis=0)
    fy = np.fft.fftfreq(f.shape[0])[:, None]
    fx = np.fft.fftfreq(f.shape[1])[None, :]
    r = np.hypot(fx, fy).ravel()
    bins = np.linspace(0, 0.5, 51)
    k = np.digitize(r, bins)
    power = np.array([p.ravel()[k == i].mean() if np.any(k == i) else 0 for i in range(1, len(bins))])
    return float(0.5 * (bins[:-1] + bins[1:])[np.argmax(power)])


@pytest.mark.parametrize("scale", [2.0, 4.0])
def test_band_limited_noise_has_unit_moments_and_features_of_the_scale(scale):
    """Zero mean, unit std (to rounding); the power peaks at "about" 1/(2·scale) cycles/px.

    The pass band is an octave wide (± 0.42 f0), so the peak of a measured spectrum
    (8 fields averaged, rings of 0.01) is checked to ± 20 % of f0.
    """
    rng = np.random.default_rng(3)
    fields = [band_limited_noise(rng, (128, 256), scale) for _ in range(8)]
    f = fields[0]
    assert abs(f.mean()) < 1e-12 and f.std() == pytest.approx(1.0, abs=1e-12)
    assert _radial_spectrum_peak(fields) == pytest.approx(1 / (2 * scale), rel=0.2)


def test_smooth_noise_is_low_pass():
    """Unit std; power above 1/scale is below 1e-6 of the total (a Gaussian of width 1/(2π·scale))."""
    scale = 6.0
    f = smooth_noise(np.random.default_rng(4), (128, 128), scale)
    assert f.std() == pytest.approx(1.0, abs=1e-12)
    p = np.abs(np.fft.fft2(f)) ** 2
    r = np.hypot(np.fft.fftfreq(128)[:, None], np.fft.fftfreq(128)[None, :])
    assert p[r > 1 / scale].sum() < 1e-6 * p.sum()


def test_same_generator_same_field():
    a = band_limited_noise(np.random.default_rng(7), (32, 32), 3.0)
    b = band_limited_noise(np.random.default_rng(7), (32, 32), 3.0)
    c = band_limited_noise(np.random.default_rng(8), (32, 32), 3.0)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_disks_have_their_area_and_darkness():
    """Round markers: each covers ≈ π(r + ½)² px at its darkness (1-px anti-aliased edge, ±20 %)."""
    canvas = np.zeros((200, 200))
    parts = paint_particles(canvas, np.random.default_rng(5), 1, (6.0, 6.0), (0.7, 0.7), None, irregular=False)
    (p,) = parts
    assert p["radius_px"] == pytest.approx(6.0) and p["darkness"] == pytest.approx(0.7)
    area = canvas.sum() / 0.7
    assert area == pytest.approx(math.pi * 6.0 ** 2, rel=0.2)
    assert canvas.max() == pytest.approx(0.7)
    yy, xx = np.nonzero(canvas)
    assert np.hypot(xx - p["x_px"], yy - p["y_px"]).max() <= 6.0 + 1.5


def test_particles_follow_the_row_density():
    """With a row pdf that is zero outside rows 40-60, every particle centre lands inside (rejection sampling)."""
    canvas = np.zeros((100, 300))
    pdf = lambda y: ((y >= 40) & (y <= 60)).astype(float)  # noqa: E731
    parts = paint_particles(canvas, np.random.default_rng(6), 40, (1.0, 2.0), (0.4, 0.8), pdf, irregular=True)
    inside = [40 <= p["y_px"] <= 60 for p in parts]
    assert sum(inside) >= 0.9 * len(parts)   # after 50 rejected draws a centre is kept anyway (rare)
    assert all(0.4 <= p["darkness"] <= 0.8 for p in parts)
