"""The ``detwave synth`` command (pipeline.cli.synth): lab units in, the truth and files out, bad values exit 2.

References: the truth.json written (in SI), the files on disk, tifffile reading
the .pcoraw back, and the one-line error contract of the CLI.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import tifffile

from pipeline.cli import main
from pipeline.config import load_config
from pipeline.synth import SynthConfig, render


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


def test_cli_signed_speed_selects_the_branch(tmp_path, capsys):
    out = tmp_path / "neg"
    assert main(["synth", str(out), "--c-mm-s", "-25", "--frames", "4", "--width", "64", "--height", "32",
                 "--n-waves", "1", "--quiet"]) == 0
    w = json.loads((out / "truth.json").read_text())["waves"][0]
    assert w["branch"] == "-" and w["c_m_s"] == pytest.approx(-0.025)
    assert main(["synth", str(tmp_path / "bad"), "--branch", "+", "--c-mm-s", "-25", "--quiet"]) == 2
    assert "--c-mm-s" in capsys.readouterr().err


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


def test_cli_synth_shear_force(tmp_path):
    from pipeline.cli import main

    out = tmp_path / "s"
    assert main(["synth", str(out), "--branch", "-", "--c-mm-s", "40", "--dx-um", "40", "--v0-mm-s", "2",
                 "--frames", "30", "--width", "64", "--height", "32", "--format", "b16", "--quiet",
                 "--shear-force", "--shear-modulus-mpa", "0.8", "--tau-r-over-g", "0.6"]) == 0
    cfg = load_config(out / "recording.toml")
    assert cfg["shear_modulus_mpa"] == 0.8 and cfg["contact_area_mm2"] == 25.0
    assert (out / "shear_force.csv").is_file()
