"""Metadata resolution: argument > sidecar > timestamp > TIFF tag, each value with its source."""
from __future__ import annotations

import datetime as dt

import numpy as np
import pytest
import tifffile

from pipeline.errors import ConfigError, MetadataError, ParameterError
from pipeline.io import open_recording


def _bcd(counter, t):
    s = f"{counter:08d}{t:%Y%m%d%H%M%S}{t.microsecond:06d}"
    return [int(s[k : k + 2], 16) for k in range(0, 28, 2)]


def _stamped_imagej(path, *, n=6, dt_us=200, finterval=0.5, pixel_um=9.0, level=3000):
    """ImageJ stack whose tags say 9 µm / 0.5 s and whose timestamps say 200 µs."""
    t0 = dt.datetime(2026, 5, 4, 10, 0, 0)
    frames = np.full((n, 16, 40), level, np.uint16)
    for k in range(n):
        frames[k, 0, :14] = _bcd(k + 1, t0 + dt.timedelta(microseconds=dt_us * k))
    tifffile.imwrite(path, frames, imagej=True, resolution=(1 / pixel_um, 1 / pixel_um),
                     metadata={"axes": "TYX", "unit": "um", "finterval": finterval})
    return frames


def test_tags_and_timestamps_without_sidecar(tmp_path):
    f = tmp_path / "r.tif"
    _stamped_imagej(f)
    md = open_recording(f).metadata
    # timestamps beat the TIFF tag for the interval; the tag is the only pixel size
    assert md.frame_interval_s == pytest.approx(200e-6) and md.sources["frame_interval_s"] == "timestamp"
    assert md.pixel_size_m == pytest.approx(9e-6) and md.sources["pixel_size_m"] == "tiff-tag"
    assert md.sidecar_path is None


def test_sidecar_beats_timestamp_and_tag(tmp_path):
    f = tmp_path / "r.tif"
    _stamped_imagej(f)
    (tmp_path / "recording.toml").write_text(
        "pixel_size_um = 2.5\nframe_interval_ms = 0.1\nbit_depth = 14\nv0_mm_s = 0.4\nsliding_direction = '-x'\n")
    md = open_recording(f).metadata
    assert md.pixel_size_m == pytest.approx(2.5e-6) and md.sources["pixel_size_m"] == "sidecar"
    assert md.frame_interval_s == pytest.approx(1e-4) and md.sources["frame_interval_s"] == "sidecar"
    assert md.bit_depth == 14 and md.sources["bit_depth"] == "sidecar"
    assert md.sidecar["v0_m_s"] == pytest.approx(4e-4) and md.sidecar["sliding_sign"] == -1
    assert md.sidecar_path == str(tmp_path / "recording.toml")
    # the exact frame times still come from the timestamps
    assert md.sources["frame_times_s"] == "timestamp"
    np.testing.assert_allclose(md.frame_times_s, 200e-6 * np.arange(6), atol=1e-12)


def test_argument_beats_everything(tmp_path):
    f = tmp_path / "r.tif"
    _stamped_imagej(f)
    (tmp_path / "recording.toml").write_text("pixel_size_um = 2.5\nframe_interval_ms = 0.1\nbit_depth = 14\n")
    md = open_recording(f, pixel_size_m=1e-6, frame_interval_s=5e-5, bit_depth=12).metadata
    assert (md.pixel_size_m, md.frame_interval_s, md.bit_depth) == (1e-6, 5e-5, 12)
    assert {md.sources[k] for k in ("pixel_size_m", "frame_interval_s", "bit_depth")} == {"argument"}


def test_sidecar_false_and_explicit_sidecar(tmp_path):
    f = tmp_path / "r.tif"
    _stamped_imagej(f)
    (tmp_path / "recording.toml").write_text("pixel_size_um = 2.5\n")
    other = tmp_path / "elsewhere.toml"
    other.write_text("pixel_size_um = 4.0\n")
    assert open_recording(f, sidecar=False).metadata.sources["pixel_size_m"] == "tiff-tag"
    md = open_recording(f, sidecar=other).metadata
    assert md.pixel_size_m == pytest.approx(4e-6) and md.sources["pixel_size_m"] == "sidecar"


