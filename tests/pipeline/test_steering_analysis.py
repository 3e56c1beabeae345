"""Steering the analysis: user lines, a frame range, a crop and Fiji ROIs, end to end.

Compared with: the truth of the bundled plus_wave sample (c = 50 and 49 mm/s
… as truth.json says, Δx = 50 µm) and the full, unsteered analysis of the
same recording; the exit status and one-line message of bad choices.
"""
import json
from pathlib import Path

import pandas as pd
import pytest
import roifile

from pipeline.cli import main

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "plus_wave"
TRUTH = json.loads((SAMPLE / "truth.json").read_text())


def _analyze(tmp_path, name, *flags):
    out = tmp_path / name
    assert main(["analyze", str(SAMPLE), "-o", str(out), "-q", "--figure-format", "png", "--dpi", "40",
                 *flags]) == 0
    return pd.read_csv(out / "waves.csv"), json.loads((out / "summary.json").read_text()), out


def _true_speeds():
    return sorted(w["c_m_s"] for w in TRUTH["waves"])


def test_four_user_lines_over_a_frame_range(tmp_path):
    waves, summary, out = _analyze(tmp_path, "lines", "--lines", "0.3,0.5,0.7,0.85", "--frames", "10:190")
    assert sorted(p.name for p in (out / "spacetime").glob("P?.tif")) == ["P1.tif", "P2.tif", "P3.tif", "P4.tif"]
    assert summary["parameters"]["lines"]["value"] == [0.3, 0.5, 0.7, 0.85]
    assert summary["provenance"]["input"]["selection"] == {"frames": [10, 190], "crop": None}
    # the speeds stay within 2 % of the truth (the sample's own accuracy on three lines is ~0.1 %)
    assert len(waves) == len(TRUTH["waves"])
    for c, truth in zip(sorted(waves["c_m_s"]), _true_speeds()):
        assert c == pytest.approx(truth, rel=0.02)
    # times stay the recording's: frame numbers count from START, times do not move
    assert (waves["t_first_s"] >= 10 * summary["recording"]["frame_interval_s"] - 1e-12).all()


def test_lines_drawn_in_fiji_and_a_rectangle_roi(tmp_path):
    # two lines along the strip (its rows 6-58 in the sample: truth.json's strip) and the region
    rois = tmp_path / "RoiSet.zip"
    roifile.roiwrite(rois, [
        roifile.ImagejRoi(roitype=roifile.ROI_TYPE.LINE, x1=20, y1=24, x2=236, y2=24, name="upper"),
        roifile.ImagejRoi(roitype=roifile.ROI_TYPE.LINE, x1=20, y1=40, x2=236, y2=40, name="lower"),
        roifile.ImagejRoi(roitype=roifile.ROI_TYPE.RECT, left=0, top=2, right=256, bottom=64, name="region"),
    ])
    waves, summary, out = _analyze(tmp_path, "roi", "--roi", str(rois))
    assert sorted(p.name for p in (out / "spacetime").glob("P?.tif")) == ["P1.tif", "P2.tif"]
    assert summary["provenance"]["input"]["selection"]["crop"] == {"x0": 0, "x1": 256, "y0": 2, "y1": 64}
    for c, truth in zip(sorted(waves["c_m_s"]), _true_speeds()):
        assert c == pytest.approx(truth, rel=0.02)
    for dx in waves["dx_um"]:
        assert dx == pytest.approx(TRUTH["waves"][0]["dx_um"], abs=2.0)


@pytest.mark.parametrize("flags, message", [
    (["--lines", "0.2,0.5", "--line-rows", "20"], "choose the lines one way only"),
    (["--crop", "0:999,0:64"], "does not fit"),
    (["--frames", "150:151"], "at least 2 are needed"),
    (["--line-rows", "2"], "outside the contact strip"),
    (["--roi", "missing.zip"], "ImageJ ROI file not found"),
    (["--lines", "0.5,1.5"], "not inside the strip"),
])
def test_bad_choices_exit_2_with_one_line(tmp_path, capsys, flags, message):
    status = main(["analyze", str(SAMPLE), "-o", str(tmp_path / "bad"), "-q", *flags])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "bad").exists()
