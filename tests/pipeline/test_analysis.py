"""End to end: recordings with known truth through ``pipeline.analyze`` and ``detwave analyze``.

Truth comes from the forward model (pipeline.synth, truth.json) and from a
shear-force trace built here with known stick-phase stresses. The theory
columns are checked against an independent recomputation with
theory.existence and the paper's relations (α = π|V0/c|, V0/c signed by the
branch); reruns and 1 vs 2 workers must give byte-identical waves.csv.
"""
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.analysis import analyze
from pipeline.cli import main
from pipeline.synth import SynthConfig, WaveSpec, write
from theory import existence

ROOT = Path(__file__).resolve().parents[2]
DT = 4e-4
V0 = 0.5e-3
NU = 0.46
G, AREA = 0.6e6, 20e-6
TAU_STICK = (0.6, 1.26)       # τ_r/G before wave 0 and before wave 1


def _config():
    # a '+' wave then a '−' wave, separated in time so each has its own stick phase
    waves = [WaveSpec("+", 0.06, 20e-6, t_cross_s=18 * DT), WaveSpec("-", -0.05, 16e-6, t_cross_s=60 * DT)]
    return SynthConfig(width=256, height=64, n_frames=84, pixel_size_m=2.8e-6, frame_interval_s=DT,
                       exposure_s=1e-4, v0_m_s=V0, waves=waves, nu=NU, tau_r_over_g=0.5, snr=20, seed=8)


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    root = tmp_path_factory.mktemp("e2e")
    truth = write(_config(), root / "rec")
    tw = truth["waves"]
    # shear force: constant τ_i G A during the stick phase before wave i, lower while a wave runs.
    # The steps sit 3 frames inside the true wave spans, so a measured start or end within
    # ±3 frames of the truth sees only the stick-phase level.
    t = np.arange(-0.01, 0.04, 5e-5)
    f = np.full(t.shape, 0.2 * G * AREA)
    f[t < tw[0]["t_first_s"] + 3 * DT] = TAU_STICK[0] * G * AREA
    f[(t > tw[0]["t_last_s"] - 3 * DT) & (t < tw[1]["t_first_s"] + 3 * DT)] = TAU_STICK[1] * G * AREA
    csv = root / "kistler.csv"
    csv.write_text("time [s];Fx [N]\n" + "".join(f"{a:.6f};{b:.9g}\n" for a, b in zip(t, f)), encoding="utf-8")
    r1 = analyze(root / "rec", workers=1, progress=False)
    r2 = analyze(root / "rec", workers=2, progress=False)
    rf = analyze(root / "rec", workers=2, progress=False, shear_force=csv, shear_modulus_pa=G, contact_area_m2=AREA)
    return truth, r1, r2, rf


def _match(truth_waves, waves: pd.DataFrame):
    """Each true wave with the measured wave of its branch whose time span overlaps most."""
    out = []
    for tw in truth_waves:
        cand = waves[waves["branch"] == tw["branch"]]
        overlap = (np.minimum(cand["t_last_s"], tw["t_last_s"]) - np.maximum(cand["t_first_s"], tw["t_first_s"]))
        assert len(cand) and overlap.max() > 0, f"true wave {tw['wave_id']} ({tw['branch']}) not found"
        out.append((tw, cand.loc[overlap.idxmax()]))
    return out


def test_waves_against_truth(synth):
    truth, r1, _, _ = synth
    assert len(r1.waves) == len(truth["waves"])
    for tw, row in _match(truth["waves"], r1.waves):
        assert row["c_m_s"] == pytest.approx(tw["c_m_s"], rel=0.03)
        assert row["dx_um"] == pytest.approx(tw["dx_um"], rel=0.15)
    s = r1.summary
    assert s["counts"] == {"n_waves": 2, "n_plus": 1, "n_minus": 1, "n_complete": 2}
    # V0, ν and the metadata come from the recording.toml that synth wrote next to the data
    p = s["parameters"]
    assert p["v0_m_s"]["source"] == "sidecar" and p["v0_m_s"]["value"] == pytest.approx(V0)
    assert p["nu"]["source"] == "sidecar" and p["nu"]["value"] == NU
    assert p["pixel_size_m"]["source"] == "sidecar"
    assert s["v0"]["used_m_s"] == pytest.approx(V0)


