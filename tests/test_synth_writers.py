"""Writers round-trip: TIFF via tifffile, .b16 via a tiny independent header reader, sidecars, CLI."""
from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
import tifffile

from pipeline.cli import main
from pipeline.errors import OutputError
from pipeline.synth import SynthConfig, render, write
from pipeline.synth.writers import B16_HEADER_LENGTH, b16_bytes

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    tomllib = pytest.importorskip("tomli")


def _cfg(**kw):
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
    cfg = _cfg()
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
    cfg = _cfg()
    frames, _ = render(cfg)
    write(cfg, tmp_path / "seq", fmt="sequence", prefix="shot")
    names = sorted(p.name for p in (tmp_path / "seq").glob("*.tif"))
    assert names == [f"shot_{i:06d}.tif" for i in range(1, 8)]
    for i, n in enumerate(names):
        assert np.array_equal(tifffile.imread(tmp_path / "seq" / n), frames[i])


def test_b16_files_match_an_independent_reader(tmp_path):
    cfg = _cfg(msb_aligned=True)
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


def test_sidecars(tmp_path):
    cfg = _cfg(sliding_direction="-x", nu=0.46, description='PDMS "10:1"')
    write(cfg, tmp_path / "r", fmt="tiff")
    meta = tomllib.loads((tmp_path / "r" / "recording.toml").read_text())
    assert meta == {"pixel_size_um": 2.8, "frame_interval_ms": 0.2, "bit_depth": 12, "v0_mm_s": 0.5,
                    "sliding_direction": "-x", "nu": 0.46, "description": 'PDMS "10:1"'}
    truth = json.loads((tmp_path / "r" / "truth.json").read_text())
    w = truth["waves"][0]
    for key in ("wave_id", "branch", "c_m_s", "dx_m", "dx_um", "zone_width_um", "frame_first", "frame_last",
                "t_first_s", "t_last_s", "t_cross_centre_s", "x_law"):
        assert key in w
    assert truth["sliding_direction"] == "-x" and truth["pixel_size_m"] == cfg.pixel_size_m


def test_refuses_non_empty_folder(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "keep.txt").write_text("user data")
    with pytest.raises(OutputError):
        write(_cfg(), tmp_path / "x")
    assert (tmp_path / "x" / "keep.txt").read_text() == "user data"


def test_cli_synth(tmp_path, capsys):
    out = tmp_path / "cli"
    rc = main(["synth", str(out), "--branch", "both", "--c-mm-s", "60", "20", "--dx-um", "20", "--v0-mm-s", "1", "--period-ms", "6",
               "--frames", "30", "--width", "96", "--height", "40", "--frame-interval-ms", "0.5",
               "--format", "b16", "--timestamps", "--seed", "3", "--quiet"])
    assert rc == 0
    truth = json.loads((out / "truth.json").read_text())
    assert truth["shape"] == [30, 40, 96] and truth["n_waves"] >= 2
    assert {w["branch"] for w in truth["waves"]} == {"+", "-"}
    assert truth["waves"][0]["c_m_s"] == pytest.approx(0.06) and truth["waves"][1]["c_m_s"] == pytest.approx(-0.02)
    assert len(list(out.glob("*.b16"))) == 30
    # non-empty folder: one line, exit 2
    rc = main(["synth", str(out), "--frames", "3", "--quiet"])
    assert rc == 2 and "not empty" in capsys.readouterr().err
    assert main(["synth", str(out), "--frames", "3", "--quiet", "--force", "--width", "32", "--height", "16"]) == 0
    assert json.loads((out / "truth.json").read_text())["shape"] == [3, 16, 32]
    assert not list(out.glob("*.b16"))  # the old b16 frames went with --force (TIFF written now)


@pytest.mark.parametrize("flags, motion", [(["--branch", "none"], "sticking"), (["--steady-sliding"], "steady")])
def test_cli_no_wave_cases(tmp_path, flags, motion):
    out = tmp_path / motion
    assert main(["synth", str(out), "--frames", "5", "--width", "64", "--height", "32", "--quiet", *flags]) == 0
    truth = json.loads((out / "truth.json").read_text())
    assert truth["n_waves"] == 0 and truth["motion"] == motion


def test_cli_bad_values_exit_2(tmp_path, capsys):
    assert main(["synth", str(tmp_path / "a"), "--dx-um", "0", "--quiet"]) == 2
    assert "--dx-um" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()


def test_bigtiff_on_request(tmp_path):
    cfg = _cfg(n_frames=3)
    frames, _ = render(cfg)
    write(cfg, tmp_path / "big", fmt="tiff", bigtiff=True)
    with tifffile.TiffFile(tmp_path / "big" / "big.tif") as tf:
        assert tf.is_bigtiff and np.array_equal(tf.asarray(), frames)


def test_cli_signed_speed_selects_the_branch(tmp_path, capsys):
    out = tmp_path / "neg"
    assert main(["synth", str(out), "--c-mm-s", "-25", "--frames", "4", "--width", "64", "--height", "32",
                 "--n-waves", "1", "--quiet"]) == 0
    w = json.loads((out / "truth.json").read_text())["waves"][0]
    assert w["branch"] == "-" and w["c_m_s"] == pytest.approx(-0.025)
    assert main(["synth", str(tmp_path / "bad"), "--branch", "+", "--c-mm-s", "-25", "--quiet"]) == 2
    assert "--c-mm-s" in capsys.readouterr().err


def test_config_rebuilt_from_truth_json_renders_the_same_frames(tmp_path):
    """truth.json's config reproduces the recording (so masks can be regenerated for a written folder)."""
    from pipeline.synth import iter_detached

    cfg = _cfg(dropped_frames=[2], msb_aligned=True)
    write(cfg, tmp_path / "r", fmt="b16")
    cfg2 = SynthConfig.from_dict(json.loads((tmp_path / "r" / "truth.json").read_text())["config"])
    assert cfg2 == cfg
    files = sorted((tmp_path / "r").glob("*.b16"))
    frames2, _ = render(cfg2)
    assert all(np.array_equal(_read_b16(f), fr) for f, fr in zip(files, frames2))
    assert len(list(iter_detached(cfg2))) == cfg.n_frames


def test_cli_synth_pcoraw_reads_back_with_the_camera_frame_interval(tmp_path):
    """``--format pcoraw``: a BigTIFF named .pcoraw whose tag 50495 gives the frame rate; tifffile
    reads the same pixels the renderer made, and without a sidecar the reader takes the camera's
    frame interval (1 / 2000 Hz) with its own source label."""
    from pipeline.io import open_recording

    out = tmp_path / "pc"
    assert main(["synth", str(out), "--format", "pcoraw", "--frames", "5", "--width", "64", "--height", "32",
                 "--frame-interval-ms", "0.5", "--no-sidecar", "--seed", "2", "--quiet"]) == 0
    f = out / "pc.pcoraw"
    assert not (out / "recording.toml").exists()
    cfg = SynthConfig.from_dict(json.loads((out / "truth.json").read_text())["config"])
    frames, _ = render(cfg)
    with tifffile.TiffFile(f) as tf:
        assert tf.is_bigtiff and tf.pages[0].compression == 1 and 50495 in tf.pages[0].tags
        assert np.array_equal(tf.asarray(), frames)
    md = open_recording(f).metadata
    assert md.frame_interval_s == pytest.approx(5e-4) and md.sources["frame_interval_s"] == "camera"
