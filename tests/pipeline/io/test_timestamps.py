"""PCO binary timestamps, written pixel by pixel here (BCD built from decimal strings).

The writer below does not share code with the decoder: it formats the counter
and the date as decimal digit strings and reads each pair of digits as a hex
byte ("26" -> 0x26), which is what binary-coded decimal means.
"""
from __future__ import annotations

import datetime as dt

import numpy as np
import pytest
import tifffile
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline.io import (
    decode_timestamp,
    dropped_from_counters,
    find_timestamp_shift,
    frame_interval_from_timestamps,
    open_recording,
)


def bcd_pixels(counter: int, t: dt.datetime, shift: int = 0) -> np.ndarray:
    digits = f"{counter:08d}{t.year:04d}{t.month:02d}{t.day:02d}{t.hour:02d}{t.minute:02d}{t.second:02d}" \
             f"{t.microsecond:06d}"
    assert len(digits) == 28
    return np.array([int(digits[k : k + 2], 16) << shift for k in range(0, 28, 2)], dtype=np.uint16)


def stamped_frames(counters, times, *, h=16, w=32, shift=0, seed=0, level=3000):
    rng = np.random.default_rng(seed)
    frames = (rng.integers(level - 200, level, size=(len(counters), h, w)) << shift).astype(np.uint16)
    for k, (c, t) in enumerate(zip(counters, times)):
        frames[k, 0, :14] = bcd_pixels(c, t, shift)
    return frames


T0 = dt.datetime(2026, 3, 15, 23, 59, 59, 999_000)  # crosses midnight a few frames in


def test_decode_known_example():
    px = [0x00, 0x01, 0x23, 0x45, 0x20, 0x26, 0x12, 0x31, 0x08, 0x07, 0x06, 0x00, 0x12, 0x05]
    ts = decode_timestamp(px)
    assert ts.counter == 12345
    assert ts.time == dt.datetime(2026, 12, 31, 8, 7, 6, 1205)


@settings(max_examples=100, deadline=None)
@given(counter=st.integers(0, 99_999_999),
       t=st.datetimes(min_value=dt.datetime(1990, 1, 1), max_value=dt.datetime(2199, 12, 31)),
       shift=st.sampled_from([0, 2, 4]))
def test_decode_round_trip(counter, t, shift):
    px = bcd_pixels(counter, t, shift)
    found = find_timestamp_shift(px, 16 - shift if shift else None)
    assert found == shift
    ts = decode_timestamp(px, shift)
    assert ts.counter == counter and ts.time == t


@pytest.mark.parametrize("k, value", [(6, 0x13), (7, 0x32), (8, 0x24), (9, 0x60), (3, 0x1A), (4, 0x00)])
def test_invalid_fields_do_not_decode(k, value):
    px = bcd_pixels(7, dt.datetime(2026, 1, 2, 3, 4, 5, 6))
    px[k] = value  # month 13, day 32, hour 24, minute 60, non-BCD nibble, year 0026
    assert decode_timestamp(px) is None


def test_february_30_is_not_a_date():
    px = bcd_pixels(7, dt.datetime(2026, 2, 28))
    px[7] = 0x30
    assert decode_timestamp(px) is None


def test_plain_images_have_no_timestamp():
    rng = np.random.default_rng(5)
    for _ in range(50):
        assert find_timestamp_shift(rng.integers(0, 4096, 14).astype(np.uint16)) is None
    assert find_timestamp_shift(np.zeros(14, np.uint16)) is None


def test_counter_gaps_and_interval():
    counters = np.array([5, 6, 7, 10, 11, 13])
    times = 1e-4 * (counters - 5)
    assert dropped_from_counters(counters) == [(2, 2), (4, 1)]
    assert frame_interval_from_timestamps(counters, times) == pytest.approx(1e-4)


def _recording_with_stamps(tmp_path, *, shift=0, dt_us=125, counters=None, name="ts.tif"):
    counters = list(range(100, 112)) if counters is None else counters
    times = [T0 + dt.timedelta(microseconds=dt_us * (c - counters[0])) for c in counters]
    frames = stamped_frames(counters, times, shift=shift)
    f = tmp_path / name
    tifffile.imwrite(f, frames)
    return f, frames, counters, times


def test_recording_frame_times_are_exact(tmp_path):
    f, frames, counters, times = _recording_with_stamps(tmp_path)
    rec = open_recording(f)
    md = rec.metadata
    assert md.has_timestamps and rec.has_timestamps and md.timestamp_shift == 0
    expected = np.array([(t - times[0]).total_seconds() for t in times])
    np.testing.assert_allclose(md.frame_times_s, expected, rtol=0, atol=1e-12)
    assert md.frame_interval_s == pytest.approx(125e-6, rel=1e-12)
    assert md.sources["frame_interval_s"] == "timestamp" and md.sources["frame_times_s"] == "timestamp"
    assert md.dropped_frames == []
    np.testing.assert_array_equal(md.frame_counters, counters)
    assert md.start_time == T0


def test_dropped_frames_from_counter_gaps(tmp_path):
    counters = [1, 2, 3, 4, 8, 9, 10, 12, 13]
    f, frames, counters, times = _recording_with_stamps(tmp_path, counters=counters)
    md = open_recording(f).metadata
    assert md.dropped_frames == [(3, 3), (6, 1)]
    assert md.sources["dropped_frames"] == "timestamp"
    # interval = median of dt / dcounter: still the true 125 µs despite the gaps
    assert md.frame_interval_s == pytest.approx(125e-6, rel=1e-12)
    np.testing.assert_allclose(md.frame_times_s, 125e-6 * (np.array(counters) - 1), atol=1e-12)


