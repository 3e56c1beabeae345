"""pipeline.figures.images: the block reductions behind the figures.

decimate_image is compared with a direct reshape-and-reduce of a padded copy
(an independent route), including partial last bins and float16 input.
"""
import numpy as np
import pytest

from pipeline.figures import decimate_image


def _reference(a, kr, kc, reduce):
    """Pad with the reduce's neutral element to whole bins, then reshape and reduce."""
    n, m = a.shape
    nb, mb = -(-n // kr), -(-m // kc)
    fill = np.inf if reduce is np.minimum else -np.inf
    p = np.full((nb * kr, mb * kc), fill, np.float32)
    p[:n, :m] = a.astype(np.float32)
    return reduce.reduce(reduce.reduce(p.reshape(nb, kr, mb, kc), axis=3), axis=1)


@pytest.mark.parametrize("shape,max_rows,max_cols", [((4001, 1023), 820, 700), ((1000, 1024), 800, 512),
                                                      ((37, 11), 5, 3), ((10, 9), 20, 20)])
@pytest.mark.parametrize("dtype", [np.float32, np.float16, np.float64])
def test_decimate_image_matches_a_padded_reshape(shape, max_rows, max_cols, dtype):
    rng = np.random.default_rng(1)
    a = rng.random(shape).astype(dtype)
    a[shape[0] // 2, shape[1] // 3] = -3.0                 # one dark pixel must survive the minimum
    kr = -(-shape[0] // max_rows) if shape[0] > max_rows else 1
    kc = -(-shape[1] // max_cols) if shape[1] > max_cols else 1
    for reduce in (np.minimum, np.maximum):
        got = decimate_image(a, max_rows, max_cols, reduce=reduce, block_bytes=1 << 16)   # many blocks
        assert got.dtype == np.float32 and got.shape[0] <= max_rows and got.shape[1] <= max_cols
        np.testing.assert_array_equal(got, _reference(a, kr, kc, reduce))
    assert decimate_image(a, max_rows, max_cols).min() == -3.0
