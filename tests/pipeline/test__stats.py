"""pipeline._stats against independent references: numpy's np.median, sorting by hand,
brute-force threshold search, and a least-squares fit of the inliers alone."""
import numpy as np
import pytest

from pipeline._stats import (MAD_TO_SIGMA, mad, median_1d, median_frames, median_inplace, median_network,
                             median_rows, otsu_threshold, robust_line)

DTYPES = (np.float32, np.float64, np.uint16, np.int64)


def _sorted_median(x):
    """Median by full sort, in float64 (an independent method)."""
    s = np.sort(np.asarray(x, np.float64).ravel())
    n = s.size
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


@pytest.mark.parametrize("dtype", DTYPES)
def test_median_1d_and_inplace_equal_numpy_median(dtype):
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 4, 7, 40, 41, 1000):
        x = (rng.normal(100, 30, n)).astype(dtype)
        want = np.median(x)
        got = median_1d(x)
        # same value and dtype: the medians replace np.median in code whose outputs are
        # stored byte for byte
        assert got == want and np.asarray(got).dtype == np.asarray(want).dtype
        if x.dtype.kind == "f":
            y = x.copy()
            got = median_inplace(y)
            assert got == want and np.asarray(got).dtype == x.dtype
            assert sorted(y.tolist()) == sorted(x.tolist())      # only reordered
        # against a full sort (float64: an integer median of two values is exact there)
        assert float(got) == pytest.approx(_sorted_median(x), rel=1e-6)   # float32 rounding


def test_median_1d_leaves_input_and_handles_nan_and_empty():
    x = np.array([3.0, np.nan, 1.0, 2.0])
    before = x.copy()
    assert np.isnan(median_1d(x)) and np.isnan(np.median(x))
    np.testing.assert_array_equal(x, before)
    assert np.isnan(median_1d(np.array([], np.float32)))
    assert np.isnan(median_inplace(np.array([1.0, np.nan, 2.0])))


@pytest.mark.parametrize("dtype", DTYPES)
def test_median_rows_equals_numpy_median(dtype):
    rng = np.random.default_rng(1)
    for shape in ((5, 1), (5, 2), (3, 9), (4, 40), (2, 3, 6)):
        x = rng.normal(50, 20, shape).astype(dtype)
        want = np.median(x, axis=-1)
        got = median_rows(x)
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)


def test_median_frames_equals_numpy_median():
    rng = np.random.default_rng(2)
    for k in (1, 2, 3, 5, 8, 17, 40, 64, 65):
        for dtype in (np.uint16, np.float32, np.float64):
            a = rng.integers(0, 4000, (k, 9, 11)).astype(dtype)
            if dtype != np.uint16:
                a += rng.random(a.shape).astype(dtype)
            want = np.median(a, axis=0).astype(np.float32)
            np.testing.assert_array_equal(median_frames(a, block=4), want)
            np.testing.assert_array_equal(median_frames(list(a), block=7), want)


def test_median_frames_with_ties_and_every_network_size():
    # every stack size the network serves, and beyond (np.median fallback); many ties
    rng = np.random.default_rng(0)
    for k in list(range(1, 48)) + [63, 64, 65, 80]:
        for dtype in (np.uint16, np.float32):
            a = (rng.random((k, 19, 11)) * 50).astype(dtype)
            want = np.median(a, axis=0).astype(np.float32)
            np.testing.assert_array_equal(median_frames(a, block=4), want)
    ops, outs = median_network(40)
    assert len(outs) == 2 and sum(not s for s, _, _ in ops) < 260   # pruned: far fewer than a sort


