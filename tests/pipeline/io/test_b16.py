"""PCO ``.b16`` files, written byte by byte here with ``struct`` (independent of any detwave writer)."""
from __future__ import annotations

import pickle
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.errors import RecordingError
from pipeline.io import open_recording

H, W = 12, 40


def write_b16(path, frame, *, header_len=1024, magic=b"PCO-", size_field=None, width=None, height=None,
              cut=0):
    """Header: magic, int32 file size, int32 header length, int32 width, int32 height; then <u2 rows."""
    frame = np.asarray(frame, dtype="<u2")
    h, w = frame.shape
    pixels = frame.tobytes()
    size = header_len + len(pixels)
    head = magic + struct.pack("<iiii", size if size_field is None else size_field, header_len,
                               w if width is None else width, h if height is None else height)
    head += b"\x00" * (header_len - len(head))
    blob = head + pixels
    path.write_bytes(blob[: len(blob) - cut] if cut else blob)


def _frames(n, seed=2):
    return np.random.default_rng(seed).integers(0, 4096, size=(n, H, W)).astype(np.uint16)


def _write_seq(d, n, start=1, **kw):
    d.mkdir(parents=True, exist_ok=True)
    frames = _frames(n)
    for k, fr in enumerate(frames):
        write_b16(d / f"img_{start + k:05d}.b16", fr, **kw)
    return frames


def test_b16_folder_first_file_single_file(tmp_path):
    d = tmp_path / "b16 run ü"
    frames = _write_seq(d, 6, header_len=512)
    for target in (d, d / "img_00001.b16"):
        rec = open_recording(target)
        assert rec.format == "b16" and rec.shape == (6, H, W) and rec.dtype == np.uint16
        np.testing.assert_array_equal(rec.read_all(), frames)
        np.testing.assert_array_equal(rec[-1], frames[-1])
        np.testing.assert_array_equal(rec[1:5:2], frames[1:5:2])
    single = tmp_path / "one.b16"
    write_b16(single, frames[2], header_len=20)  # the smallest possible header
    rec = open_recording(single)
    assert len(rec) == 1
    np.testing.assert_array_equal(rec[0], frames[2])


def test_b16_rows_reads_only_the_band(tmp_path):
    d = tmp_path / "b"
    frames = _write_seq(d, 5)
    rec = open_recording(d)
    b0, p0 = rec.bytes_read, rec.pages_touched
    np.testing.assert_array_equal(rec.rows(4, 7), frames[:, 4:7])
    assert rec.bytes_read - b0 == 5 * 3 * W * 2
    assert rec.pages_touched - p0 == 5


def test_b16_pickle_and_gaps(tmp_path):
    d = tmp_path / "b"
    d.mkdir()
    frames = _frames(4)
    for num, fr in zip([10, 11, 13, 14], frames):
        write_b16(d / f"cam_{num}.b16", fr)
    rec = pickle.loads(pickle.dumps(open_recording(d)))
    np.testing.assert_array_equal(rec.read_all(), frames)
    assert rec.numbering_gaps == [(1, 1)]


def _one(tmp_path, **kw):
    d = tmp_path / "bad"
    d.mkdir()
    frames = _write_seq(d, 3)
    write_b16(d / "img_00004.b16", frames[0], **kw)
    return d


@pytest.mark.parametrize("kw, match", [
    (dict(magic=b"PCX-"), "not a PCO .b16"),
    (dict(size_field=999_999), "truncated: its header says 999999 bytes"),
    (dict(size_field=100), "inconsistent: its header says 100 bytes"),
    (dict(cut=100), "truncated"),
    (dict(width=0), "width 0"),
    (dict(height=-3), "height -3"),
    (dict(height=1 << 20), "height 1048576"),
    (dict(width=W + 5), "truncated"),  # pixels do not fit in the file
])
def test_inconsistent_b16_header(tmp_path, kw, match):
    d = _one(tmp_path, **kw)
    with pytest.raises(RecordingError, match=match) as e:
        open_recording(d)
    assert "img_00004.b16" in str(e.value) and "\n" not in str(e.value)


def test_header_length_beyond_file(tmp_path):
    f = tmp_path / "x.b16"
    blob = b"PCO-" + struct.pack("<iiii", 60, 5000, 4, 4) + b"\x00" * 40
    f.write_bytes(blob)
    with pytest.raises(RecordingError, match="header length 5000"):
        open_recording(f)


def test_header_length_too_small(tmp_path):
    f = tmp_path / "x.b16"
    blob = b"PCO-" + struct.pack("<iiii", 52, 8, 4, 4) + b"\x00" * 32
    f.write_bytes(blob)
    with pytest.raises(RecordingError, match="header length 8"):
        open_recording(f)


def test_b16_shorter_than_header(tmp_path):
    f = tmp_path / "x.b16"
    f.write_bytes(b"PCO-\x10\x00")
    with pytest.raises(RecordingError, match="truncated"):
        open_recording(f)


def test_b16_shape_mismatch(tmp_path):
    d = tmp_path / "b"
    _write_seq(d, 3)
    write_b16(d / "img_00004.b16", np.zeros((H + 1, W), np.uint16))
    with pytest.raises(RecordingError, match="one shape"):
        open_recording(d)


def test_b16_mixed_with_tiff_is_refused(tmp_path):
    import tifffile

    d = tmp_path / "b"
    _write_seq(d, 2)
    tifffile.imwrite(d / "img_00003.tif", np.zeros((H, W), np.uint16))
    with pytest.raises(RecordingError, match="both TIFF and .b16"):
        open_recording(d)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(size=st.integers(-5, 3000), hlen=st.integers(-5, 3000), w=st.integers(-2, 70), h=st.integers(-2, 70),
       payload=st.integers(0, 2500))
def test_fuzzed_b16_headers_open_or_raise_recording_error(tmp_path, size, hlen, w, h, payload):
    """Any header either opens (and then reads) or raises RecordingError: never another exception."""
    f = tmp_path / "fuzz.b16"
    f.write_bytes(b"PCO-" + struct.pack("<iiii", size, hlen, w, h) + bytes(range(256)) * (payload // 256)
                  + bytes(payload % 256))
    try:
        rec = open_recording(f)
    except RecordingError:
        return
    assert rec.shape == (1, h, w)
    assert rec[0].shape == (h, w)
