"""pipeline.io.view: a frame range and a crop of a recording.

Compared with: the same frames and pixels indexed directly in the full stack
(numpy slicing of the array the TIFF was written from), pixel for pixel.
"""
import numpy as np
import pytest
import tifffile

from pipeline.errors import ParameterError
from pipeline.io import open_recording
from pipeline.io.view import Crop, RecordingView


@pytest.fixture
def stack(tmp_path):
    data = np.random.default_rng(1).integers(0, 4096, (30, 24, 40)).astype(np.uint16)
    path = tmp_path / "stack.tif"
    tifffile.imwrite(path, data)
    return data, open_recording(path, pixel_size_m=2e-6, frame_interval_s=1e-3)


def test_frames_and_pixels_are_those_of_the_recording(stack):
    data, rec = stack
    view = RecordingView(rec, frames=slice(5, 25), crop=Crop(x0=3, x1=33, y0=4, y1=20))
    assert view.shape == (20, 16, 30) and len(view) == 20
    np.testing.assert_array_equal(view.read_all(), data[5:25, 4:20, 3:33])
    np.testing.assert_array_equal(view[3], data[8, 4:20, 3:33])
    np.testing.assert_array_equal(view.rows(2, 6, frames=[0, 19]), data[[5, 24], 6:10, 3:33])
    chunks = [c for _, c in view.iter_chunks(7)]
    np.testing.assert_array_equal(np.concatenate(chunks), data[5:25, 4:20, 3:33])


def test_only_the_selected_frames_are_read(stack):
    _, rec = stack
    view = RecordingView(rec, frames=slice(10, 14))
    before = rec.pages_touched
    view.read_all()
    assert rec.pages_touched - before == 4


def test_times_stay_those_of_the_recording(stack):
    _, rec = stack
    view = RecordingView(rec, frames=slice(-10, None))
    assert view.frame_offset == 20
    np.testing.assert_allclose(view.metadata.frame_times_s, np.arange(20, 30) * 1e-3)
    assert view.metadata.pixel_size_m == 2e-6
    assert view.identity()["selection"] == {"frames": [20, 30], "crop": None}


@pytest.mark.parametrize("frames, crop, message", [
    (slice(28, 29), None, "selects 1 of the 30 frames"),
    (slice(0, 30, 2), None, "consecutive"),
    (None, Crop(0, 41, 0, 10), "does not fit"),
    (None, Crop(5, 10, 20, 25), "does not fit"),
])
def test_bad_selections_are_refused_by_name(stack, frames, crop, message):
    _, rec = stack
    with pytest.raises(ParameterError, match=message):
        RecordingView(rec, frames=frames, crop=crop)
