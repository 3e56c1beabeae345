"""Every recording the measurement can handle gets a complete result folder.

The situations that used to lose the whole result (issue "Trust"): a wave
still entering the view when the recording ends, a wave already in view at
its first frame, steady sliding (everything translates, no wave), stick only,
a wave whose slip is never seen, and a figure that cannot be drawn. Each is
rendered by pipeline.synth and analysed end to end; the folder must hold
waves.csv, summary.json, report.html and every figure.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tifffile

import pipeline
from pipeline.synth import SynthConfig, recording_toml_values, render, write

FILES = ("waves.csv", "summary.json", "report.html")


def _complete(out: Path) -> dict:
    for name in FILES:
        assert (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    for name in ("montage", "spacetime", "existence", "slip_profiles"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 0, name
    assert isinstance(s["warnings"], list)
    return s


def _write_toml(folder: Path, cfg: SynthConfig) -> None:
    lines = [f"{k} = {json.dumps(v) if isinstance(v, str) else v}" for k, v in recording_toml_values(cfg).items()]
    (folder / "recording.toml").write_text("\n".join(lines) + "\n")


def _analyze_and_save(path, out, **kw):
    res = pipeline.analyze(path, progress=False, workers=2, **kw)
    res.save(out)
    return res, _complete(out)


def test_wave_entering_when_the_recording_ends(tmp_path):
    # the command: 120 frames at 0.2 ms, one wave every 20 ms; the second is entering at the end
    from pipeline.cli import main

    assert main(["synth", str(tmp_path / "rec"), "--format", "sequence", "--branch", "+", "--c-mm-s", "50",
                 "--dx-um", "40", "--v0-mm-s", "2", "--frames", "120", "--quiet"]) == 0
    res, s = _analyze_and_save(tmp_path / "rec", tmp_path / "out")
    assert s["counts"]["n_waves"] >= 1 and (res.waves["branch"] == "+").all()
    assert set(res.waves["admissible"]) <= {"yes", "no", "marginal", "undecided"}


def test_wave_in_view_at_the_first_frame(tmp_path):
    cfg = SynthConfig(n_frames=160, n_waves=1, wave_branch="+", wave_c_m_s=0.05, wave_dx_m=40e-6, seed=4)
    frames, truth = render(cfg)
    w = truth["waves"][0]
    start = (w["frame_first"] + w["frame_last"]) // 2        # cut in the middle of its crossing
    folder = tmp_path / "rec"
    folder.mkdir()
    tifffile.imwrite(folder / "cut.tif", frames[start:])
    _write_toml(folder, cfg)
    res, s = _analyze_and_save(folder / "cut.tif", tmp_path / "out")
    assert s["counts"]["n_waves"] <= 1


@pytest.mark.parametrize("kind", ["steady", "stick"])
def test_no_wave_recordings(tmp_path, kind):
    cfg = SynthConfig(n_frames=150, steady_sliding=kind == "steady", v0_m_s=2e-3, n_waves=0, seed=5)
    write(cfg, tmp_path / "rec", fmt="tiff")
    res, s = _analyze_and_save(tmp_path / "rec", tmp_path / "out")
    assert s["counts"]["n_waves"] == 0
    assert "No wave" in s["theory"]["overall"]


def test_a_figure_that_fails_leaves_a_placeholder_and_a_warning(tmp_path, monkeypatch):
    from pipeline import figures

    cfg = SynthConfig(n_frames=120, n_waves=1, wave_branch="+", wave_c_m_s=0.05, wave_dx_m=40e-6, seed=6)
    write(cfg, tmp_path / "rec", fmt="tiff")
    real = figures.make_figure

    def broken(name, result):
        if name == "slip_profiles":
            raise ValueError("need at least one array to concatenate")
        return real(name, result)

    monkeypatch.setattr(figures, "make_figure", broken)
    res = pipeline.analyze(tmp_path / "rec", progress=False, workers=1)
    res.save(tmp_path / "out")
    s = _complete(tmp_path / "out")
    assert any("slip_profiles" in w and "could not be drawn" in w for w in s["warnings"])
    assert "could not be drawn" in (tmp_path / "out" / "report.html").read_text()
    assert len(pd.read_csv(tmp_path / "out" / "waves.csv")) == len(res.waves)


def test_empty_slip_profile_is_drawn():
    from pipeline.figures import figure_slip_profiles

    waves = pd.DataFrame({"wave_id": [0], "branch": ["+"], "dx_um": [40.0], "c_m_s": [0.05]})
    empty = pd.DataFrame(columns=["t_s", "x_m", "ux_m", "frame", "method"])
    fig = figure_slip_profiles(waves, {0: empty}, fits={}, nu=0.5)
    assert len(fig.axes) == 1   # the "no slip profile" message, not an error
    assert np.isfinite(fig.get_size_inches()).all()
