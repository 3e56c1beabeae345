"""The derived diagrams and their kernels against the straightforward scipy/numpy
computations (scipy.ndimage filters, np.percentile, np.median) and closed forms."""
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d, median_filter

from pipeline.waves import (WaveSettings, baseline_correct, column_percentile, noise_level,
                            piecewise_baseline_correct, running_median_x, smooth_x)
from pipeline.waves.diagrams import DerivedRows, ScaledRows, sampled_noise


@pytest.mark.parametrize("shape,size", [((7, 64), 31), ((5, 9), 31), ((40, 300), 5), ((3, 1), 3)])
def test_running_median_equals_scipy_median_filter(shape, size):
    # reference: scipy.ndimage.median_filter with a 1 x size footprint, 'nearest' borders
    rng = np.random.default_rng(1)
    a = rng.normal(0, 1, shape).astype(np.float32)
    a[:, ::7] = 0.25            # ties
    ref = median_filter(a, size=(1, size), mode="nearest")
    assert np.array_equal(running_median_x(a, size), ref)
    # float16 input: the same as filtering its float32 values
    h = a.astype(np.float16)
    assert np.array_equal(running_median_x(h, size), median_filter(h.astype(np.float32), size=(1, size),
                                                                   mode="nearest"))


@pytest.mark.parametrize("sigma", [0.0, 2.0, 6.0, 16.0])
def test_smooth_x_equals_scipy_gaussian_filter1d(sigma):
    # reference: scipy.ndimage.gaussian_filter1d along x, 'nearest' borders; 2e-6: float32
    # rounding of a weighted sum of ~100 unit-variance values
    rng = np.random.default_rng(2)
    a = rng.normal(0, 1, (30, 257)).astype(np.float32)
    ref = gaussian_filter1d(a, sigma, axis=1, mode="nearest") if sigma else a
    out = smooth_x(a, sigma)
    assert out.dtype == np.float32 and out.shape == a.shape
    np.testing.assert_allclose(out, ref, rtol=0, atol=2e-6)
    np.testing.assert_allclose(smooth_x(a[3], sigma), ref[3], rtol=0, atol=2e-6)


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
@pytest.mark.parametrize("shape", [(500, 300), (1, 7), (9, 1), (1, 1), (40, 129)])
def test_column_percentile_equals_numpy(dtype, shape):
    # reference: np.percentile(axis=0, linear interpolation) of the float32 values; 1e-6
    # relative: float32 interpolation between two order statistics; ties and a strided view
    rng = np.random.default_rng(sum(shape))
    a = rng.normal(0.2, 0.1, shape).astype(dtype)
    a[::7] = a[::7].round(1)            # ties
    for q in (0.0, 25.0, 50.0, 87.5, 99.0, 100.0):
        np.testing.assert_allclose(column_percentile(a, q), np.percentile(a.astype(np.float32), q, axis=0),
                                   rtol=1e-6, atol=1e-7)
    v = a[::2, ::-1]
    np.testing.assert_allclose(column_percentile(v, 25.0), np.percentile(v.astype(np.float32), 25.0, axis=0),
                               rtol=1e-6, atol=1e-7)


def test_noise_level_and_baseline_equal_numpy():
    # references: the MAD formula with np.median; np.percentile per column; 1e-6 relative:
    # float32 differences
    rng = np.random.default_rng(3)
    for n, w in ((1000, 70), (17, 5), (2, 3)):
        a = rng.normal(0, 1, (n, w)).astype(np.float32)
        d = np.diff(a, axis=0)
        ref = 1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2)
        assert noise_level(a) == pytest.approx(float(ref), rel=1e-6)
        np.testing.assert_allclose(baseline_correct(a), a - np.percentile(a, 25.0, axis=0)[None, :], atol=1e-6)
    a = rng.normal(0, 1, (20, 10))
    a[3, 4] = np.nan
    assert np.isnan(noise_level(a))      # as np.median: NaN in, NaN out


def test_piecewise_baseline_removes_the_step_a_passage_leaves():
    # a column whose contact state steps at a passage (texture slipped): after the
    # piecewise baseline neither side keeps a step; one baseline per column (its 25th
    # percentile, the early state) leaves the later state 0.5 dark
    d = np.zeros((60, 4), np.float32)
    d[31:, 2] = 0.5
    t = np.arange(60.0)
    law = [(0.0, 1.0, 30.0, 0.5, -np.inf, np.inf)]      # the zone at x = t - 30
    out = piecewise_baseline_correct(d, t, law, q=25.0)
    assert np.abs(out[36:, 2]).max() == 0.0 and np.abs(out[:28]).max() == 0.0
    assert baseline_correct(d)[36:, 2].min() == 0.5