def test_sidecar_inside_sequence_folder_or_its_parent(tmp_path):
    d = tmp_path / "run1"
    d.mkdir()
    for k in range(3):
        tifffile.imwrite(d / f"img_{k:04d}.tif", np.full((8, 20), 100, np.uint16))
    (tmp_path / "recording.toml").write_text("pixel_size_um = 3.0\n")
    assert open_recording(d).metadata.pixel_size_m == pytest.approx(3e-6)  # parent of the folder
    (d / "recording.toml").write_text("pixel_size_um = 1.0\n")
    assert open_recording(d).metadata.pixel_size_m == pytest.approx(1e-6)  # the folder itself wins
    assert open_recording(d / "img_0000.tif").metadata.pixel_size_m == pytest.approx(1e-6)
    assert open_recording(str(d / "img_*.tif")).metadata.pixel_size_m == pytest.approx(1e-6)


def test_bad_sidecar_raises_on_open(tmp_path):
    f = tmp_path / "r.tif"
    tifffile.imwrite(f, np.zeros((5, 8, 8), np.uint16))
    (tmp_path / "recording.toml").write_text("pixel_size_um = -2\n")
    with pytest.raises(ConfigError, match="pixel_size_um") as e:
        open_recording(f)
    assert "recording.toml" in str(e.value)


def test_missing_pixel_size_is_not_guessed(tmp_path):
    f = tmp_path / "plain.tif"
    tifffile.imwrite(f, np.full((5, 8, 8), 7, np.uint16))
    rec = open_recording(f)
    assert rec.metadata.pixel_size_m is None and rec.metadata.frame_interval_s is None
    with pytest.raises(MetadataError) as e:
        rec.require("pixel_size_m")
    msg = str(e.value)
    assert str(f) in msg and "--pixel-size-um" in msg and "pixel_size_um" in msg and "\n" not in msg
    with pytest.raises(MetadataError, match="frame_interval_ms"):
        rec.require("frame_interval_s")
    assert open_recording(f, pixel_size_m=2e-6).require("pixel_size_m") == 2e-6


@pytest.mark.parametrize("top, bits", [(255, 8), (900, 10), (4000, 12), (4096, 14), (9000, 14), (40000, 16)])
def test_bit_depth_from_data(tmp_path, top, bits):
    frames = np.zeros((9, 8, 8), np.uint16)
    frames[4, 3, 3] = top  # the middle frame is one of the sampled ones
    f = tmp_path / "b.tif"
    tifffile.imwrite(f, frames)
    md = open_recording(f).metadata
    assert md.bit_depth == bits and md.sources["bit_depth"] == "data"


def test_bit_depth_of_8bit_container(tmp_path):
    f = tmp_path / "u8.tif"
    tifffile.imwrite(f, np.zeros((5, 8, 8), np.uint8))
    md = open_recording(f).metadata
    assert md.bit_depth == 8 and md.sources["bit_depth"] == "dtype"


@pytest.mark.parametrize("kw", [
    dict(pixel_size_m=0.0), dict(pixel_size_m=-1e-6), dict(pixel_size_m=float("nan")),
    dict(pixel_size_m=1.0), dict(frame_interval_s=float("inf")), dict(frame_interval_s=0),
    dict(frame_interval_s="1e-3"), dict(bit_depth=12.0), dict(bit_depth=0), dict(bit_depth=True),
])
def test_bad_arguments(tmp_path, kw):
    f = tmp_path / "a.tif"
    tifffile.imwrite(f, np.zeros((5, 8, 8), np.uint16))
    with pytest.raises(ParameterError, match=next(iter(kw))):
        open_recording(f, **kw)


def test_bit_depth_beyond_container(tmp_path):
    f = tmp_path / "u8.tif"
    tifffile.imwrite(f, np.zeros((5, 8, 8), np.uint8))
    with pytest.raises(MetadataError, match="exceeds the 8-bit"):
        open_recording(f, bit_depth=12)
    (tmp_path / "recording.toml").write_text("bit_depth = 16\n")
    with pytest.raises(MetadataError, match="recording.toml"):
        open_recording(f)
