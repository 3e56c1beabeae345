"""Slip profiles u_x(t) (pipeline/slip/profile.py) against the rendered wave's truth.

The material at a window is at rest before the zone arrives and has moved by the
unit slip once it (and its wake) left: the profile's first points are near 0, its last
near the rendered Δx, and a point hidden by the zone is flagged ``in_zone``.
"""
import numpy as np
import pytest

from pipeline.slip import FrameCache, measure_slip, slip_profile
from slip_wave import rendered_wave


@pytest.fixture(scope="module")
def profile():
    wv = rendered_wave()
    mm, rec = wv["mm"], wv["rec"]
    ra, rb = mm.channel.row_range(margin=0)
    cache = FrameCache(rec, mm, ra, rb, gains=wv["gains"])
    res = measure_slip(rec, mm, wv["g"], wv["times"], wv["covered"], cache)
    win = res.windows[len(res.windows) // 2]
    return wv, win, slip_profile(mm, wv["g"], wv["times"], cache, win, wv["cfg"].pixel_size_m)


def test_profile_rises_from_rest_to_the_unit_slip(profile):
    wv, win, prof = profile
    px = wv["cfg"].pixel_size_m
    dx_true_m = wv["truth"]["waves"][0]["dx_um"] * 1e-6
    assert list(prof.columns) == ["t_s", "x_m", "ux_m", "frame", "in_zone"]
    assert np.all(np.diff(prof["frame"].to_numpy()) > 0)
    seen = prof[np.isfinite(prof["ux_m"])]
    assert len(seen) >= 5
    # 1 px: the registration of one frame against the mean before-image (no averaging
    # over frames or windows, unlike the unit slip)
    assert abs(seen["ux_m"].iloc[0]) < px
    assert abs(seen["ux_m"].iloc[-1] - dx_true_m) < px
    # the texture is hidden under the zone: those frames are flagged, and not registered
    # unless asked for (through_zone)
    assert prof["in_zone"].any() and not np.isfinite(prof.loc[prof["in_zone"], "ux_m"]).any()
    # x is the window's centre
    assert np.allclose(prof["x_m"], 0.5 * (win.xa + win.xb) * px)


def test_profile_stays_between_rest_and_the_slip(profile):
    # the material only moves one way, by at most the unit slip (a registration outside
    # that range is dropped, NaN)
    wv, win, prof = profile
    px = wv["cfg"].pixel_size_m
    u = prof["ux_m"].to_numpy() / px
    f = np.isfinite(u)
    assert np.all((u[f] >= min(0.0, win.dx_px) - 1.5) & (u[f] <= max(0.0, win.dx_px) + 1.5))