def test_theory_columns_recomputed_independently(synth):
    _, r1, _, rf = synth
    for r in (r1, rf):
        for _, row in r.waves.iterrows():
            v0c = V0 / row["c_m_s"]
            assert row["v0_over_c"] == pytest.approx(v0c)
            assert (row["v0_over_c"] > 0) == (row["branch"] == "+")
            assert row["alpha"] == pytest.approx(math.pi * abs(v0c))
            assert row["k_per_m"] == pytest.approx(2 * math.pi * abs(v0c) / (row["dx_um"] * 1e-6))
            lo, hi = existence.tau_range(v0c, nu=NU, tip_zone=row["tip_zone_delta"])
            assert row["tau_r_over_g_admissible_max"] == pytest.approx(float(hi))
            tau = row["tau_r_over_g_used"]
            if isinstance(tau, float) and math.isfinite(tau):
                assert row["admissible"] == ("yes" if existence.is_admissible(v0c, tau, nu=NU, tip_zone=row["tip_zone_delta"]) else "no")
                assert row["margin"] == pytest.approx(existence.margin(v0c, tau, nu=NU, tip_zone=row["tip_zone_delta"]))
            else:
                assert row["admissible"] == "undecided"


def test_force_trace_tau_and_verdicts(synth):
    truth, _, _, rf = synth
    for i, (tw, row) in enumerate(_match(truth["waves"], rf.waves)):
        assert row["tau_source"] == "force"
        assert row["tau_r_over_g_force"] == pytest.approx(TAU_STICK[i], rel=0.02)
        # verdict from the true V0/c and the stress we put into the trace
        assert row["admissible"] == ("yes" if existence.is_admissible(tw["v0_over_c"], TAU_STICK[i], nu=NU, tip_zone=row["tip_zone_delta"]) else "no")
    verdicts = rf.summary["theory"]["verdicts"]
    assert [v["admissible"] for v in verdicts] == rf.waves["admissible"].tolist()
    assert "force_trace" in rf.figures


def test_reproducible_across_workers_and_runs(synth, tmp_path):
    _, r1, r2, _ = synth
    assert r1.waves_csv() == r2.waves_csv()
    a, b = json.loads(r1.summary_json()), json.loads(r2.summary_json())
    a.pop("run"), b.pop("run")
    assert a == b
    out = r1.save(tmp_path / "a")
    assert (out / "waves.csv").read_text(encoding="utf-8") == r2.waves_csv()


def _sample(tmp_path_factory) -> Path:
    bundled = ROOT / "sample_data" / "plus_wave"
    if (bundled / "truth.json").is_file():
        return bundled
    # the bundled sample is made by scripts/make_sample_data.py; rebuild it if this checkout lacks it
    sys.path.insert(0, str(ROOT / "scripts"))
    import make_sample_data

    out = tmp_path_factory.mktemp("sample") / "plus_wave"
    make, fmt, compress, force = make_sample_data.CASES["plus_wave"]
    write(make(), out, fmt=fmt, compress=compress, shear_force=force)
    return out


