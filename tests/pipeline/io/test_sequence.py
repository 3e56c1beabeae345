"""Numbered TIFF sequences (CamWare style ``name_000001.tif``), written frame by frame with tifffile."""
from __future__ import annotations

import pickle

import numpy as np
import pytest
import tifffile

from pipeline.errors import RecordingError
from pipeline.io import open_recording

H, W = 20, 30


def _write_seq(folder, numbers, *, prefix="name_", width=6, dtype=np.uint16, seed=1, **kw):
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    frames = rng.integers(0, 4096, size=(len(numbers), H, W)).astype(dtype)
    for k, n in zip(numbers, frames):
        tifffile.imwrite(folder / f"{prefix}{k:0{width}d}.tif", n, **kw)
    return frames


@pytest.mark.parametrize("kw", [dict(), dict(compression="zlib", rowsperstrip=4), dict(bigtiff=True)])
def test_folder_first_file_and_glob_agree(tmp_path, kw):
    d = tmp_path / "seq"
    frames = _write_seq(d, range(1, 9), **kw)
    for target in (d, d / "name_000001.tif", str(d / "name_*.tif")):
        rec = open_recording(target)
        assert rec.format == "tiff-sequence" and rec.shape == (8, H, W)
        np.testing.assert_array_equal(rec.read_all(), frames)
        np.testing.assert_array_equal(rec.rows(5, 9, frames=[7, 0]), frames[[7, 0], 5:9])
        np.testing.assert_array_equal(rec[-3:], frames[-3:])
        assert rec.numbering_gaps == []


def test_first_file_in_the_middle_starts_there(tmp_path):
    d = tmp_path / "seq"
    frames = _write_seq(d, range(1, 9))
    rec = open_recording(d / "name_000004.tif")
    assert len(rec) == 5
    np.testing.assert_array_equal(rec[0], frames[3])


def test_natural_sort_without_zero_padding(tmp_path):
    """name_2 comes before name_10 (a plain string sort would put 10 first)."""
    d = tmp_path / "seq"
    frames = _write_seq(d, range(1, 13), width=1)
    rec = open_recording(d)
    np.testing.assert_array_equal(rec.read_all(), frames)
    assert [f.name for f in rec.files][:3] == ["name_1.tif", "name_2.tif", "name_3.tif"]


def test_gaps_in_numbering_are_reported(tmp_path):
    d = tmp_path / "seq"
    numbers = [1, 2, 3, 6, 7, 9]
    frames = _write_seq(d, numbers)
    rec = open_recording(d, frame_interval_s=1e-3)
    assert rec.numbering_gaps == [(2, 2), (4, 1)]  # after frame 2: 4, 5 missing; after frame 4: 8
    md = rec.metadata
    assert md.dropped_frames == [(2, 2), (4, 1)] and md.sources["dropped_frames"] == "numbering"
    # without timestamps, time follows the file numbers: missing files leave a gap in time
    np.testing.assert_allclose(md.frame_times_s, 1e-3 * (np.array(numbers) - 1))
    np.testing.assert_array_equal(rec[3], frames[3])


def test_rows_in_sequence_read_only_the_band(tmp_path):
    d = tmp_path / "seq"
    frames = _write_seq(d, range(1, 6))
    rec = open_recording(d)
    b0 = rec.bytes_read
    np.testing.assert_array_equal(rec.rows(3, 5), frames[:, 3:5])
    assert rec.bytes_read - b0 == 5 * 2 * W * 2


def test_sequence_of_multipage_files(tmp_path):
    d = tmp_path / "split"
    d.mkdir()
    rng = np.random.default_rng(3)
    parts = [rng.integers(0, 4096, size=(n, H, W)).astype(np.uint16) for n in (4, 4, 2)]
    for k, p in enumerate(parts):
        tifffile.imwrite(d / f"rec_{k + 1:04d}.tif", p, photometric="minisblack")
    rec = open_recording(d)
    np.testing.assert_array_equal(rec.read_all(), np.concatenate(parts))


def test_pickle_sequence(tmp_path):
    d = tmp_path / "seq"
    frames = _write_seq(d, range(1, 5))
    rec = pickle.loads(pickle.dumps(open_recording(d)))
    np.testing.assert_array_equal(rec.rows(0, 3), frames[:, 0:3])


