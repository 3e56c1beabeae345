"""PCO files as CamWare writes them, and what the camera says about them.

Every file is built here from a known stack with tifffile or ``struct``
(independent of detwave's writers); the truth is that stack and the numbers
written into the headers.
"""
from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest
import tifffile

from pipeline.errors import DetwaveWarning, RecordingError
from pipeline.io import open_recording

H, W = 12, 40


def _frames(n, seed=7):
    return np.random.default_rng(seed).integers(0, 4096, size=(n, H, W)).astype(np.uint16)


def _b16(frame, *, header_len=512, pad=0, size_field=None, extended=None, comment=b""):
    """'PCO-', int32 file size, header length, width, height; optional extended header and comment."""
    pixels = np.asarray(frame, "<u2").tobytes()
    size = header_len + len(pixels) + pad
    head = bytearray(header_len)
    head[:4] = b"PCO-"
    struct.pack_into("<iiii", head, 4, size if size_field is None else size_field, header_len, W, H)
    if extended is not None:  # -1, colour mode, b/w min, b/w max, lin/log (PCO manuals' table)
        struct.pack_into("<5i", head, 20, -1, *extended)
    head[128 : 128 + len(comment)] = comment
    return bytes(head) + pixels + b"\x00" * pad


# ----------------------------------------------------------------- .b16 with trailing bytes
def test_padded_b16_reads_with_one_warning(tmp_path):
    frames = _frames(3)
    for k, fr in enumerate(frames):
        (tmp_path / f"img_{k + 1:04d}.b16").write_bytes(_b16(fr, pad=4096))
    with pytest.warns(DetwaveWarning, match="4096 bytes after the pixels") as rec_w:
        rec = open_recording(tmp_path, sidecar=False)
    assert len([w for w in rec_w if issubclass(w.category, DetwaveWarning)]) == 1  # once per sequence
    assert "2 other .b16 file(s)" in str(rec_w[0].message) and "\n" not in str(rec_w[0].message)
    np.testing.assert_array_equal(rec.read_all(), frames)


def test_padded_b16_whose_size_field_counts_the_padding(tmp_path):
    f = tmp_path / "one.b16"
    fr = _frames(1)[0]
    f.write_bytes(_b16(fr, pad=100))  # the size field says the whole file
    with pytest.warns(DetwaveWarning, match="100 bytes"):
        np.testing.assert_array_equal(open_recording(f)[0], fr)


@pytest.mark.parametrize("cut, match", [(1, "truncated"), (1000, "truncated")])
def test_short_b16_still_refused(tmp_path, cut, match):
    f = tmp_path / "short.b16"
    f.write_bytes(_b16(_frames(1)[0], size_field=512 + H * W * 2)[:-cut])
    with pytest.raises(RecordingError, match=match):
        open_recording(f)


def test_b16_size_field_smaller_than_its_pixels_refused(tmp_path):
    f = tmp_path / "x.b16"
    f.write_bytes(_b16(_frames(1)[0], size_field=600, pad=4096))
    with pytest.raises(RecordingError, match="header says 600 bytes, but 40x12 pixels"):
        open_recording(f)


def test_b16_extended_header_and_comment_reach_camera_metadata(tmp_path):
    fr = _frames(1)[0]
    comment = b"Camera: pco.dimax HS4\r\nFrame rate: 2000 Hz\r\nExposure time: 150 us\r\nDelay: 3\r\n"
    f = tmp_path / "c.b16"
    f.write_bytes(_b16(fr, extended=(0, 10, 4000, 0), comment=comment))
    rec = open_recording(f, sidecar=False)
    np.testing.assert_array_equal(rec[0], fr)
    cam = rec.metadata.camera
    assert cam["camera"] == "pco.dimax HS4" and cam["b16_colour_mode"] == 0
    assert cam["b16_bw_lut"] == [10, 4000, "linear"]
    assert cam["exposure_s"] == pytest.approx(150e-6) and "delay" not in cam  # a bare number: no unit given
    assert rec.metadata.frame_interval_s == pytest.approx(1 / 2000)
    assert rec.metadata.sources["frame_interval_s"] == "camera"
    # the user's value wins, with its own label
    md = open_recording(f, sidecar=False, frame_interval_s=1e-3).metadata
    assert md.frame_interval_s == 1e-3 and md.sources["frame_interval_s"] == "argument"


