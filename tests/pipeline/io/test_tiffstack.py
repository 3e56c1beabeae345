"""Multi-page TIFF / BigTIFF / ImageJ stacks, checked against frames written by tifffile.

The truth is always the array handed to ``tifffile.imwrite`` (an independent
writer); detwave's reader must give it back, and read only what is needed.
"""
from __future__ import annotations

import hashlib
import os
import pickle

import numpy as np
import pytest
import tifffile

from pipeline.errors import ParameterError, RecordingError
from pipeline.io import open_recording

N, H, W = 7, 48, 36


def _frames(dtype=np.uint16, seed=0):
    rng = np.random.default_rng(seed)
    hi = np.iinfo(dtype).max if np.dtype(dtype).itemsize == 1 else 4095
    return rng.integers(0, hi + 1, size=(N, H, W)).astype(dtype)


VARIANTS = {
    "multipage": dict(),
    "bigtiff": dict(bigtiff=True),
    "imagej": dict(imagej=True, metadata={"axes": "TYX"}),
    "zlib": dict(compression="zlib", rowsperstrip=8),
    "zlib-predictor": dict(compression="zlib", predictor=True, rowsperstrip=5),
    "bigendian": dict(byteorder=">"),
    "pages-no-metadata": dict(metadata=None),
    "tiled": dict(tile=(16, 16)),
    "contiguous-pages": dict(metadata=None, contiguous=False),
}


@pytest.fixture(params=sorted(VARIANTS))
def stack(request, tmp_path):
    data = _frames()
    f = tmp_path / f"stack_{request.param}.tif"
    tifffile.imwrite(f, data, **VARIANTS[request.param])
    return f, data


def test_stack_reads_what_tifffile_wrote(stack):
    f, data = stack
    with open_recording(f) as rec:
        assert len(rec) == N and rec.shape == (N, H, W) and rec.dtype == np.uint16
        assert rec.format == "tiff-stack"
        np.testing.assert_array_equal(rec[0], data[0])
        np.testing.assert_array_equal(rec[-1], data[-1])
        np.testing.assert_array_equal(rec[2:5], data[2:5])
        np.testing.assert_array_equal(rec[::-2], data[::-2])
        np.testing.assert_array_equal(rec[[4, 0, 4]], data[[4, 0, 4]])
        np.testing.assert_array_equal(rec.rows(3, 17), data[:, 3:17])
        np.testing.assert_array_equal(rec.rows(40, 48, frames=[1, -1]), data[[1, -1], 40:48])
        np.testing.assert_array_equal(rec.rows(0, 1, frames=slice(1, None, 3)), data[1::3, 0:1])
        np.testing.assert_array_equal(rec.read_all(), tifffile.imread(f))
        chunks = list(rec.iter_chunks(3))
        assert [c[0] for c in chunks] == [0, 3, 6]
        np.testing.assert_array_equal(np.concatenate([c[1] for c in chunks]), data)


def test_other_integer_dtypes(tmp_path):
    for dt in (np.uint8, np.int16, np.uint32):
        data = _frames(dt)
        f = tmp_path / f"s_{np.dtype(dt).name}.tif"
        tifffile.imwrite(f, data)
        rec = open_recording(f)
        assert rec.dtype == dt
        np.testing.assert_array_equal(rec.read_all(), data)


def test_index_errors(tmp_path):
    f = tmp_path / "s.tif"
    tifffile.imwrite(f, _frames())
    rec = open_recording(f)
    with pytest.raises(IndexError):
        rec[N]
    with pytest.raises(IndexError):
        rec[-N - 1]
    with pytest.raises(IndexError):
        rec[[0, N]]
    for r0, r1 in ((5, 5), (-1, 3), (0, H + 1), (10, 2)):
        with pytest.raises(ParameterError):
            rec.rows(r0, r1)
    with pytest.raises(ParameterError):
        list(rec.iter_chunks(0))


