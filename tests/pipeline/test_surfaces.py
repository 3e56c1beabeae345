"""pipeline.surfaces: the robust polynomial fit against the polynomial an image was made of."""
import numpy as np

from pipeline.surfaces import fit_surface


def test_surface_fit_recovers_a_polynomial_despite_outliers():
    # compared with the polynomial the image was made of (closed form)
    rng = np.random.default_rng(3)
    h, w = 37, 53
    xn = (2.0 * np.arange(w) / (w - 1) - 1)[None, :]
    yn = (2.0 * np.arange(h) / (h - 1) - 1)[:, None]
    for dx, dy in ((4, 2), (4, 1), (0, 0), (3, 3)):
        coef = rng.normal(size=(dx + 1, dy + 1)) * 100
        truth = sum(coef[i, j] * xn ** i * yn ** j for i in range(dx + 1) for j in range(dy + 1)) + 1000
        img = truth + rng.normal(0, 1, (h, w))
        # dirt: 1 % of the pixels 100 counts too bright, rejected by the 3-MAD passes (the
        # rejection is about the fit, not the residuals' median: outliers that pull the
        # first fit by more than ~3 sigma would make it reject the inliers instead)
        bad = rng.random((h, w)) < 0.01
        img[bad] += 100
        sel = rng.random((h, w)) < 0.8
        got = fit_surface(img, sel, deg_x=dx, deg_y=dy)
        # least squares of ~1500 points with unit noise: the surface to ~0.1 inside, several
        # times that at the corners where x^4 y^2 terms extrapolate; 0.75 over all pixels
        np.testing.assert_allclose(got, truth, atol=0.75)
    assert fit_surface(img, np.zeros((h, w), bool)) is None
