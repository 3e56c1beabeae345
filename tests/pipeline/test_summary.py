"""pipeline.summary: V0 estimates and the warnings that name a plausible mistake.

The plausible mistakes are made on the bundled plus_wave recording (V0 = 2.5
mm/s, c = 50 mm/s, Δx = 50 µm, sliding along +x): a V0 ten times too large, a
pixel size in the wrong unit, the wrong sliding direction. Each must finish
(a result) and warn, naming the flag or key to check; the correct run must not.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import pipeline
from pipeline.summary import plausibility_warnings, v0_estimates

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "plus_wave"


@pytest.fixture(scope="module")
def runs():
    kw = dict(progress=False, workers=1)
    return {
        "right": pipeline.analyze(SAMPLE, **kw),
        "v0x10": pipeline.analyze(SAMPLE, v0_m_s=25e-3, **kw),
        "pixel_mm": pipeline.analyze(SAMPLE, pixel_size_m=2.8e-3, **kw),
        "direction": pipeline.analyze(SAMPLE, sliding_direction="-x", **kw),
    }


def test_the_correct_run_has_no_warning(runs):
    assert runs["right"].summary["warnings"] == []


def test_v0_ten_times_too_large_is_named(runs):
    w = runs["v0x10"].summary["warnings"]
    assert any("v0_mm_s" in t or "--v0-mm-s" in t for t in w), w
    assert any("disagrees" in t for t in w)


def test_pixel_size_in_the_wrong_unit_is_named(runs):
    w = runs["pixel_mm"].summary["warnings"]
    assert any("faster than" in t and "--pixel-size-um" in t for t in w), w


def test_wrong_sliding_direction_is_named(runs):
    r = runs["direction"]
    assert (r.waves["dx_um"] < 0).all()
    w = r.summary["warnings"]
    assert any("--sliding-direction" in t and "against" in t for t in w), w


def test_v0_estimates_prefer_given_then_drift_then_n_dx():
    msum = {"v0_measured_m_s": np.nan, "v0_from_n_dx_m_s": 2.4e-4, "v0_from_n_dx_m_s_stderr": 1e-5}
    assert v0_estimates(msum, None, None)["used_source"] == "n·dx"
    assert v0_estimates({**msum, "v0_measured_m_s": 2.5e-4}, None, None)["used_source"] == "texture drift"
    assert v0_estimates(msum, 3e-4, "flag")["used_m_s"] == 3e-4
    assert np.isnan(v0_estimates({}, None, None)["used_m_s"])


def test_n_dx_far_from_one_is_named_only_when_its_error_is_known():
    waves = pd.DataFrame({"c_m_s": [0.05], "dx_um": [40.0], "dx_stderr_um": [0.2]})
    freq = {"branches": {"+": {"n_dx_over_v0": 0.1, "n_dx_over_v0_stderr": 0.01}}}
    v0 = {"given_m_s": 2.5e-3, "used_source": "flag"}
    w = plausibility_warnings(waves, v0, freq, {"sliding_direction": "+x"}, {"v0_m_s": "flag"})
    assert len(w) == 1 and "n·Δx/V0 = 0.1" in w[0] and "--v0-mm-s" in w[0]
    freq["branches"]["+"]["n_dx_over_v0_stderr"] = float("nan")
    assert plausibility_warnings(waves, v0, freq, {"sliding_direction": "+x"}, {"v0_m_s": "flag"}) == []


def test_normal_stress_and_description_reach_the_summary(tmp_path):
    # σ_r/G = −p/G (the theory's σ_r is positive in tension; the contact pressure p presses)
    import shutil

    rec = tmp_path / "plus"
    shutil.copytree(SAMPLE, rec)
    toml = (rec / "recording.toml").read_text().replace("shear_force_csv", "# shear_force_csv")
    (rec / "recording.toml").write_text(toml + "normal_stress_kpa = 6.0\n")
    res = pipeline.analyze(rec, progress=False, workers=1)
    p = res.summary["parameters"]["sigma_r_over_g"]
    assert p["source"] == "normal_stress_kpa" and p["value"] == pytest.approx(-6e3 / 0.6e6)
    assert res.summary["theory"]["sigma_r_over_g"] == pytest.approx(-0.01)
    assert "two '+' (Schallamach) waves" in res.summary["recording"]["description"]
    # an explicit σ_r/G wins over the pressure
    res2 = pipeline.analyze(rec, progress=False, workers=1, sigma_r_over_g=0.0)
    assert res2.summary["parameters"]["sigma_r_over_g"]["source"] == "argument"


def test_a_mark_moving_with_the_material_is_named():
    # steady sliding at 5 mm/s carries a dark mark at c = V0: no detachment wave moves with the material
    waves = pd.DataFrame({"wave_id": [0, 1], "c_m_s": [5.02e-3, 0.05], "c_stderr_m_s": [9e-4, 1e-4],
                          "dx_um": [np.nan, 40.0], "dx_stderr_um": [np.nan, 0.2]})
    v0 = {"given_m_s": 5e-3, "used_m_s": 5e-3, "used_source": "flag"}
    w = plausibility_warnings(waves, v0, {"branches": {}}, {"sliding_direction": "+x"}, {"v0_m_s": "flag"})
    assert len(w) == 1 and w[0].startswith("wave 0 moves with the material")