def test_rows_reads_only_the_band_uncompressed(tmp_path):
    """bytes_read after rows() equals the band size (n x rows x w x 2), not n frames."""
    data = _frames()
    f = tmp_path / "raw.tif"
    tifffile.imwrite(f, data, bigtiff=True)
    rec = open_recording(f)
    b0, p0 = rec.bytes_read, rec.pages_touched
    band = rec.rows(10, 14)
    np.testing.assert_array_equal(band, data[:, 10:14])
    assert rec.bytes_read - b0 == N * 4 * W * 2
    assert rec.bytes_read - b0 < N * H * W * 2 / 10
    assert rec.pages_touched - p0 == N
    b1 = rec.bytes_read
    rec.rows(0, 2, frames=[3])
    assert rec.bytes_read - b1 == 2 * W * 2


def test_rows_reads_only_covering_strips_compressed(tmp_path):
    """Rows 9..11 lie in strip 1 (rows 8..15): exactly one strip per frame is decoded."""
    data = _frames()
    f = tmp_path / "z.tif"
    tifffile.imwrite(f, data, compression="zlib", rowsperstrip=8)
    rec = open_recording(f)
    b0 = rec.bytes_read
    np.testing.assert_array_equal(rec.rows(9, 12), data[:, 9:12])
    assert rec.bytes_read - b0 == N * 8 * W * 2  # one strip of 8 rows per frame
    b1 = rec.bytes_read
    np.testing.assert_array_equal(rec.rows(7, 9), data[:, 7:9])  # straddles strips 0 and 1
    assert rec.bytes_read - b1 == N * 16 * W * 2


def test_rows_does_not_touch_other_strips(tmp_path):
    """Independent proof: corrupt every strip except the band's; rows() still works, rec[i] fails."""
    data = _frames()
    f = tmp_path / "z.tif"
    tifffile.imwrite(f, data, compression="zlib", rowsperstrip=8)
    with tifffile.TiffFile(f) as t:
        segs = [(p.dataoffsets, p.databytecounts) for p in t.pages]
    raw = bytearray(f.read_bytes())
    for offs, counts in segs:
        for k, (o, c) in enumerate(zip(offs, counts)):
            if k not in (0, 2):  # keep strip 2 (rows 16..23) and strip 0 (timestamp row) intact
                raw[o : o + c] = b"\xff" * c
    f.write_bytes(bytes(raw))
    rec = open_recording(f)
    np.testing.assert_array_equal(rec.rows(17, 23), data[:, 17:23])
    with pytest.raises(RecordingError, match="truncated or corrupt"):
        rec[0]


def test_pickle_reopens_by_path(tmp_path):
    data = _frames()
    f = tmp_path / "p.tif"
    tifffile.imwrite(f, data, compression="zlib", rowsperstrip=16)
    rec = open_recording(f, pixel_size_m=3e-6)
    _ = rec[1]  # open handles before pickling
    clone = pickle.loads(pickle.dumps(rec))
    np.testing.assert_array_equal(clone[3], data[3])
    np.testing.assert_array_equal(clone.rows(20, 30), data[:, 20:30])
    assert clone.metadata.pixel_size_m == 3e-6
    f2 = tmp_path / "raw.tif"
    tifffile.imwrite(f2, data)
    rec2 = open_recording(f2)
    _ = rec2.rows(0, 3)
    clone2 = pickle.loads(pickle.dumps(rec2))
    np.testing.assert_array_equal(clone2.rows(1, 3), data[:, 1:3])


def test_close_and_reopen(tmp_path):
    data = _frames()
    f = tmp_path / "c.tif"
    tifffile.imwrite(f, data)
    with open_recording(f) as rec:
        _ = rec[0]
    np.testing.assert_array_equal(rec[2], data[2])  # reading after close reopens lazily


def test_folder_with_one_stack(tmp_path):
    data = _frames()
    tifffile.imwrite(tmp_path / "only.tiff", data)
    rec = open_recording(tmp_path)
    assert rec.format == "tiff-stack" and len(rec) == N
    np.testing.assert_array_equal(rec[5], data[5])


def test_non_ascii_path_with_spaces(tmp_path):
    d = tmp_path / "Aufnahme mit Lücken ü 日本"
    d.mkdir()
    data = _frames()
    f = d / "Stapel Nr 1.tif"
    tifffile.imwrite(f, data, compression="zlib")
    rec = open_recording(f)
    np.testing.assert_array_equal(rec.read_all(), data)
    np.testing.assert_array_equal(open_recording(d).rows(1, 2), data[:, 1:2])