def test_hidden_and_other_files_are_ignored(tmp_path):
    d = tmp_path / "seq"
    frames = _write_seq(d, range(1, 4))
    (d / "._name_000001.tif").write_bytes(b"\x00\x05\x16\x07 AppleDouble")
    (d / "notes.txt").write_text("hello")
    (d / "recording.toml").write_text("pixel_size_um = 1.5\n")
    rec = open_recording(d)
    assert len(rec) == 3 and rec.metadata.pixel_size_m == pytest.approx(1.5e-6)
    np.testing.assert_array_equal(rec[0], frames[0])


def test_non_ascii_folder_with_spaces(tmp_path):
    d = tmp_path / "Messung 3 – Gleitgeschwindigkeit µm ü"
    frames = _write_seq(d, range(1, 4), prefix="Bild ")
    rec = open_recording(d)
    np.testing.assert_array_equal(rec.read_all(), frames)
    assert len(open_recording(d / "Bild 000002.tif")) == 2


# ----------------------------------------------------------------- bad input
def test_shape_mismatch_in_the_last_file(tmp_path):
    """Every header is checked: a different shape in the very last file is found on open."""
    d = tmp_path / "seq"
    _write_seq(d, range(1, 30))
    tifffile.imwrite(d / "name_000030.tif", np.zeros((H, W + 1), np.uint16))
    with pytest.raises(RecordingError, match="one shape") as e:
        open_recording(d)
    assert "name_000030.tif" in str(e.value) and "\n" not in str(e.value)


def test_dtype_mismatch(tmp_path):
    d = tmp_path / "seq"
    _write_seq(d, range(1, 5))
    tifffile.imwrite(d / "name_000005.tif", np.zeros((H, W), np.uint8))
    with pytest.raises(RecordingError, match="one dtype") as e:
        open_recording(d)
    assert "name_000005.tif" in str(e.value)


def test_float_frame_in_sequence(tmp_path):
    d = tmp_path / "seq"
    _write_seq(d, range(1, 4))
    tifffile.imwrite(d / "name_000004.tif", np.zeros((H, W), np.float32))
    with pytest.raises(RecordingError, match="single-channel integer frames"):
        open_recording(d)


def test_truncated_file_in_sequence(tmp_path):
    d = tmp_path / "seq"
    _write_seq(d, range(1, 5))
    f = d / "name_000003.tif"
    f.write_bytes(f.read_bytes()[:-200])
    with pytest.raises(RecordingError, match="truncated") as e:
        open_recording(d)
    assert "name_000003.tif" in str(e.value)


def test_not_a_tiff_with_tif_extension_in_sequence(tmp_path):
    d = tmp_path / "seq"
    _write_seq(d, range(1, 4))
    (d / "name_000004.tif").write_bytes(b"this is a text file, not an image\n" * 10)
    with pytest.raises(RecordingError, match="not a TIFF") as e:
        open_recording(d)
    assert "name_000004.tif" in str(e.value)


def test_two_recordings_in_one_folder(tmp_path):
    d = tmp_path / "mixed"
    _write_seq(d, range(1, 4), prefix="a_")
    _write_seq(d, range(1, 4), prefix="b_")
    with pytest.raises(RecordingError, match="several recordings"):
        open_recording(d)
    assert len(open_recording(d / "b_000001.tif")) == 3  # naming one file resolves it
    assert len(open_recording(str(d / "a_*.tif"))) == 3


def test_duplicate_numbers(tmp_path):
    d = tmp_path / "dup"
    _write_seq(d, [1, 2], width=1)
    _write_seq(d, [2], width=3)
    with pytest.raises(RecordingError, match="same number"):
        open_recording(d)


def test_missing_path(tmp_path):
    with pytest.raises(RecordingError, match="does not exist") as e:
        open_recording(tmp_path / "nope.tif")
    assert "nope.tif" in str(e.value)


def test_empty_folder(tmp_path):
    with pytest.raises(RecordingError, match="empty folder"):
        open_recording(tmp_path)


def test_folder_without_images(tmp_path):
    (tmp_path / "a.txt").write_text("x")
    with pytest.raises(RecordingError, match="no .tif"):
        open_recording(tmp_path)