def test_readme_command_on_the_sample(tmp_path_factory, capsys):
    sample = _sample(tmp_path_factory)
    out = tmp_path_factory.mktemp("res") / "results" / "plus_wave"
    assert main(["analyze", str(sample), "--out", str(out)]) == 0
    assert "report.html" in capsys.readouterr().err
    for name in ("waves.csv", "summary.json", "report.html", "figures/existence.png", "figures/spacetime.png",
                 "figures/force_trace.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0
    truth = json.loads((sample / "truth.json").read_text())
    waves = pd.read_csv(out / "waves.csv")
    for tw, row in _match(truth["waves"], waves):
        assert row["c_m_s"] == pytest.approx(tw["c_m_s"], rel=0.03)
        assert row["dx_um"] == pytest.approx(tw["dx_um"], rel=0.15)
        # the sample's recording.toml names its shear-force trace: τr/G from it is the one the renderer used,
        # and the verdict is the theory's at the true V0/c (one wave admitted, one not)
        assert row["tau_source"] == "force"
        assert row["tau_r_over_g_force"] == pytest.approx(tw["tau_r_over_g"], abs=0.02)
        assert row["admissible"] == ("yes" if existence.is_admissible(tw["v0_over_c"], tw["tau_r_over_g"], nu=NU, tip_zone=row["tip_zone_delta"]) else "no")
    s = json.loads((out / "summary.json").read_text())
    assert s["parameters"]["shear_force"]["source"] == "sidecar"
    assert s["theory"]["n_admissible"] == 1 and s["theory"]["n_not_admissible"] == 1
    assert s["counts"]["n_plus"] == int((waves["branch"] == "+").sum()) and s["counts"]["n_minus"] == 0
    assert s["provenance"]["input"]["path"].endswith("plus_wave")
    assert set(s["run"]) >= {"timings_s", "command_line", "started_utc"}


def test_recording_toml_is_read_once_per_analysis(tmp_path, monkeypatch):
    """The sidecar next to the data is read from disk exactly once (counted at the one reader
    of TOML files, pipeline.config), and its values reach summary.json with source "sidecar"."""
    import _fake_measurement as fm

    import pipeline.analysis
    import pipeline.config

    shutil.copy(ROOT / "sample_data" / "plus_wave" / "plus_wave.tif", tmp_path / "run.tif")
    (tmp_path / "recording.toml").write_text("pixel_size_um = 2.8\nframe_interval_ms = 0.2\nnu = 0.4\n",
                                             encoding="utf-8")
    reads = []
    real = pipeline.config.read_regular_file

    def counting(path, **kwargs):
        reads.append(Path(path).name)
        return real(path, **kwargs)

    monkeypatch.setattr(pipeline.config, "read_regular_file", counting)
    monkeypatch.setattr(pipeline.analysis, "run_measurement", lambda rec, **kw: fm.make())
    r = analyze(tmp_path / "run.tif", progress=False, workers=1)
    assert reads == ["recording.toml"]
    params = r.summary["parameters"]
    assert (params["nu"]["value"], params["nu"]["source"]) == (0.4, "sidecar")
    assert params["pixel_size_m"]["source"] == "sidecar"
    assert r.summary["files"]["sidecar"] == str(tmp_path / "recording.toml")


@pytest.mark.parametrize("given, named, not_named", [
    ({}, ["contact_area_m2", "shear_modulus_pa"], []),
    ({"contact_area_m2": AREA}, ["shear_modulus_pa"], ["contact_area_m2"]),
    ({"shear_modulus_pa": G}, ["contact_area_m2"], ["shear_modulus_pa"]),
])
def test_a_force_trace_names_every_parameter_it_lacks_at_once(tmp_path, given, named, not_named):
    from pipeline.errors import ParameterError

    shutil.copy(ROOT / "sample_data" / "plus_wave" / "plus_wave.tif", tmp_path / "run.tif")
    (tmp_path / "recording.toml").write_text("pixel_size_um = 2.8\nframe_interval_ms = 0.2\n", encoding="utf-8")
    csv = tmp_path / "force.csv"
    csv.write_text("time_s,force_n\n0,1\n0.1,1.1\n0.2,1.2\n", encoding="utf-8")
    with pytest.raises(ParameterError) as e:
        analyze(tmp_path / "run.tif", shear_force=csv, progress=False, workers=1, **given)
    where = e.value.one_line().split(":")[0]
    assert all(n in where for n in named) and not any(n in where for n in not_named), where
