"""``SpaceTime.to_xarray``: labelled coordinates that carry the diagram's calibration.

Compared with truth: a dark box of known position and speed is painted into a
synthetic recording; the zone's centre and speed read off the DataArray's own
coordinates (metres, seconds) must be the painted ones.
"""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("xarray", reason="to_xarray needs xarray (the [viewer] or [test] extra)")

from pipeline.masks import build_mask_model  # noqa: E402
from pipeline.measure import ArrayRecording  # noqa: E402
from pipeline.spacetime import stream_spacetime  # noqa: E402

PX = 2.8e-6          # m per pixel
N = 10
STEP_PX = 4          # the box moves 4 columns per frame


def _diagrams(times_s):
    img = np.full((N, 40, 64), 200, np.uint16)
    img[:, 12:28] = 2000                                   # the contact strip
    for k in range(N):
        img[k, 12:28, 10 + STEP_PX * k:18 + STEP_PX * k] = 200   # an 8-px detached box
    rec = ArrayRecording(img, pixel_size_m=PX, frame_interval_s=1e-3)
    return stream_spacetime(rec, build_mask_model(rec), times_s, progress=False)


def test_zone_centre_and_speed_from_the_coordinates_are_the_painted_ones():
    # uneven frame times (as camera timestamps may be): t must be them, not a nominal grid
    times = np.cumsum(np.r_[0.0, np.full(N - 1, 1e-3)]) + 1e-5 * np.sin(np.arange(N))
    st = _diagrams(times)
    da = st.lines[1].to_xarray(pixel_size_m=PX)
    assert da.name == "P2" and da.dims == ("t", "x") and da.attrs["quantity"] == "darkness"
    assert da.x.attrs["units"] == "m" and da.t.attrs["units"] == "s"
    np.testing.assert_allclose(da.t.values, times, rtol=0, atol=0)   # the same array, passed through
    np.testing.assert_array_equal(da.frame.values, np.arange(N))
    dark = da.where(da > 0.2, 0.0)
    centre_m = ((dark * dark.x).sum("x") / dark.sum("x")).values
    truth_m = (13.5 + STEP_PX * np.arange(N)) * PX        # box columns 10+4k .. 17+4k
    # the smoothing (sigma 1 px along x) is symmetric and the box is far from the edges:
    # the centroid is the box's centre to well under a tenth of a pixel
    np.testing.assert_allclose(centre_m, truth_m, atol=0.1 * PX)
    # the speed fitted against the labelled times: the painted 4 px per frame over those times
    speed = np.polyfit(da.t.values, centre_m, 1)[0]
    truth_speed = np.polyfit(times, truth_m, 1)[0]
    assert speed == pytest.approx(truth_speed, rel=1e-3)   # centroid error / 36 px travel


def test_other_quantities_and_row_coordinate():
    st = _diagrams(np.arange(N) * 1e-3)
    line = st.lines[0]
    det = line.to_xarray(pixel_size_m=PX, quantity="detached")
    # inside the box (column 30 in frame 4 is columns 26..33) the line is wholly detached
    assert float(det.sel(t=4e-3, x=30 * PX, method="nearest")) == pytest.approx(1.0)
    inten = line.to_xarray(pixel_size_m=PX, quantity="intensity")
    assert inten.attrs["units"] == "counts"
    # far from the box: the strip's 2000 counts, the box's 200
    assert float(inten.sel(t=0.0, x=50 * PX, method="nearest")) == pytest.approx(2000, rel=1e-3)
    assert float(inten.sel(t=4e-3, x=30 * PX, method="nearest")) == pytest.approx(200, rel=1e-3)
    np.testing.assert_allclose(det.row_px.values, line.rows)
    assert det.attrs["fraction"] == line.fraction and det.attrs["pixel_size_m"] == PX


@pytest.mark.parametrize("kw, match", [({"pixel_size_m": 0.0}, "pixel_size_m"),
                                       ({"pixel_size_m": float("nan")}, "pixel_size_m"),
                                       ({"pixel_size_m": PX, "quantity": "gain"}, "quantity")])
def test_bad_arguments(kw, match):
    st = _diagrams(np.arange(N) * 1e-3)
    with pytest.raises(ValueError, match=match):
        st.channel.to_xarray(**kw)
