"""pipeline.zone: the closed-form zone profile against a numerical convolution, and the
width fit on noisy profiles of known width (both blur hypotheses)."""
import numpy as np
import pytest
from scipy.signal import fftconvolve

from pipeline.zone import fit_profiles, fit_zone_profile, zone_model


@pytest.mark.parametrize("width, blur, sigma", [(14.0, 0.0, 0.8), (14.0, 17.9, 1.0), (30.0, 6.0, 2.0), (5.0, 20.0, 0.7)])
def test_closed_form_equals_numerical_convolution(width, blur, sigma):
    # box(width) * box(blur) * Gaussian(sigma), convolved on a 0.01 px grid (FFT):
    # agreement to 5e-3 (the boxes' edges fall on the grid to within one step h = 0.01 px,
    # an error of h times the steepest slope, 1/(sqrt(2 pi) sigma) <= 0.5/px)
    h = 0.01
    x = np.arange(-60, 60 + h / 2, h)
    f = (np.abs(x) <= width / 2).astype(float)
    if blur > 0:
        k = (np.abs(x) <= blur / 2).astype(float)
        f = fftconvolve(f, k / k.sum(), mode="same")
    g = np.exp(-0.5 * (x / sigma) ** 2)
    f = fftconvolve(f, g / g.sum(), mode="same")
    xs = np.arange(-40.0, 40.0, 0.5)
    num = np.interp(xs, x, f)
    assert np.max(np.abs(zone_model(xs, 0.0, width, blur, sigma) - num)) < 5e-3


@pytest.mark.parametrize("blur", [0.0, 12.0])
def test_width_from_noisy_profiles(blur):
    # 200 profiles of a 16 px zone (depth 0.5, noise 0.04, a base slope): the median width
    # within 2 %, and their spread (the per-frame error) below 10 %
    rng = np.random.default_rng(1)
    x = np.arange(0, 70.0)
    xc = rng.uniform(30, 40, 200)
    D = np.array([0.03 + 0.001 * (x - 35) + 0.5 * zone_model(x, c, 16.0, blur, 1.0) + rng.normal(0, 0.04, x.size)
                  for c in xc])
    fits = fit_profiles(np.tile(x, (200, 1)), D, xc + rng.normal(0, 2, 200), 20.0, np.full(200, blur))
    ws = np.array([r["width"] for r in fits])
    assert abs(np.median(ws) / 16.0 - 1) < 0.02
    assert np.std(ws) / 16.0 < 0.1


def test_unknown_exposure_picks_the_blur_that_fits():
    # without the exposure, the better of "no blur" and "blurred over a whole frame": a
    # profile blurred by 17 px is fitted as such, an unblurred one as unblurred
    x = np.arange(0, 80.0)
    for blur_true in (0.0, 17.0):
        d = 0.02 + 0.8 * zone_model(x, 41.3, 14.0, blur_true, 0.8)
        r = fit_zone_profile(x, d, 40.0, 20.0, blur=None, blur_max=17.0)
        assert r["blur"] == blur_true and abs(r["width"] - 14.0) < 0.05


def test_no_zone_no_fit():
    rng = np.random.default_rng(2)
    x = np.arange(0, 60.0)
    out = fit_profiles(x[None], rng.normal(0, 0.03, (1, x.size)), np.array([30.0]), 12.0, np.array([0.0]))
    assert out[0] is None or out[0]["depth"] < 0.15
