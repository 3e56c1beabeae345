"""pipeline.figures: the reductions behind the fast figures.

decimate_image is compared with a direct reshape-and-reduce of a padded copy
(an independent route), including partial last bins and float16 input; the
per-point split of a slip profile with pandas' groupby + sort; the outline
drawn from contourpy with matplotlib's own ax.contour of the same mask.
"""
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from pipeline.figures import decimate_image
from pipeline.figures.montage import outline
from pipeline.figures.slip_profiles import observation_points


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


def test_points_equal_groupby_then_sort():
    rng = np.random.default_rng(2)
    x = rng.choice([3e-4, 1e-4, 2e-4, np.nan], 200)
    prof = pd.DataFrame({"t_s": rng.permutation(200) * 1e-4, "x_m": x, "ux_m": rng.random(200) * 4e-5})
    got = observation_points(prof, 4e-5)
    want = [(float(xv), g.sort_values("t_s")["t_s"].to_numpy(), g.sort_values("t_s")["ux_m"].to_numpy() / 4e-5)
            for xv, g in prof.groupby("x_m", sort=True)]
    assert [p[0] for p in got] == [w[0] for w in want]
    for (_, t, u), (_, tw, uw) in zip(got, want):
        np.testing.assert_array_equal(t, tw)
        np.testing.assert_array_equal(u, uw)


def test_outline_is_the_contour_of_the_mask():
    """The same 0.5 level, in the same pixel-centre coordinates, as ax.contour draws."""
    mask = np.zeros((40, 60), bool)
    mask[10:30, 5:50] = True
    mask[18:22, 20:24] = False                              # a hole: two closed lines
    fig = Figure()
    ax = fig.add_subplot()
    outline(ax, mask, "cyan")
    ours = sorted((np.round(seg, 9) for seg in ax.collections[0].get_segments()), key=lambda s: s.size)
    ref = ax.contour(mask.astype(float), levels=[0.5])
    theirs = sorted((np.round(p, 9) for p in ref.get_paths()[0].to_polygons(closed_only=False)),
                    key=lambda s: s.size)
    assert len(ours) == len(theirs) == 2
    for a, b in zip(ours, theirs):
        assert {tuple(v) for v in a} == {tuple(v) for v in b}