def test_glob_matching_nothing(tmp_path):
    with pytest.raises(RecordingError, match="matches"):
        open_recording(str(tmp_path / "none_*.tif"))


def test_file_neither_tiff_nor_b16(tmp_path):
    f = tmp_path / "movie.avi"
    f.write_bytes(b"RIFF\x00\x00\x00\x00AVI LIST")
    with pytest.raises(RecordingError, match="neither a TIFF nor a PCO .b16") as e:
        open_recording(f)
    assert "movie.avi" in str(e.value)


def test_empty_file(tmp_path):
    f = tmp_path / "empty.tif"
    f.write_bytes(b"")
    with pytest.raises(RecordingError, match="empty file"):
        open_recording(f)


def test_threads_reading_a_long_sequence_get_the_right_frames(tmp_path):
    """More files than cached descriptors, read from several threads: each band is its own frame's."""
    import threading

    d = tmp_path / "many"
    d.mkdir()
    for k in range(70):
        tifffile.imwrite(d / f"f_{k:03d}.tif", np.full((6, 8), k, np.uint16))
    rec = open_recording(d)
    wrong = []

    def work(seed):
        rng = np.random.default_rng(seed)
        for _ in range(100):
            sel = rng.integers(0, 70, 4)
            band = rec.rows(1, 3, frames=sel)
            if not np.array_equal(band[:, 0, 0], sel):
                wrong.append(sel)

    threads = [threading.Thread(target=work, args=(s,)) for s in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert wrong == []


# ----------------------------------------------------------------- the quick header check
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from pipeline.io.tiffstack import quick_scan_tiff, scan_tiff  # noqa: E402


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(h=st.integers(2, 40), w=st.integers(2, 40), dtype=st.sampled_from(["u1", "u2", "i2", "u4", "f4"]),
       kw=st.sampled_from([{}, {"bigtiff": True}, {"byteorder": ">"}, {"rowsperstrip": 3},
                           {"compression": "zlib"}, {"tile": (16, 16)}, {"metadata": None},
                           {"photometric": "miniswhite"}, {"description": "frame 7"}]),
       pages=st.integers(1, 2))
def test_quick_scan_agrees_with_tifffile(tmp_path, h, w, dtype, kw, pages):
    """Wherever the quick header check answers, it equals the full tifffile-based scan."""
    f = tmp_path / "q.tif"
    data = np.ones((pages, h, w) if pages > 1 else (h, w), dtype)
    extra = {} if "photometric" in kw else {"photometric": "minisblack"}
    if "tile" in kw and (h < 16 or w < 16):
        kw = {}
    tifffile.imwrite(f, data, **kw, **extra)
    quick = quick_scan_tiff(f)
    if quick is None:
        return
    full = scan_tiff(f)
    assert pages == 1 and kw.get("compression") is None and "tile" not in kw
    assert (quick.shape, quick.dtype) == (full.shape, full.dtype)
    np.testing.assert_array_equal(quick.offsets, full.offsets)


def test_quick_scan_is_used_and_agrees_on_a_sequence(tmp_path):
    d = tmp_path / "seq"
    frames = _write_seq(d, range(1, 40))
    for f in sorted(d.iterdir())[1:]:
        assert quick_scan_tiff(f) is not None
    np.testing.assert_array_equal(open_recording(d).read_all(), frames)


def test_a_multipage_stack_with_numbered_siblings_is_one_recording(tmp_path):
    """``run_2000.tif`` (a stack) beside ``run_4000.tif`` opens alone: a numbered name
    only starts a sequence when the file holds a single frame (found by a benchmark
    that kept two stacks in one folder)."""
    small = np.arange(3 * 8 * 16, dtype=np.uint16).reshape(3, 8, 16)
    big = np.arange(5 * 8 * 16, dtype=np.uint16).reshape(5, 8, 16)
    tifffile.imwrite(tmp_path / "run_2000.tif", small, photometric="minisblack")
    tifffile.imwrite(tmp_path / "run_4000.tif", big, photometric="minisblack")
    rec = open_recording(tmp_path / "run_2000.tif", sidecar=False)
    assert rec.format == "tiff-stack" and rec.shape == (3, 8, 16)
    np.testing.assert_array_equal(rec.read_all(), small)