# ----------------------------------------------------------------- .pcoraw
def _pcoraw(path, frames, text=b"Camera: pco.dimax\nFrame rate: 4000 Hz\nExposure time: 0.2 ms\n", **kw):
    with tifffile.TiffWriter(path, bigtiff=True) as tw:
        tw.write(frames, photometric="minisblack", extratags=[(50495, 7, len(text), text, True)], **kw)


def test_pcoraw_with_tag_50495_reads_pixels_and_camera_metadata(tmp_path):
    frames = _frames(6)
    f = tmp_path / "run 7.pcoraw"
    _pcoraw(f, frames)
    with tifffile.TiffFile(f) as t:
        assert t.is_bigtiff and t.pages[0].tags[50495].name == "PCO_RAW"
    rec = open_recording(f, sidecar=False)
    assert rec.format == "pcoraw" and rec.shape == (6, H, W)
    np.testing.assert_array_equal(rec.read_all(), frames)
    md = rec.metadata
    assert md.camera["pco_raw_tag_bytes"] == 60 and md.camera["camera"] == "pco.dimax"
    assert md.camera["exposure_s"] == pytest.approx(2e-4)
    assert md.frame_interval_s == pytest.approx(2.5e-4) and md.sources["frame_interval_s"] == "camera"
    np.testing.assert_allclose(md.frame_times_s, 2.5e-4 * np.arange(6))
    assert md.pixel_size_m is None  # never from the camera
    (tmp_path / "recording.toml").write_text("frame_interval_ms = 0.5\n")
    md = open_recording(f).metadata
    assert md.frame_interval_s == pytest.approx(5e-4) and md.sources["frame_interval_s"] == "sidecar"


def test_pcoraw_found_in_a_folder_with_its_rec_file(tmp_path):
    frames = _frames(4)
    _pcoraw(tmp_path / "rec.pcoraw", frames, text=b"\x01\x02binary")
    (tmp_path / "rec.rec").write_text("Camera serial number: 1234\nBinning horz./vert.: 2 / 2\n"
                                      "Exposure / Delay: 150 us / 0 ms\n")
    rec = open_recording(tmp_path, sidecar=False)
    np.testing.assert_array_equal(rec.read_all(), frames)
    cam = rec.metadata.camera
    assert cam["serial_number"] == "1234" and cam["binning"] == "2 / 2"
    assert cam["exposure_s"] == pytest.approx(150e-6) and "rec.rec" in cam["read_from"]
    assert rec.metadata.frame_interval_s is None  # nobody gave one: not guessed


def _patch_compression(path, code):
    with tifffile.TiffFile(path) as t:
        offsets = [p.tags[259].valueoffset for p in t.pages]
        bo = t.byteorder
    raw = bytearray(path.read_bytes())
    for off in offsets:
        struct.pack_into(bo + "H", raw, off, code)
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("name, pco", [("prop.pcoraw", True), ("prop.tif", False)])
def test_unknown_compression_says_how_to_export(tmp_path, name, pco):
    f = tmp_path / name
    _pcoraw(f, _frames(3))
    _patch_compression(f, 60123)  # not a compression tifffile (or TIFF) knows
    with pytest.raises(RecordingError) as e:
        open_recording(f)
    msg = str(e.value)
    assert "\n" not in msg and "unknown scheme, TIFF compression 60123" in msg
    assert "multi-page TIFF" in msg and ".b16" in msg
    assert ("proprietary" in msg) == pco


# ----------------------------------------------------------------- camera metadata in TIFF tags
def test_tiff_description_frame_rate_and_exif_exposure(tmp_path):
    frames = _frames(5)
    f = tmp_path / "cam.tif"
    tifffile.imwrite(f, frames, photometric="minisblack", metadata=None,
                     description="Frame rate [fps]: 1250\nROI: 1,1,40,12\nGain = 2",
                     extratags=[(33434, 5, 1, (1, 4000), True), (272, "s", 0, "pco.edge 5.5", True)])
    rec = open_recording(f, sidecar=False)
    np.testing.assert_array_equal(rec.read_all(), frames)
    md = rec.metadata
    assert md.frame_interval_s == pytest.approx(1 / 1250) and md.sources["frame_interval_s"] == "camera"
    assert md.camera["exposure_s"] == pytest.approx(2.5e-4) and md.camera["camera"] == "pco.edge 5.5"
    assert md.camera["roi"] == "1,1,40,12" and "gain" not in md.camera