def test_nothing_written_next_to_data(tmp_path):
    data = _frames()
    f = tmp_path / "ro.tif"
    tifffile.imwrite(f, data)
    (tmp_path / "recording.toml").write_text("pixel_size_um = 2.0\n")
    before = {p.name: (p.stat().st_size, p.stat().st_mtime_ns) for p in tmp_path.iterdir()}
    os.chmod(f, 0o444)  # read-only data must open
    rec = open_recording(f)
    _ = rec.read_all(), rec.metadata, rec.identity(), rec.rows(0, 5)
    rec.close()
    after = {p.name: (p.stat().st_size, p.stat().st_mtime_ns) for p in tmp_path.iterdir()}
    assert before == after


def test_identity(tmp_path):
    data = np.zeros((40, 128, 128), np.uint16)  # > 1 MiB file
    data[:, 5, 5] = np.arange(40)
    f = tmp_path / "id.tif"
    tifffile.imwrite(f, data)
    ident = open_recording(f).identity()
    raw = f.read_bytes()
    assert ident["sha256"] == hashlib.sha256(raw[: 1 << 20]).hexdigest()
    assert ident["sha256_bytes"] == 1 << 20
    assert ident["size_bytes"] == len(raw)
    assert ident["n_frames"] == 40 and ident["shape"] == [40, 128, 128] and ident["dtype"] == "uint16"
    assert ident["format"] == "tiff-stack" and ident["path"] == str(f)
    assert ident["mtime"] == pytest.approx(f.stat().st_mtime)


# ----------------------------------------------------------------- TIFF tags
def test_imagej_tags_give_pixel_size_and_interval(tmp_path):
    f = tmp_path / "ij.tif"
    tifffile.imwrite(f, _frames(), imagej=True, resolution=(1 / 2.5, 1 / 2.5),
                     metadata={"axes": "TYX", "unit": "um", "finterval": 0.002})
    md = open_recording(f).metadata
    assert md.pixel_size_m == pytest.approx(2.5e-6)
    assert md.frame_interval_s == pytest.approx(0.002)
    assert md.sources["pixel_size_m"] == "tiff-tag" and md.sources["frame_interval_s"] == "tiff-tag"
    np.testing.assert_allclose(md.frame_times_s, 0.002 * np.arange(N))


def test_resolution_in_cm(tmp_path):
    f = tmp_path / "cm.tif"
    tifffile.imwrite(f, _frames(), resolution=(1000.0, 1000.0), resolutionunit="CENTIMETER")
    md = open_recording(f).metadata
    assert md.pixel_size_m == pytest.approx(1e-5)  # 1000 px per cm -> 10 µm


@pytest.mark.parametrize("kwargs", [
    dict(resolution=(4.0, 4.0), resolutionunit="NONE"),  # no unit: refused
    dict(resolution=(72.0, 72.0), resolutionunit="INCH"),  # software default: refused
    dict(),  # no resolution at all
])
def test_resolution_without_a_real_unit_is_refused(tmp_path, kwargs):
    f = tmp_path / "nounit.tif"
    tifffile.imwrite(f, _frames(), **kwargs)
    md = open_recording(f).metadata
    assert md.pixel_size_m is None and md.sources["pixel_size_m"] is None


# ----------------------------------------------------------------- bad TIFFs
def test_rgb_refused(tmp_path):
    f = tmp_path / "rgb.tif"
    tifffile.imwrite(f, np.zeros((3, 16, 16, 3), np.uint8), photometric="rgb")
    with pytest.raises(RecordingError, match="single-channel integer frames") as e:
        open_recording(f)
    assert str(f) in str(e.value) and "\n" not in str(e.value)


def test_float_refused(tmp_path):
    f = tmp_path / "float.tif"
    tifffile.imwrite(f, np.zeros((3, 16, 16), np.float32), photometric="minisblack")
    with pytest.raises(RecordingError, match="single-channel integer frames"):
        open_recording(f)


