"""The bundled sample recordings are what scripts/make_sample_data.py renders, and stay small."""
from __future__ import annotations

import importlib.util
import json
import struct
from pathlib import Path

import numpy as np
import pytest
import tifffile

from pipeline.synth import build, iter_frames

ROOT = Path(__file__).resolve().parents[1]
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
    make, fmt, _ = _script().CASES[case]
    cfg = make()
    truth = json.loads((SAMPLE / case / "truth.json").read_text())
    _, _, fresh = build(cfg)
    assert truth["shape"] == fresh["shape"]
    assert [(w["branch"], w["c_m_s"], w["dx_m"], w["frame_first"], w["frame_last"]) for w in truth["waves"]] == \
           [(w["branch"], w["c_m_s"], w["dx_m"], w["frame_first"], w["frame_last"]) for w in fresh["waves"]]
    first = next(iter_frames(cfg))
    assert np.array_equal(_first_frame(case, fmt), first)
    expected_waves = {"plus_wave": ["+", "+"], "minus_wave": ["-", "-"], "no_wave": []}[case]
    assert [w["branch"] for w in truth["waves"]] == expected_waves
    for w in truth["waves"]:  # complete passages, visible long enough to measure
        assert w["crosses_whole_view"] and w["n_frames_visible"] >= 8
