"""Writers round-trip (pipeline.synth.writers): TIFF via tifffile, .b16 via a tiny independent header reader."""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
import tifffile

from pipeline.synth import SynthConfig, render, write
from pipeline.synth.writers import B16_HEADER_LENGTH, b16_bytes


def _writer_cfg(**kw):
    base = dict(width=80, height=40, n_frames=7, frame_interval_s=2e-4, v0_m_s=0.5e-3, seed=4, n_waves=1,
                wave_c_m_s=0.05, timestamps=True)
    base.update(kw)
    return SynthConfig(**base)


def _read_b16(path: Path) -> np.ndarray:
    """Independent .b16 reader: 'PCO-', int32 size, header length, width, height at 0/4/8/12/16."""
    raw = path.read_bytes()
    assert raw[:4] == b"PCO-"
    size, hlen, w, h = struct.unpack_from("<iiii", raw, 4)
    assert size == len(raw) == hlen + 2 * w * h
    return np.frombuffer(raw, dtype="<u2", count=w * h, offset=hlen).reshape(h, w)


@pytest.mark.parametrize("compress", [False, True])
def test_tiff_stack_round_trip(tmp_path, compress):
    cfg = _writer_cfg()
    frames, _ = render(cfg)
    truth = write(cfg, tmp_path / "rec", fmt="tiff", compress=compress)
    path = tmp_path / "rec" / "rec.tif"
    back = tifffile.imread(path)
    assert back.dtype == np.uint16 and np.array_equal(back, frames)
    with tifffile.TiffFile(path) as tf:
        assert len(tf.pages) == cfg.n_frames
        page = tf.pages[0]
        assert (page.compression == 8) == compress  # 8: zlib/deflate (Adobe)
        xres = page.tags["XResolution"].value
        assert abs(xres[1] / xres[0] * 1e-2 - cfg.pixel_size_m) < 1e-12  # cm per pixel -> m
    assert truth["files"] == ["rec.tif"] and truth["shape"] == [7, 40, 80]


def test_tiff_sequence_names_and_content(tmp_path):
    cfg = _writer_cfg()
    frames, _ = render(cfg)
    write(cfg, tmp_path / "seq", fmt="sequence", prefix="shot")
    names = sorted(p.name for p in (tmp_path / "seq").glob("*.tif"))
    assert names == [f"shot_{i:06d}.tif" for i in range(1, 8)]
    for i, n in enumerate(names):
        assert np.array_equal(tifffile.imread(tmp_path / "seq" / n), frames[i])


def test_b16_files_match_an_independent_reader(tmp_path):
    cfg = _writer_cfg(msb_aligned=True)
    frames, _ = render(cfg)
    write(cfg, tmp_path / "b", fmt="b16")
    files = sorted((tmp_path / "b").glob("*.b16"))
    assert [f.name for f in files] == [f"b_{i:06d}.b16" for i in range(1, 8)]
    for i, f in enumerate(files):
        assert np.array_equal(_read_b16(f), frames[i])
    raw = files[0].read_bytes()
    ext, colour, bwmin, bwmax, linlog = struct.unpack_from("<iiiii", raw, 20)
    assert (ext, colour, bwmin, bwmax, linlog) == (-1, 0, 0, 4095 << 4, 0)
    assert B16_HEADER_LENGTH == 1024


def test_b16_bytes_rejects_non_uint16():
    with pytest.raises(ValueError):
        b16_bytes(np.zeros((4, 4), dtype=np.float32))


def test_bigtiff_on_request(tmp_path):
    cfg = _writer_cfg(n_frames=3)
    frames, _ = render(cfg)
    write(cfg, tmp_path / "big", fmt="tiff", bigtiff=True)
    with tifffile.TiffFile(tmp_path / "big" / "big.tif") as tf:
        assert tf.is_bigtiff and np.array_equal(tf.asarray(), frames)