def test_hyperstack_with_channels_refused(tmp_path):
    f = tmp_path / "hyper.tif"
    tifffile.imwrite(f, np.zeros((2, 3, 16, 16), np.uint16), imagej=True, metadata={"axes": "TCYX"})
    with pytest.raises(RecordingError, match="hyperstack"):
        open_recording(f)


@pytest.mark.parametrize("variant", ["multipage", "bigtiff", "zlib", "imagej", "pages-no-metadata"])
@pytest.mark.parametrize("fraction", [0.3, 0.9, 0.995])
def test_truncated_tiff_detected_on_open(tmp_path, variant, fraction):
    f = tmp_path / "full.tif"
    tifffile.imwrite(f, _frames(), **VARIANTS[variant])
    raw = f.read_bytes()
    cut = tmp_path / "cut.tif"
    cut.write_bytes(raw[: int(len(raw) * fraction)])
    with pytest.raises(RecordingError, match="truncated|corrupt") as e:
        open_recording(cut)
    assert str(cut) in str(e.value)


def test_truncated_header_only(tmp_path):
    f = tmp_path / "h.tif"
    f.write_bytes(b"II*\x00\x08\x00\x00\x00\x10")
    with pytest.raises(RecordingError):
        open_recording(f)


def test_file_shrinking_after_open_is_a_recording_error(tmp_path):
    data = _frames()
    f = tmp_path / "shrink.tif"
    tifffile.imwrite(f, data)
    rec = open_recording(f)
    _ = rec[N - 1]  # the file handle is open while the file is cut behind the reader's back
    raw = f.read_bytes()
    f.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(RecordingError, match="truncated"):
        rec[N - 1]
    with pytest.raises(RecordingError, match="truncated"):
        rec.rows(0, 4)


# ----------------------------------------------------------------- mutated files
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@pytest.fixture(scope="module")
def small_tiffs(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzzsrc")
    data = np.random.default_rng(9).integers(0, 4096, size=(5, 12, 10)).astype(np.uint16)
    out = {}
    for name, kw in (("raw", {}), ("zlib", dict(compression="zlib", rowsperstrip=4)), ("big", dict(bigtiff=True))):
        f = d / f"{name}.tif"
        tifffile.imwrite(f, data, **kw)
        out[name] = f.read_bytes()
    return out


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(which=st.sampled_from(["raw", "zlib", "big"]),
       edits=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 255)), min_size=1, max_size=6),
       cut=st.one_of(st.none(), st.floats(0, 1)))
def test_mutated_tiffs_raise_only_recording_error(tmp_path, small_tiffs, which, edits, cut):
    """Random byte edits / truncation of a valid TIFF: it opens and reads, or raises RecordingError."""
    raw = bytearray(small_tiffs[which])
    for pos, val in edits:
        raw[int(pos * len(raw))] = val
    if cut is not None:
        raw = raw[: int(cut * len(raw))]
    f = tmp_path / "mut.tif"
    f.write_bytes(bytes(raw))
    try:
        rec = open_recording(f, sidecar=False)
        rec.read_all()
        rec.rows(0, 1)
        _ = rec.metadata
    except RecordingError as e:
        assert "\n" not in str(e)


def test_iter_chunks_selection_progress_and_index_kinds(tmp_path, capsys):
    data = _frames()
    f = tmp_path / "s.tif"
    tifffile.imwrite(f, data)
    rec = open_recording(f)
    chunks = list(rec.iter_chunks(2, frames=slice(1, None, 2), progress=True))
    assert [c[0] for c in chunks] == [0, 2]
    np.testing.assert_array_equal(np.concatenate([c[1] for c in chunks]), data[1::2])
    assert "frame" in capsys.readouterr().err  # tqdm on stderr
    np.testing.assert_array_equal(rec[np.int64(3)], data[3])
    keep = np.zeros(N, bool)
    keep[[0, 5]] = True
    np.testing.assert_array_equal(rec[keep], data[[0, 5]])
    np.testing.assert_array_equal(rec[np.array([], int)], data[:0])
    with pytest.raises(IndexError):
        rec[0, 3]
    np.testing.assert_array_equal(np.stack(list(rec)), data)


