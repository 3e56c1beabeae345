"""``Recording.to_dask``: lazy, pixel-exact, and reading only the chunks computed.

The truth is the array the test wrote to disk (every format the registry opens),
compared pixel for pixel with the dask array and with the frames read one by
one (``rec[i]``). Laziness is checked with the recording's own read counter
``pages_touched`` (one per frame a read method decodes).
"""
from __future__ import annotations

import numpy as np
import pytest
import tifffile

pytest.importorskip("dask.array", reason="to_dask needs dask (the [dask] or [test] extra)")

from pipeline.errors import ParameterError  # noqa: E402
from pipeline.io import open_recording  # noqa: E402
from pipeline.synth.writers import write_b16_sequence, write_pcoraw, write_tiff_sequence  # noqa: E402

N, H, W = 9, 12, 20


def _frames(seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 4096, size=(N, H, W), dtype=np.uint16)


def _write(fmt: str, tmp_path, frames: np.ndarray):
    """Write ``frames`` in one format; return what open_recording takes."""
    if fmt == "tiff-stack":
        tifffile.imwrite(tmp_path / "stack.tif", frames, contiguous=True)
        return tmp_path / "stack.tif"
    if fmt == "tiff-compressed":          # decoded strip by strip (another read path)
        tifffile.imwrite(tmp_path / "stack.tif", frames, compression="zlib", rowsperstrip=4)
        return tmp_path / "stack.tif"
    if fmt == "tiff-sequence":
        write_tiff_sequence(tmp_path, frames, "run")
        return tmp_path
    if fmt == "b16":
        write_b16_sequence(tmp_path, frames, "run")
        return tmp_path
    if fmt == "pcoraw":
        write_pcoraw(tmp_path / "run.pcoraw", frames, frame_interval_s=2e-4)
        return tmp_path / "run.pcoraw"
    raise AssertionError(fmt)


FORMATS = ["tiff-stack", "tiff-compressed", "tiff-sequence", "b16", "pcoraw"]


@pytest.mark.parametrize("fmt", FORMATS)
def test_to_dask_equals_the_written_frames_and_the_frames_read_one_by_one(fmt, tmp_path):
    truth = _frames()
    rec = open_recording(_write(fmt, tmp_path, truth))
    lazy = rec.to_dask(frames_per_chunk=4)
    assert lazy.shape == truth.shape and lazy.dtype == truth.dtype
    assert lazy.chunks[0] == (4, 4, 1)
    got = lazy.compute()
    one_by_one = np.stack([rec[i] for i in range(len(rec))])
    # integer pixels through two reads of the same bytes: exact equality is the contract
    np.testing.assert_array_equal(got, truth)
    np.testing.assert_array_equal(got, one_by_one)


@pytest.mark.parametrize("fmt", FORMATS)
def test_to_dask_reads_only_the_chunk_computed(fmt, tmp_path):
    truth = _frames(5)
    rec = open_recording(_write(fmt, tmp_path, truth))
    before = rec.pages_touched          # opening probes the first frames for PCO timestamps
    lazy = rec.to_dask(frames_per_chunk=3)
    assert rec.pages_touched == before, "building the dask array read frames"
    part = lazy[3:6].compute()          # exactly the second chunk
    assert rec.pages_touched - before == 3
    np.testing.assert_array_equal(part, truth[3:6])
    one = lazy[7].compute()             # inside the third chunk: at most its 3 frames
    assert 1 <= rec.pages_touched - before - 3 <= 3
    np.testing.assert_array_equal(one, truth[7])


def test_a_row_band_reads_at_most_its_chunk(tmp_path):
    truth = _frames(8)
    rec = open_recording(_write("tiff-stack", tmp_path, truth))
    lazy = rec.to_dask()                # one frame per chunk, as napari reads it
    before = rec.bytes_read
    band = lazy[2, 3:7, 5:15].compute()
    np.testing.assert_array_equal(band, truth[2, 3:7, 5:15])
    # never more than the one frame's bytes (dask may fuse the slice and read only the rows)
    assert 0 < rec.bytes_read - before <= H * W * 2


@pytest.mark.parametrize("key", [
    (slice(None), 4), (1, slice(2, 10, 3), slice(None, None, -1)), ([0, 8, 3], slice(None), 7),
    (-1, [-1, 0], slice(4, 2)),
])
def test_indexing_the_lazy_array_like_numpy(key, tmp_path):
    truth = _frames(11)
    rec = open_recording(_write("tiff-stack", tmp_path, truth))
    got = rec.to_dask(frames_per_chunk=2)[key].compute()
    np.testing.assert_array_equal(got, truth[key])


@pytest.mark.parametrize("bad", [0, -2, 1.5, "4"])
def test_bad_chunk_size_is_refused(bad, tmp_path):
    rec = open_recording(_write("tiff-stack", tmp_path, _frames()))
    with pytest.raises(ParameterError, match="frames_per_chunk"):
        rec.to_dask(frames_per_chunk=bad)
