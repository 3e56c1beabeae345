"""pipeline.channel: the runs and edge crossings against scalar loops over np.median's
median frame (tests/reference/channel_oracles.py), and the refusals of find_channel."""
import numpy as np
import pytest
from reference.channel_oracles import crossing, longest_run

from pipeline.channel import MedianFrame, edge_crossings, find_channel, longest_runs
from pipeline.errors import AnalysisError


def test_longest_runs_equal_the_loop():
    rng = np.random.default_rng(2)
    for _ in range(200):
        m = rng.random((rng.integers(1, 12), rng.integers(1, 40))) < rng.random()
        s, e = longest_runs(m)
        assert [(int(a), int(b)) for a, b in zip(s, e)] == [longest_run(r) for r in m]


def test_median_frame_is_numpys_median_computed_where_read():
    rng = np.random.default_rng(4)
    frames = [rng.random((50, 9)).astype(np.float32) for _ in range(6)]
    med = MedianFrame(frames, block=8)
    r = np.array([0, 3, 49])
    want = np.median(np.stack(frames), axis=0)[r, [1, 2, 8]]
    np.testing.assert_array_equal(med.at(r, np.array([1, 2, 8])), want.astype(np.float32))
    assert med.done.tolist() == [True, False, False, False, False, False, True]   # blocks of rows 0 and 6


def test_column_crossings_equal_the_scalar_walk():
    # all columns walk at once; compared with a scalar walk per column on np.median's
    # median frame: walks reaching either border, plateaus (a == b), values equal to the level
    rng = np.random.default_rng(9)
    for trial in range(30):
        k, h, w = int(rng.integers(1, 8)), int(rng.integers(3, 40)), int(rng.integers(1, 50))
        frames = [((rng.random((h, w)) * 8).round() / 8).astype(np.float32) for _ in range(k)]   # ties
        level = float(rng.choice([0.5, 0.375, float(rng.random())]))
        med_np = np.median(np.stack(frames), axis=0).astype(np.float32)
        for step in (-1, +1):
            cols = np.flatnonzero(rng.random(w) < 0.7)
            if not cols.size:
                continue
            starts = rng.integers(0, h, cols.size)
            got = edge_crossings(MedianFrame(frames, block=int(rng.integers(1, 9))), cols, starts, step, level)
            want = [crossing(med_np[:, x], int(s), step, level) for x, s in zip(cols, starts)]
            # both in float32 arithmetic: equal to float32 rounding of a row index < 40
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)


def _strip(h=40, w=64, top=12, bottom=28, tilt=0.0):
    y = np.arange(h)[:, None]
    x = np.arange(w)[None, :]
    n = ((y >= top + tilt * x) & (y < bottom + tilt * x)).astype(np.float32)
    return [n] * 3, np.ones((h, w), bool)


def test_find_channel_edges_and_tilt_of_a_drawn_strip():
    norm, valid = _strip(h=60, w=100, top=20, bottom=36, tilt=0.05)
    ch = find_channel(norm, 0.5, valid, where="drawn")
    # the drawn edges are t = 20 + 0.05 x and 36 + 0.05 x: the first row in contact is ceil(t)
    # and the level-0.5 crossing half a row outside it, ceil(t) - 0.5, which is t on average
    # over the staircase (the line's intercept within 0.1 row over 100 columns)
    assert ch.top_b == pytest.approx(0.05, abs=0.005) and ch.bottom_b == pytest.approx(0.05, abs=0.005)
    assert ch.top(0.0)[()] == pytest.approx(20.0, abs=0.1) and ch.bottom(0.0)[()] == pytest.approx(36.0, abs=0.1)
    assert ch.tilt_deg == pytest.approx(np.degrees(np.arctan(0.05)), abs=0.3)


@pytest.mark.parametrize("case,match", [
    ("along_y", "not along x: the light band runs along the image rows"),
    ("no_band", "found one in only 0% of the columns"),
    ("fills_height", "fills the image height"),
    ("tilted", "tilted by"),
    ("narrow", "narrower than 4 pixels")])
def test_find_channel_refusals_name_the_problem(case, match):
    h, w = 60, 80
    valid = np.ones((h, w), bool)
    n = np.zeros((h, w), np.float32)
    if case == "along_y":
        n[:, 30:50] = 1.0
    elif case == "tilted":
        y, x = np.mgrid[0:h, 0:w]
        n[(y >= 5 + 0.5 * x) & (y < 12 + 0.5 * x)] = 1.0
    elif case == "narrow":
        n[20:23] = 1.0
    elif case == "fills_height":          # contact from row 0 down, dark below: no top edge
        n[:40] = 1.0
    with pytest.raises(AnalysisError, match=match):
        find_channel([n] * 3, 0.5, valid, where="drawn")