@pytest.mark.parametrize("bit_depth, shift", [(12, 4), (14, 2)])
def test_msb_aligned_timestamps(tmp_path, bit_depth, shift):
    f, frames, counters, times = _recording_with_stamps(tmp_path, shift=shift)
    rec = open_recording(f, bit_depth=bit_depth)
    md = rec.metadata
    assert md.has_timestamps and md.timestamp_shift == shift
    np.testing.assert_array_equal(md.frame_counters, counters)
    assert md.frame_interval_s == pytest.approx(125e-6)
    # without the bit depth the shift is found by trying the usual ones
    assert open_recording(f).metadata.timestamp_shift == shift


def test_valid_mask_hides_the_14_pixels(tmp_path):
    f, *_ = _recording_with_stamps(tmp_path)
    rec = open_recording(f)
    m = rec.valid_mask
    assert m.shape == rec.shape[1:] and m.dtype == bool
    assert not m[0, :14].any() and m[0, 14:].all() and m[1:].all()
    g = tmp_path / "plain.tif"
    tifffile.imwrite(g, np.full((3, 16, 32), 1000, np.uint16), photometric="minisblack")
    plain = open_recording(g)
    assert not plain.has_timestamps and plain.valid_mask.all()
    assert plain.metadata.frame_times_s is None and plain.metadata.sources["frame_interval_s"] is None


def test_bit_depth_inference_ignores_timestamp_pixels(tmp_path):
    """Data below 1024 (10 bits) with stamps up to 0x99 << 4 = 2448: the stamps must not make it 12 bits."""
    counters = list(range(1, 6))
    times = [T0 + dt.timedelta(microseconds=100 * k) for k in range(5)]  # T0 ends in .999 -> a 0x99 pixel
    frames = np.random.default_rng(1).integers(0, 1000, size=(5, 16, 32)).astype(np.uint16)
    for k, (c, t) in enumerate(zip(counters, times)):
        frames[k, 0, :14] = bcd_pixels(c, t, shift=4)
    assert frames[:, 0, :14].max() >= 2048  # unmasked, the maximum would need 12 bits
    f = tmp_path / "bd.tif"
    tifffile.imwrite(f, frames)
    md = open_recording(f).metadata
    assert md.has_timestamps and md.timestamp_shift == 4
    assert md.bit_depth == 10 and md.sources["bit_depth"] == "data"


def test_reading_timestamps_reads_only_first_rows(tmp_path):
    f, frames, *_ = _recording_with_stamps(tmp_path)
    rec = open_recording(f, bit_depth=12)  # no sampling of frames for the bit depth
    n, h, w = rec.shape
    b0 = rec.bytes_read
    _ = rec.metadata
    assert rec.bytes_read - b0 == n * w * 2 + w * 2  # one row per frame, plus frame 0's row for the start time
    np.testing.assert_array_equal(rec.timestamp_pixels(), frames[:, 0, :14])


def test_timestamps_in_b16_sequence(tmp_path):
    import struct

    counters = [7, 8, 9, 11]
    times = [T0 + dt.timedelta(microseconds=500 * (c - 7)) for c in counters]
    frames = stamped_frames(counters, times)
    d = tmp_path / "b16"
    d.mkdir()
    for k, fr in enumerate(frames):
        pix = fr.astype("<u2").tobytes()
        head = b"PCO-" + struct.pack("<iiii", 64 + len(pix), 64, fr.shape[1], fr.shape[0])
        (d / f"f_{k:03d}.b16").write_bytes(head + b"\x00" * (64 - len(head)) + pix)
    md = open_recording(d).metadata
    assert md.dropped_frames == [(2, 1)] and md.frame_interval_s == pytest.approx(5e-4)


def test_a_frame_with_a_broken_stamp(tmp_path):
    f, frames, counters, times = _recording_with_stamps(tmp_path)
    frames[5, 0, 6] = 0x13  # month 13
    tifffile.imwrite(f, frames)
    md = open_recording(f).metadata
    assert md.bad_timestamps == [5]
    # its time is interpolated from its neighbours (a NaN would poison every fit downstream)
    assert md.frame_times_s[5] == pytest.approx((md.frame_times_s[4] + md.frame_times_s[6]) / 2, abs=1e-12)
    assert md.dropped_frames == [] and md.frame_interval_s == pytest.approx(125e-6)


def test_a_broken_stamp_in_frame_0_does_not_hide_the_others(tmp_path):
    """Detection looks at the first few frames, so one damaged first stamp costs
    only that frame's time (was: the whole recording lost its timestamps)."""
    f, frames, counters, times = _recording_with_stamps(tmp_path)
    frames[0, 0, 6] = 0x13  # month 13 in frame 0 only
    tifffile.imwrite(f, frames)
    rec = open_recording(f)
    md = rec.metadata
    assert rec.has_timestamps and md.bad_timestamps == [0]
    assert md.frame_times_s[0] == pytest.approx(md.frame_times_s[1] - 125e-6, abs=1e-12)  # extrapolated
    assert md.frame_interval_s == pytest.approx(125e-6, rel=1e-12)
    assert md.sources["frame_interval_s"] == "timestamp"
    assert not rec.valid_mask[0, :14].any()