def test_imagej_interval_beats_the_camera_and_bare_numbers_are_ignored(tmp_path):
    f = tmp_path / "ij.tif"
    tifffile.imwrite(f, _frames(4), imagej=True, metadata={"axes": "TYX", "finterval": 0.01})
    md = open_recording(f, sidecar=False).metadata
    assert md.sources["frame_interval_s"] == "tiff-tag" and "frame_interval_s" not in md.camera
    g = tmp_path / "bare.tif"
    tifffile.imwrite(g, _frames(4), photometric="minisblack", metadata=None, description="Frame rate: 1250")
    md = open_recording(g, sidecar=False).metadata
    assert md.frame_interval_s is None and md.sources["frame_interval_s"] is None


# ----------------------------------------------------------------- frame by frame (issue 12, M6)
def _frame_by_frame(path, frames):
    with tifffile.TiffWriter(path) as tw:
        for fr in frames:
            tw.write(fr)  # tifffile's default: one 'shaped' series per call


def test_stack_written_one_frame_per_call_is_one_stack(tmp_path):
    frames = _frames(300)
    f = tmp_path / "fbf.tif"
    _frame_by_frame(f, frames)
    with tifffile.TiffFile(f) as t:
        assert len(t.series) == 300  # what tifffile itself sees
    rec = open_recording(f, sidecar=False)
    assert rec.shape == (300, H, W)
    np.testing.assert_array_equal(rec.read_all(), frames)
    np.testing.assert_array_equal(rec.rows(3, 5, frames=[299, 0]), frames[[299, 0], 3:5])


@pytest.mark.parametrize("odd", [np.zeros((H, W + 1), np.uint16), np.zeros((H, W), np.uint8),
                                 np.zeros((H, W), np.uint32)])
def test_frame_by_frame_with_one_odd_page_names_it(tmp_path, odd):
    frames = list(_frames(20))
    frames[13] = odd
    f = tmp_path / "odd.tif"
    _frame_by_frame(f, frames)
    with pytest.raises(RecordingError, match="page 13") as e:
        open_recording(f)
    assert "\n" not in str(e.value) and "different shapes ((12, 40), (12, 40)" not in str(e.value)


def test_several_series_that_differ_are_named_without_contradiction(tmp_path):
    f = tmp_path / "two.tif"
    with tifffile.TiffWriter(f) as tw:
        tw.write(_frames(3), photometric="minisblack")
        tw.write(np.zeros((2, H + 4, W), np.uint16), photometric="minisblack")
    with pytest.raises(RecordingError, match=r"2 image series that differ .*1 of \(3, 12, 40\) uint16, "
                                             r"1 of \(2, 16, 40\) uint16") as e:
        open_recording(f)
    assert "\n" not in str(e.value)


def test_several_series_of_equal_frames_are_one_stack(tmp_path):
    a, b = _frames(3), _frames(4, seed=8)
    f = tmp_path / "two.tif"
    with tifffile.TiffWriter(f) as tw:
        tw.write(a, photometric="minisblack")
        tw.write(b, photometric="minisblack")
    np.testing.assert_array_equal(open_recording(f).read_all(), np.concatenate([a, b]))


# ----------------------------------------------------------------- timestamps that lie (issue 12, L2)
def _bcd(counter, micros):
    import datetime as dt

    t = dt.datetime(2026, 5, 4, 10, 0, 0) + dt.timedelta(microseconds=int(micros))
    s = f"{counter:08d}{t:%Y%m%d%H%M%S}{t.microsecond:06d}"
    return [int(s[k : k + 2], 16) for k in range(0, 28, 2)]


