"""Faster kernels of pipeline.waves give bit-identical values to the implementations
they replaced (kept here as references)."""
import numpy as np
import pytest

from pipeline import waves
from pipeline.waves import column_percentile


def _column_percentile_ref(diagram, q):
    # the previous implementation: numpy's converting transposed copy, 64 columns a block
    diagram = np.asarray(diagram)
    n, w = diagram.shape
    out = np.empty(w, np.float32)
    vi = q / 100.0 * (n - 1)
    lo = int(np.floor(vi))
    hi = min(lo + 1, n - 1)
    g = np.float32(vi - lo)
    for c0 in range(0, w, 64):
        X = np.ascontiguousarray(diagram[:, c0:c0 + 64].T, dtype=np.float32)
        X.partition(lo, axis=1)
        a = X[:, lo]
        b = X[:, lo + 1:].min(axis=1) if hi != lo else a
        d = b - a
        v = a + d * g
        if g >= 0.5:
            v = b - d * (np.float32(1) - g)
        out[c0:c0 + X.shape[0]] = v
    return out


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
@pytest.mark.parametrize("shape", [(500, 300), (1, 7), (9, 1), (1, 1), (40, 129)])
def test_column_percentile_is_bit_identical_to_the_previous_kernel(dtype, shape):
    rng = np.random.default_rng(sum(shape))
    a = rng.normal(0.2, 0.1, shape).astype(dtype)
    a[::7] = a[::7].round(1)            # ties
    for q in (0.0, 25.0, 50.0, 99.0, 100.0):
        got = column_percentile(a, q)
        np.testing.assert_array_equal(got, _column_percentile_ref(a, q))
        np.testing.assert_allclose(got, np.percentile(a.astype(np.float32), q, axis=0), rtol=1e-6, atol=1e-7)
    # a strided (non-contiguous) view
    v = a[::2, ::-1]
    np.testing.assert_array_equal(column_percentile(v, 25.0), _column_percentile_ref(v, 25.0))


def test_float32_threshold_gives_the_float64_comparison():
    # reference: the float32 values compared with the float64 level after a cast
    rng = np.random.default_rng(5)
    x = rng.normal(0, 0.05, 20000).astype(np.float32)
    f32 = [float(x[7]), float(np.nextafter(x[7], np.float32(1))), float(np.nextafter(x[7], np.float32(-1)))]
    levels = f32 + [f + d for f in f32 for d in (1e-12, -1e-12, 3e-9, -3e-9)] + \
        [0.0, -0.0, 0.013, 1e-30, -1e-30, 1e39, -1e39, np.inf, -np.inf, np.nan]
    x[:4] = [np.inf, -np.inf, np.nan, 0.0]
    x[4:7] = f32
    for lv in levels:
        lv = np.float64(lv)
        np.testing.assert_array_equal(waves._above(x, lv), x.astype(np.float64) > lv, err_msg=repr(lv))
    # other precisions are compared as they are
    y = x.astype(np.float64)
    np.testing.assert_array_equal(waves._above(y, np.float64(0.013)), y > 0.013)