def test_opencv_lzw_stack_reads_or_says_what_is_missing(tmp_path):
    """OpenCV writes LZW by default; tifffile decodes it only with imagecodecs.

    Either the frames come back exactly (imagecodecs installed) or opening
    says, in one line, what to install: never a decode traceback at read time.
    """
    import cv2  # opencv-python-headless is a declared dependency of detwave
    data = _frames()
    f = tmp_path / "opencv.tif"
    assert cv2.imwritemulti(str(f), list(data))
    with tifffile.TiffFile(f) as t:
        assert t.pages[0].compression == 5  # LZW, as OpenCV writes it
    try:
        import imagecodecs  # noqa: F401
    except ImportError:
        with pytest.raises(RecordingError, match="LZW.*imagecodecs") as e:
            open_recording(f)
        assert "\n" not in str(e.value)
    else:
        np.testing.assert_array_equal(open_recording(f).read_all(), data)


def test_ome_tiff_physical_size_and_time_increment(tmp_path):
    f = tmp_path / "rec.ome.tif"
    data = _frames()
    tifffile.imwrite(f, data, ome=True, photometric="minisblack",
                     metadata={"axes": "TYX", "PhysicalSizeX": 2.5, "PhysicalSizeXUnit": "µm",
                               "PhysicalSizeY": 2.5, "PhysicalSizeYUnit": "µm",
                               "TimeIncrement": 0.1, "TimeIncrementUnit": "ms"})
    rec = open_recording(f)
    np.testing.assert_array_equal(rec.read_all(), data)
    md = rec.metadata
    assert md.pixel_size_m == pytest.approx(2.5e-6) and md.sources["pixel_size_m"] == "tiff-tag"
    assert md.frame_interval_s == pytest.approx(1e-4) and md.sources["frame_interval_s"] == "tiff-tag"


def test_reads_without_positioned_io(tmp_path, monkeypatch):
    """The seek + read fallback (platforms without os.preadv / posix_fadvise) gives the same frames."""
    import pipeline.io.recording as recording

    data = _frames()
    f = tmp_path / "s.tif"
    tifffile.imwrite(f, data, byteorder=">")
    monkeypatch.setattr(recording, "_HAS_PREADV", False)
    monkeypatch.setattr(recording, "_HAS_FADVISE", False)
    rec = open_recording(f)
    np.testing.assert_array_equal(rec.read_all(), data)
    np.testing.assert_array_equal(rec.rows(3, 9, frames=[6, 1]), data[[6, 1], 3:9])
    f.write_bytes(f.read_bytes()[: len(f.read_bytes()) // 2])
    with pytest.raises(RecordingError, match="truncated"):
        rec[N - 1]


def test_compressed_reads_use_the_strip_table_and_match(tmp_path):
    """Strip positions cached on open (no IFD parsing per read) give the frames tifffile gives."""
    data = _frames()
    f = tmp_path / "z.tif"
    tifffile.imwrite(f, data, compression="zlib", rowsperstrip=8)
    rec = open_recording(f)
    assert len(rec._strips) == N  # every page laid out like the first one
    with tifffile.TiffFile(f) as t:
        for i in (0, 3, N - 1):
            np.testing.assert_array_equal(rec._strips[i][0], t.pages[i].dataoffsets)
    np.testing.assert_array_equal(rec.rows(5, 30), data[:, 5:30])
    np.testing.assert_array_equal(rec[N - 1], tifffile.imread(f, key=N - 1))


def test_threads_decoding_compressed_frames(tmp_path):
    """Strips are fetched under a lock and decoded outside it: concurrent reads stay correct."""
    import threading

    data = np.random.default_rng(4).integers(0, 4096, size=(40, 32, 24)).astype(np.uint16)
    f = tmp_path / "z.tif"
    tifffile.imwrite(f, data, compression="zlib", rowsperstrip=4)
    rec = open_recording(f)
    wrong = []

    def work(seed):
        rng = np.random.default_rng(seed)
        for _ in range(60):
            sel = rng.integers(0, 40, 3)
            r0 = int(rng.integers(0, 30))
            if not np.array_equal(rec.rows(r0, r0 + 2, frames=sel), data[sel, r0 : r0 + 2]):
                wrong.append(seed)

    threads = [threading.Thread(target=work, args=(s,)) for s in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert wrong == []
