"""Rendering and writing (pipeline.synth.rendering): determinism, streaming, sidecars, the bundled samples.

References: a second render of the same configuration and the streamed frames
(must be equal), the written files read back by tifffile / an independent .b16
header reader, the configuration rebuilt from truth.json, and the bundled
sample_data (must be what scripts/make_sample_data.py renders).
"""
from __future__ import annotations

import importlib.util
import json
import struct
from pathlib import Path

import numpy as np
import pytest
import tifffile

from pipeline.config import load_config
from pipeline.errors import OutputError
from pipeline.forcetrace import read_force_csv
from pipeline.synth import SynthConfig, build, force_trace, iter_frames, render, write
from theory import existence

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    tomllib = pytest.importorskip("tomli")

def _camera_cfg(**kw):
    base = dict(width=96, height=48, n_frames=12, frame_interval_s=2e-4, v0_m_s=0.5e-3, seed=2)
    base.update(kw)
    return SynthConfig(**base)


def test_determinism_and_streaming_equal_render():
    cfg = _camera_cfg(n_waves=1, wave_branch="-", snr=5.0, timestamps=True)
    a, ta = render(cfg)
    b, tb = render(cfg)
    assert np.array_equal(a, b) and ta == tb
    s = np.stack(list(iter_frames(cfg)))
    assert np.array_equal(a, s)
    c, _ = render(_camera_cfg(n_waves=1, wave_branch="-", snr=5.0, timestamps=True, seed=3))
    assert not np.array_equal(a, c)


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


def test_sidecars(tmp_path):
    cfg = _writer_cfg(sliding_direction="-x", nu=0.46, description='PDMS "10:1"')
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
        write(_writer_cfg(), tmp_path / "x")
    assert (tmp_path / "x" / "keep.txt").read_text() == "user data"


def test_config_rebuilt_from_truth_json_renders_the_same_frames(tmp_path):
    """truth.json's config reproduces the recording (so masks can be regenerated for a written folder)."""
    from pipeline.synth import iter_detached

    cfg = _writer_cfg(dropped_frames=[2], msb_aligned=True)
    write(cfg, tmp_path / "r", fmt="b16")
    cfg2 = SynthConfig.from_dict(json.loads((tmp_path / "r" / "truth.json").read_text())["config"])
    assert cfg2 == cfg
    files = sorted((tmp_path / "r").glob("*.b16"))
    frames2, _ = render(cfg2)
    assert all(np.array_equal(_read_b16(f), fr) for f, fr in zip(files, frames2))
    assert len(list(iter_detached(cfg2))) == cfg.n_frames


ROOT = Path(__file__).resolve().parents[3]


SAMPLE = ROOT / "sample_data"


def _script():
    spec = importlib.util.spec_from_file_location("make_sample_data", ROOT / "scripts" / "make_sample_data.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _first_frame(case: str, fmt: str) -> np.ndarray:
    d = SAMPLE / case
    if fmt == "tiff":
        return tifffile.imread(d / f"{case}.tif", key=0)
    if fmt == "sequence":
        return tifffile.imread(d / f"{case}_000001.tif")
    raw = (d / f"{case}_000001.b16").read_bytes()
    _, hlen, w, h = struct.unpack_from("<iiii", raw, 4)
    return np.frombuffer(raw, "<u2", w * h, hlen).reshape(h, w)


def test_sample_data_under_10_mb():
    total = sum(f.stat().st_size for f in SAMPLE.rglob("*") if f.is_file())
    assert total < 10e6


@pytest.mark.parametrize("case", ["plus_wave", "minus_wave", "no_wave"])
def test_sample_data_matches_the_script(case):
    make, fmt, _, _ = _script().CASES[case]
    cfg = make()
    truth = json.loads((SAMPLE / case / "truth.json").read_text())
    _, _, fresh = build(cfg)
    assert truth["shape"] == fresh["shape"]
    assert [(w["branch"], w["c_m_s"], w["dx_m"], w["frame_first"], w["frame_last"]) for w in truth["waves"]] == \
           [(w["branch"], w["c_m_s"], w["dx_m"], w["frame_first"], w["frame_last"]) for w in fresh["waves"]]
    first = next(iter_frames(cfg))
    assert np.array_equal(_first_frame(case, fmt), first)
    expected_waves = {"plus_wave": ["+", "+"], "minus_wave": ["-"], "no_wave": []}[case]
    assert [w["branch"] for w in truth["waves"]] == expected_waves
    for w in truth["waves"]:  # complete passages, visible long enough to measure
        assert w["crosses_whole_view"] and w["n_frames_visible"] >= 8
        # the slip of a point during the passage is resolved in time: Δx/|c| >= 5 frame intervals
        assert w["dx_m"] / abs(w["c_m_s"]) >= 5 * truth["frame_interval_s"] * (1 - 1e-9)


@pytest.mark.parametrize("case, verdicts", [("plus_wave", [False, True]), ("minus_wave", [True])])
def test_samples_carry_a_force_trace_and_both_verdicts(case, verdicts):
    """recording.toml points at shear_force.csv; the theory (recomputed here) admits/rejects as intended."""
    d = SAMPLE / case
    cfg = load_config(d / "recording.toml")
    assert cfg["shear_force_csv"] == str((d / "shear_force.csv").resolve())
    assert cfg["nu"] == 0.46 and cfg["shear_modulus_mpa"] > 0 and cfg["contact_area_mm2"] > 0
    truth = json.loads((d / "truth.json").read_text())
    sf = truth["shear_force"]
    assert sf["shear_modulus_mpa"] == cfg["shear_modulus_mpa"] and sf["contact_area_mm2"] == cfg["contact_area_mm2"]
    # the verdicts at ν = 0.46, σr/G = 0 (detwave analyze's defaults), from the theory directly
    got = [bool(existence.is_admissible(truth["v0_m_s"] / w["c_m_s"], w["tau_r_over_g"], nu=0.46))
           for w in truth["waves"]]
    assert got == verdicts == [w["theory_admissible"] for w in truth["waves"]]
    # the trace read by the analysis' own reader: on the frames' clock, covering the recording, and the
    # force when each wave enters the contact is its τr/G · G · A (the τr/G its slip profile was drawn with)
    trace = read_force_csv(d / "shear_force.csv")
    assert trace.time_s[0] <= 0.0 and trace.time_s[-1] >= truth["frame_times_s"][-1]
    GA = cfg["shear_modulus_mpa"] * 1e6 * cfg["contact_area_mm2"] * 1e-6
    for w, fw in zip(truth["waves"], sf["waves"]):
        assert fw["tau_r_over_g"] == w["tau_r_over_g"]
        near = np.abs(trace.time_s - fw["t_contact_enter_s"]) < 1e-3
        assert np.mean(trace.force_n[near]) / GA == pytest.approx(w["tau_r_over_g"], abs=0.01)
    # the file is what the script's keywords render (byte-identical regeneration)
    make, _, _, force_kw = _script().CASES[case]
    df = force_trace(make(), **force_kw)
    np.testing.assert_allclose(trace.force_n, df.force_n, atol=1e-6)