def _stamped(path, counters, micros):
    frames = np.full((len(counters), 16, 32), 2000, np.uint16)
    for k, (c, us) in enumerate(zip(counters, micros)):
        frames[k, 0, :14] = _bcd(c, us)
    tifffile.imwrite(path, frames, photometric="minisblack")


def test_a_stamp_going_backwards_is_not_trusted(tmp_path):
    f = tmp_path / "back.tif"
    micros = [0, 100, 200, 300, -5_000_000, 500, 600, 700]  # frame 4's clock went back 5 s
    _stamped(f, range(1, 9), micros)
    with pytest.warns(DetwaveWarning, match="1 PCO timestamp.* backwards .*frame 4"):
        md = open_recording(f, sidecar=False).metadata
    # without the bad stamp the times are the true 100 µs steps; frame 4 interpolated between 3 and 5
    np.testing.assert_allclose(md.frame_times_s, 1e-4 * np.arange(8), atol=1e-12)
    assert 4 in md.bad_timestamps and md.dropped_frames == []
    assert md.frame_interval_s == pytest.approx(1e-4)


def test_frozen_stamps_fall_back_to_the_frame_interval(tmp_path):
    f = tmp_path / "frozen.tif"
    _stamped(f, [5] * 6, [0] * 6)  # 0 s duration before
    with pytest.warns(DetwaveWarning, match="do not advance"):
        md = open_recording(f, sidecar=False, frame_interval_s=2e-4).metadata
    np.testing.assert_allclose(md.frame_times_s, 2e-4 * np.arange(6))
    assert md.sources["frame_times_s"] == "argument" and md.dropped_frames == []


def test_a_counter_jump_the_clock_does_not_see_invents_no_dropped_frames(tmp_path):
    f = tmp_path / "jump.tif"
    counters = [1, 2, 3, 4, 5, 6, 7, 9_000_000]  # last counter corrupt, clock steady
    _stamped(f, counters, [100 * k for k in range(8)])
    with pytest.warns(DetwaveWarning, match="counter jumps by 8999993 at frame 7"):
        md = open_recording(f, sidecar=False).metadata
    assert md.dropped_frames == []
    np.testing.assert_allclose(md.frame_times_s, 1e-4 * np.arange(8), atol=1e-12)


def test_real_dropped_frames_are_still_found_without_a_warning(tmp_path):
    f = tmp_path / "drop.tif"
    counters = [1, 2, 3, 6, 7, 8]  # 4 and 5 dropped: the clock agrees (3 steps of 100 µs)
    _stamped(f, counters, [100 * (c - 1) for c in counters])
    with warnings.catch_warnings():
        warnings.simplefilter("error", DetwaveWarning)
        md = open_recording(f, sidecar=False).metadata
    assert md.dropped_frames == [(2, 2)]


def test_pcoraw_over_4_gib_with_offsets_going_back_is_refused(tmp_path, monkeypatch):
    """CamWare may store the offsets of a > 4 GiB .pcoraw modulo 2**32 (noted in Bio-Formats'
    PCO-RAW reader): offsets that go back in such a file are refused, not read as they are.
    The file is small; its size is reported as 4 GiB + 1 so that the check applies."""
    import os

    frames = _frames(4)
    f = tmp_path / "big.pcoraw"
    _frame_by_frame(f, frames)
    with tifffile.TiffFile(f) as t:
        first_data = t.pages[0].dataoffsets[0]
        where = t.pages[2].tags[273].valueoffset  # frame 2's StripOffsets (one strip: stored inline)
        bo = t.byteorder
    raw = bytearray(f.read_bytes())
    struct.pack_into(bo + "I", raw, where, first_data)  # frame 2 now points at frame 0's pixels
    f.write_bytes(bytes(raw))
    np.testing.assert_array_equal(open_recording(f)[2], frames[0])  # a legal TIFF as it stands
    real = os.path.getsize
    monkeypatch.setattr(os.path, "getsize", lambda p: (1 << 32) + 1 if str(p) == str(f) else real(p))
    with pytest.raises(RecordingError, match="over 4 GiB and frame 2's pixels lie before frame 1's") as e:
        open_recording(f)
    assert "\n" not in str(e.value) and "multi-page TIFF" in str(e.value)