def test_difference_rows_equal_the_whole_array_formula():
    # reference: the running median of the whole frame-difference diagram (row 0 = 0)
    rng = np.random.default_rng(6)
    a = rng.normal(0, 1, (600, 90)).astype(np.float32)
    d = np.zeros_like(a)
    d[1:] = a[1:] - a[:-1]
    ref = median_filter(d, size=(1, 31), mode="nearest")
    r = DerivedRows(a, "diff", median_px=31)
    blocks = np.concatenate([r.block(s, min(600, s + 256)) for s in range(0, 600, 256)])
    assert np.array_equal(blocks, ref)
    frames = [0, 1, 255, 256, 599]
    assert np.array_equal(r.take(frames), ref[frames])
    assert np.array_equal(r.take_cols(frames, 10, 50), ref[frames, 10:50])
    out = np.empty(a.shape, np.float32)
    assert r.materialize(out).full is out and np.array_equal(out, ref)
    # and the sampled noise of a smoothed version equals noise_level of the whole (all
    # pairs are sampled for 600 frames; 1e-5: float32 sums in a different order)
    r2 = DerivedRows(a, "diff", median_px=31)
    assert sampled_noise(r2, 6.0) == pytest.approx(noise_level(gaussian_filter1d(ref, 6.0, axis=1,
                                                                                mode="nearest")), rel=1e-5)


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
def test_baseline_rows_equal_the_float32_formula(dtype):
    # reference: convert each operand to float32, then subtract
    rng = np.random.default_rng(8)
    raw = rng.normal(0.3, 0.1, (40, 90)).astype(dtype)
    base = column_percentile(raw, 25.0)
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)    # noqa: E731
    frames = np.array([0, 3, 4, 17, 39])
    D = DerivedRows(raw, "base", base)
    np.testing.assert_array_equal(D.block(5, 30), f32(raw[5:30]) - base[None, :])
    np.testing.assert_array_equal(D.take(frames), f32(raw[frames]) - base[None, :])
    np.testing.assert_array_equal(D.take_cols(frames, 10, 50), f32(raw[frames, 10:50]) - base[None, 10:50])
    Dd = DerivedRows(raw, "diff", median_px=5)
    prev = np.maximum(frames - 1, 0)
    ref = median_filter(f32(raw[frames]) - f32(raw[prev]), size=(1, 5), mode="nearest")
    np.testing.assert_array_equal(Dd.take(frames), ref)
    np.testing.assert_array_equal(Dd.take_cols(frames, 10, 50), ref[:, 10:50])
    assert D.block(0, 2).dtype == Dd.take(frames).dtype == np.float32


def test_sampled_noise_level_estimates_the_whole_diagram_noise():
    # a long diagram (more frame pairs than WaveSettings.noise_max_pairs): the level from
    # the evenly spread runs of pairs must agree with noise_level over all pairs (white
    # noise of known sigma 0.01 plus static texture, which the frame differences remove);
    # 1 % and 3 %: the sampling error of a MAD over 1000 x 300 and fewer effective values
    rng = np.random.default_rng(8)
    n, w = 3 * WaveSettings().noise_max_pairs, 300
    D = (rng.normal(0, 0.01, (n, w)) + rng.normal(0, 0.3, w)[None, :]).astype(np.float32)
    r = DerivedRows(D, "base", column_percentile(D, 25.0))
    full = noise_level(D)
    assert full == pytest.approx(0.01, rel=0.01)
    assert sampled_noise(r, 0.0) == pytest.approx(full, rel=0.01)
    sm = noise_level(gaussian_filter1d(D, 6.0, axis=1, mode="nearest"))
    assert sampled_noise(r, 6.0) == pytest.approx(sm, rel=0.03)
    # fewer pairs: the same estimator on fewer values (5 %: 100 x 300 differences)
    assert sampled_noise(DerivedRows(D, "array"), 0.0, max_pairs=100) == pytest.approx(full, rel=0.05)


def test_scaled_rows_give_the_smoothed_rows_and_levels():
    # reference: gaussian_filter1d of the whole rows (a band of columns gives the same
    # values: it is made from the columns a kernel radius beyond); levels = 6 sigma
    rng = np.random.default_rng(9)
    D = rng.normal(0, 0.01, (300, 200)).astype(np.float32)
    sc = ScaledRows(DerivedRows(D, "array"), [0.0, 6.0])
    frames = [3, 40, 41, 299]
    whole = gaussian_filter1d(D[frames], 6.0, axis=1, mode="nearest")
    np.testing.assert_allclose(sc.rows(1, frames), whole, atol=2e-6)
    np.testing.assert_allclose(sc.rows(1, frames, (50, 120)), whole[:, 50:120], atol=2e-6)
    assert sc.level(0) == pytest.approx(max(6 * noise_level(D), 0.02), rel=1e-6)
