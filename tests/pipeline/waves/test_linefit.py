"""The robust line fit: slope against the generating law, an honest standard error, and
the soft-L1 minimum scipy's least_squares finds."""
import numpy as np
from scipy.optimize import least_squares

from pipeline.waves import fit_line


def test_fit_line_recovers_slope_and_its_stderr_is_honest():
    # compared with the generating law; the stated stderr must cover the error at the
    # 2-sigma level in >= 90 % of independent trials (Gaussian noise, OLS theory: 95 %)
    rng = np.random.default_rng(0)
    t = np.linspace(0, 0.02, 40)
    hits = []
    for _ in range(200):
        x = 10 + 3000.0 * t + rng.normal(0, 0.4, t.size)
        f = fit_line(t, x)
        hits.append(abs(f.v - 3000.0) <= 2 * f.se_v)
    assert np.mean(hits) >= 0.9
    # with a 40 px outlier the robust fit stays within 1 % of the true slope (least
    # squares would be pulled by 40 (t5 - mean t) / sum (t - mean t)^2 ~ -210 px/s, 7 %)
    x = 10 + 3000.0 * t + rng.normal(0, 0.2, t.size)
    x[5] += 40
    assert abs(fit_line(t, x).v - 3000.0) < 30


def test_fit_line_is_the_soft_l1_minimum_of_least_squares():
    # reference: scipy.optimize.least_squares(loss="soft_l1") with tight tolerances, the
    # same scale and start as fit_line uses; heavy-tailed noise and outliers. Tolerance:
    # a millionth of the stated error (the two optimisers stop at different last digits)
    rng = np.random.default_rng(4)
    for _ in range(60):
        n = int(rng.integers(3, 150))
        t = np.sort(rng.uniform(0, 0.03, n))
        x = 7.0 + rng.normal(0, 2000) * t + rng.standard_t(1.5, n) * rng.uniform(0.05, 2)
        f = fit_line(t, x)
        tt = t - t.mean()
        v0, a0 = np.polyfit(tt, x, 1)
        r0 = x - (a0 + v0 * tt)
        scale = max(1.4826 * np.median(np.abs(r0 - np.median(r0))), 0.15)
        ref = least_squares(lambda p: p[0] + p[1] * tt - x, [a0, v0], loss="soft_l1", f_scale=scale,
                            ftol=1e-15, xtol=1e-15, gtol=1e-15)
        assert abs(f.v - ref.x[1]) <= 1e-6 * f.se_v + 1e-9 * abs(ref.x[1])
        assert abs(f.x0 - ref.x[0]) <= 1e-6 * (abs(ref.x[0]) + scale)


def test_fit_line_edge_cases():
    # fewer than 3 finite points, or no time span: no fit; NaN points are left out
    t = np.arange(5) * 1e-3
    assert fit_line(t[:2], t[:2]) is None
    assert fit_line(np.zeros(5), np.arange(5.0)) is None
    x = 2.0 + 500.0 * t
    x[2] = np.nan
    f = fit_line(t, x)
    assert f.n == 4 and abs(f.v - 500.0) < 1e-6 * 500.0
