"""The slip-profile table and the marker templates against their former computations.

References kept here: the former row-wise construction of the slip-profile table, and
one :meth:`FrameCache.mean` per marker patch (now one :meth:`FrameCache.means` pass).
"""
import numpy as np
import pandas as pd
import pytest

from pipeline.measure import ArrayRecording
from pipeline.slip.profile import _profile_frame


def _profile_frame_ref(times, frames, u_px, hidden, xc, pixel_size_m):
    """The former construction: a row per frame, then a column inserted, one replaced."""
    out = [(times[f], u_px[int(f)], int(f), bool(hidden[f])) for f in frames]
    df = pd.DataFrame(out, columns=["t_s", "ux_px", "frame", "in_zone"])
    df.insert(1, "x_m", xc * pixel_size_m)
    df["ux_m"] = df.pop("ux_px") * pixel_size_m
    return df[["t_s", "x_m", "ux_m", "frame", "in_zone"]]


@pytest.mark.parametrize("n", [1, 7, 60])
def test_profile_table_equals_the_row_wise_table(n):
    rng = np.random.default_rng(n)
    times = np.cumsum(rng.uniform(1e-4, 3e-4, 200))
    frames = np.unique(rng.integers(0, 200, n))
    u_px = {int(f): (np.nan if rng.random() < 0.3 else float(rng.normal(0, 5))) for f in frames}
    hidden = rng.random(200) < 0.5
    new = _profile_frame(times, frames, u_px, hidden, 41.5, 2.8e-6)
    ref = _profile_frame_ref(times, frames, u_px, hidden, 41.5, 2.8e-6)
    pd.testing.assert_frame_equal(new, ref, check_exact=True)
    assert new.to_csv() == ref.to_csv()


def test_marker_templates_in_one_pass_equal_one_mean_each():
    # reference: FrameCache.mean per marker patch (as marker_profile took its templates)
    from pipeline.slip import FrameCache

    rng = np.random.default_rng(0)
    frames = rng.integers(100, 4000, size=(30, 40, 60)).astype(np.uint16)
    rec = ArrayRecording(frames, pixel_size_m=2.8e-6, frame_interval_s=1e-3)
    cache = FrameCache(rec, None, 5, 35, max_frames=4, gains=rng.uniform(0.9, 1.1, 30))
    ref_frames = [3, 4, 5, 6, 7, 8, 9, 10]
    reqs = [(ref_frames, (cy - 6, cy + 7), (cx - 6, cx + 7)) for cy, cx in [(6, 6), (10, 30), (23, 53), (10, 30)]]
    got = cache.means(reqs)
    for (fr, rows, cols), g in zip(reqs, got):
        np.testing.assert_array_equal(g, cache.mean(fr, rows, cols))