def test_median_network_sorts_its_middle_like_a_sort():
    # the 0-1 principle: a comparator network selects correctly for all inputs iff it
    # does for every 0/1 input; brute force for small n, random inputs for n = 40
    for n in range(1, 11):
        ops, outs = median_network(n)
        for bits in range(2 ** n):
            w = [(bits >> i) & 1 for i in range(n)]
            for swap, a, b in ops:
                w[a], w[b] = (w[b], w[a]) if swap else (min(w[a], w[b]), max(w[a], w[b]))
            s = sorted((bits >> i) & 1 for i in range(n))
            assert [w[i] for i in outs] == [s[i] for i in ((n // 2,) if n % 2 else (n // 2 - 1, n // 2))]
    ops, outs = median_network(40)
    assert outs == (19, 20)
    rng = np.random.default_rng(3)
    for _ in range(200):
        w = list(rng.permutation(40))
        for swap, a, b in ops:
            w[a], w[b] = (w[b], w[a]) if swap else (min(w[a], w[b]), max(w[a], w[b]))
        assert (w[19], w[20]) == (19, 20)


def test_mad_is_the_scaled_median_absolute_deviation():
    rng = np.random.default_rng(4)
    x = rng.normal(3.0, 2.0, 20001)
    want = MAD_TO_SIGMA * _sorted_median(np.abs(x - _sorted_median(x)))
    # a sort of float64 values: the same numbers up to the last bit of the subtraction
    assert float(mad(x)) == pytest.approx(want, rel=1e-12)
    # the normal-consistency constant: sigma within 3 standard errors (~1.2 % at n = 2e4)
    assert float(mad(x)) == pytest.approx(2.0, rel=0.03)
    d = np.diff(x.astype(np.float32))
    assert np.asarray(mad(d, centre=0)).dtype == np.float32
    assert float(mad(d, centre=0)) == pytest.approx(MAD_TO_SIGMA * _sorted_median(np.abs(d)), rel=1e-6)
    assert float(mad(np.array([1, 2, 3, 100]))) == pytest.approx(MAD_TO_SIGMA * 1.0)


def test_robust_line_ignores_outliers_and_missing_points():
    rng = np.random.default_rng(5)
    x = np.arange(200.0)
    y = 12.0 - 0.03 * x + rng.normal(0, 0.2, x.size)
    inl = np.ones(x.size, bool)
    out = rng.choice(x.size, 15, replace=False)
    y[out] += rng.choice([-1, 1], out.size) * rng.uniform(5, 30, out.size)
    inl[out] = False
    y[[7, 70]] = np.nan
    inl[[7, 70]] = False
    a, b, rms = robust_line(x, y)
    # the reference: least squares of the true inliers alone; the 3-sigma cut keeps
    # ~99.7 % of them, so the two fits agree far inside the fit's own error (~0.03)
    bb, aa = np.polyfit(x[inl], y[inl], 1)
    assert a == pytest.approx(aa, abs=0.01) and b == pytest.approx(bb, abs=1e-4)
    assert rms == pytest.approx(0.2, rel=0.15)        # the noise put in (200 points)
    a, b, rms = robust_line(x, np.full(x.size, np.nan))
    assert np.isnan(rms)


def _brute_otsu(v, lo, hi, bins):
    """Otsu by trying every cut between bins and computing both class variances directly."""
    hist, edges = np.histogram(np.clip(v, lo, hi), bins=bins, range=(lo, hi))
    c = 0.5 * (edges[1:] + edges[:-1])
    best, arg = -1.0, None
    for k in range(bins - 1):
        n0, n1 = hist[:k + 1].sum(), hist[k + 1:].sum()
        if n0 == 0 or n1 == 0:
            continue
        m0 = (hist[:k + 1] * c[:k + 1]).sum() / n0
        m1 = (hist[k + 1:] * c[k + 1:]).sum() / n1
        between = n0 * n1 * (m0 - m1) ** 2
        if between > best * (1 + 1e-12):
            best, arg = between, c[k]
    return arg


def test_otsu_threshold_maximises_the_between_class_variance():
    rng = np.random.default_rng(6)
    for f0, s0, s1 in ((0.3, 0.1, 0.1), (0.7, 0.05, 0.2), (0.5, 0.15, 0.15)):
        n = 20000
        v = np.r_[rng.normal(0.0, s0, int(f0 * n)), rng.normal(1.0, s1, n - int(f0 * n))]
        v[:20] = 50.0           # hot pixels: clipped into the top bin
        lo, hi = np.percentile(v, [0.5, 99.5])
        want = _brute_otsu(v, lo, hi, 64)
        # the same bin (a bin is (hi - lo) / 64 wide): one threshold, two methods
        assert otsu_threshold(v, bins=64) == pytest.approx(want, abs=1e-9)
        assert 0.0 < want < 1.0
    assert np.isnan(otsu_threshold(np.array([1.0])))
    assert otsu_threshold(np.array([2.0, 2.0, np.nan, 2.0])) == 2.0


def test_otsu_matches_skimage_and_separates_classes():
    # compared with an independent implementation (scikit-image), on skewed classes
    from skimage.filters import threshold_otsu
    rng = np.random.default_rng(0)
    v = np.concatenate([rng.normal(0.0, 0.1, 30000), rng.normal(1.0, 0.15, 10000)])
    t = otsu_threshold(v)

    def between(th):  # between-class variance, computed directly from the samples
        a, b = v[v <= th], v[v > th]
        return a.size * b.size * (a.mean() - b.mean()) ** 2 / v.size ** 2

    # Otsu's optimum is flat between the modes: compare the criterion, not the position
    assert between(t) >= 0.995 * between(threshold_otsu(v))
    assert 0.25 < t < 0.75
