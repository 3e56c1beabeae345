"""pipeline.analyze outputs on a hand-made measurement with known truth.

The image analysis is replaced by tests/_fake_measurement.py (waves, slip
profiles drawn from theory.solve at known τ_r/G), so these tests check the
link and the result folder alone: columns, values against the truth and an
independent recomputation with theory.existence, parameter sources,
reproducibility, and atomic saving.
"""
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tifffile

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # the shared helpers
import _fake_measurement as fm  # noqa: E402

import pipeline.analysis as A  # noqa: E402
from pipeline.errors import OutputError, ParameterError  # noqa: E402
from pipeline.link import LINK_COLUMNS  # noqa: E402
from theory import existence  # noqa: E402


@pytest.fixture
def rec_path(tmp_path):
    p = tmp_path / "data" / "rec.tif"
    p.parent.mkdir()
    tifffile.imwrite(p, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
    return p


@pytest.fixture(autouse=True)
def fake_measure(monkeypatch):
    monkeypatch.setattr(A, "run_measurement", lambda rec, **kw: fm.make())


def _run(rec_path, **kw):
    args = dict(pixel_size_m=fm.PX, frame_interval_s=fm.DT, v0_m_s=fm.V0, nu=fm.NU, progress=False)
    args.update(kw)
    return A.analyze(rec_path, **args)


def test_link_columns_against_truth_and_theory(rec_path):
    r = _run(rec_path)
    w = r.waves
    assert list(w.columns[-len(LINK_COLUMNS):]) == list(LINK_COLUMNS)
    for (wid, br, c, dxu, tau, _), (_, row) in zip(fm.TRUTH, w.iterrows()):
        assert row["wave_id"] == wid and row["branch"] == br
        assert row["v0_over_c"] == pytest.approx(fm.V0 / c)               # signed by branch
        assert row["alpha"] == pytest.approx(math.pi * abs(fm.V0 / c))     # paper: α = π|V0/c|
        assert row["k_per_m"] == pytest.approx(2 * math.pi * abs(fm.V0 / c) / (dxu * 1e-6))
        assert row["tau_r_over_g_fit"] == pytest.approx(tau, abs=1e-3)     # profiles drawn at τ
        assert row["tau_source"] == "fit"
        assert row["admissible"] == ("yes" if existence.is_admissible(fm.V0 / c, row["tau_r_over_g_fit"], nu=fm.NU, tip_zone=row["tip_zone_delta"]) else "no")
        assert row["margin"] == pytest.approx(existence.margin(fm.V0 / c, row["tau_r_over_g_fit"], nu=fm.NU, tip_zone=row["tip_zone_delta"]))
    assert w["admissible"].tolist() == ["yes", "yes", "no"]
    s = r.summary
    assert s["counts"] == {"n_waves": 3, "n_plus": 2, "n_minus": 1, "n_complete": 3}
    assert s["theory"]["n_admissible"] == 2 and s["theory"]["n_not_admissible"] == 1
    assert "NOT admitted" in s["theory"]["verdicts"][2]["text"]


def test_parameter_sources_and_precedence(rec_path, tmp_path):
    # sidecar next to the data, an explicit --config, and arguments: args > config > sidecar > default
    (rec_path.parent / "recording.toml").write_text(
        "pixel_size_um = 3.0\nframe_interval_ms = 0.2\nnu = 0.4\nshear_modulus_mpa = 0.5\nsliding_direction = \"+x\"\n",
        encoding="utf-8")
    cfg = tmp_path / "other.toml"
    cfg.write_text("nu = 0.45\ncontact_area_mm2 = 20\n", encoding="utf-8")
    r = A.analyze(rec_path, v0_m_s=fm.V0, config=cfg, progress=False, source_label="flag")
    p = r.summary["parameters"]
    assert p["v0_m_s"]["source"] == "flag" and p["v0_m_s"]["value"] == fm.V0
    assert p["nu"]["source"] == "config" and p["nu"]["value"] == 0.45
    assert p["contact_area_m2"]["source"] == "config" and p["contact_area_m2"]["value"] == pytest.approx(20e-6)
    assert p["shear_modulus_pa"]["source"] == "sidecar" and p["shear_modulus_pa"]["value"] == pytest.approx(0.5e6)
    assert p["pixel_size_m"]["source"] == "sidecar" and p["pixel_size_m"]["value"] == pytest.approx(3e-6)
    assert p["sigma_r_over_g"]["source"] == "default" and p["sigma_r_over_g"]["value"] == 0.0
    assert p["sliding_direction"]["source"] == "sidecar"
    r2 = A.analyze(rec_path, nu=0.3, progress=False)
    assert r2.summary["parameters"]["nu"] == {**r2.summary["parameters"]["nu"], "value": 0.3, "source": "argument"}
    # V0 not given anywhere: the measured one is used
    assert r2.summary["v0"]["used_source"] == "texture drift" and r2.summary["v0"]["used_m_s"] == 0.49e-3


def test_force_trace_gives_tau_and_takes_precedence(rec_path, tmp_path):
    G, A_m2 = 0.6e6, 25e-6
    t = np.arange(-0.02, 0.04, 1e-4)
    # constant stress τ = 0.3 G over the stick phases
    csv = tmp_path / "force.csv"
    csv.write_text("time_s,force_n\n" + "".join(f"{a:.6f},{0.3 * G * A_m2:.9g}\n" for a in t), encoding="utf-8")
    r = _run(rec_path, shear_force=csv, shear_modulus_pa=G, contact_area_m2=A_m2)
    w = r.waves
    assert w["tau_r_over_g_force"].iloc[0] == pytest.approx(0.3)
    assert (w["tau_source"][w["tau_r_over_g_force"].notna()] == "force").all()
    for _, row in w.iterrows():
        if math.isfinite(row["tau_r_over_g_force"]):
            assert row["admissible"] == ("yes" if existence.is_admissible(row["v0_over_c"], row["tau_r_over_g_force"], nu=fm.NU, tip_zone=row["tip_zone_delta"]) else "no")
    assert "force_trace" in r.figures


def _const_force(path, tau_over_g, G=0.6e6, A_m2=25e-6):
    t = np.arange(-0.02, 0.04, 1e-4)
    path.write_text("time_s,force_n\n" + "".join(f"{a:.6f},{tau_over_g * G * A_m2:.9g}\n" for a in t),
                    encoding="utf-8")
    return path


def test_force_trace_from_recording_toml_and_precedence(rec_path, tmp_path):
    """shear_force_csv in the sidecar is used (relative to it) with its G and A; --config beats it, a flag beats both."""
    _const_force(rec_path.parent / "kistler.csv", 0.3)
    (rec_path.parent / "recording.toml").write_text(
        'shear_force_csv = "kistler.csv"\nshear_modulus_mpa = 0.6\ncontact_area_mm2 = 25\n', encoding="utf-8")
    r = _run(rec_path)
    p = r.summary["parameters"]
    assert p["shear_force"]["source"] == "sidecar" and p["shear_force"]["config_key"] == "shear_force_csv"
    assert p["shear_force"]["value"] == str((rec_path.parent / "kistler.csv").resolve())
    assert p["shear_modulus_pa"]["source"] == "sidecar" and p["contact_area_m2"]["source"] == "sidecar"
    assert r.waves["tau_r_over_g_force"].iloc[0] == pytest.approx(0.3)
    assert r.waves["tau_source"].iloc[0] == "force" and "force_trace" in r.figures
    # an explicit config file names another trace (relative to the config's folder)
    cfg_dir = tmp_path / "cfg"
    cfg_dir.mkdir()
    _const_force(cfg_dir / "other.csv", 0.5)
    (cfg_dir / "run.toml").write_text('shear_force_csv = "other.csv"\n', encoding="utf-8")
    r = _run(rec_path, config=cfg_dir / "run.toml")
    assert r.summary["parameters"]["shear_force"]["source"] == "config"
    assert r.summary["parameters"]["shear_modulus_pa"]["source"] == "sidecar"
    assert r.waves["tau_r_over_g_force"].iloc[0] == pytest.approx(0.5)
    # the argument (--shear-force) wins
    r = _run(rec_path, config=cfg_dir / "run.toml", shear_force=_const_force(tmp_path / "flag.csv", 0.7))
    assert r.summary["parameters"]["shear_force"]["source"] == "argument"
    assert r.waves["tau_r_over_g_force"].iloc[0] == pytest.approx(0.7)


def test_sidecar_naming_a_missing_force_file_is_a_config_error(rec_path):
    from pipeline.errors import ConfigError

    (rec_path.parent / "recording.toml").write_text('shear_force_csv = "gone.csv"\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="shear_force_csv.*gone.csv"):
        _run(rec_path)


def test_force_trace_needs_area_and_g(rec_path, tmp_path):
    csv = tmp_path / "force.csv"
    csv.write_text("0,1\n1,2\n", encoding="utf-8")
    with pytest.raises(ParameterError, match="contact_area_m2"):
        _run(rec_path, shear_force=csv, shear_modulus_pa=1e6)
    with pytest.raises(ParameterError, match="shear_modulus_pa"):
        _run(rec_path, shear_force=csv, contact_area_m2=1e-5)


@pytest.mark.parametrize("name,value", [("v0_m_s", 0.0), ("v0_m_s", -1e-3), ("v0_m_s", float("nan")),
                                        ("nu", 0.6), ("shear_modulus_pa", -1.0), ("pixel_size_m", 1.0),
                                        ("sigma_r_over_g", float("inf")), ("sliding_direction", "up")])
def test_bad_parameters_name_the_parameter(rec_path, name, value):
    with pytest.raises(ParameterError) as ei:
        _run(rec_path, **{name: value})
    assert ei.value.where == name


def _tree(folder: Path) -> dict:
    return {os.fspath(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_save_layout_reproducible_and_atomic(rec_path, tmp_path):
    r = _run(rec_path)
    out = tmp_path / "results" / "run1"
    r.save(out)
    files = set(_tree(out))
    assert {"waves.csv", "summary.json", "report.html", "figures/montage.png", "figures/spacetime.png",
            "figures/existence.png", "figures/slip_profiles.png"} <= files
    # no temporary folder left beside it
    assert [p.name for p in out.parent.iterdir()] == ["run1"]
    # waves.csv round-trips and is byte-identical on a second run
    df = pd.read_csv(out / "waves.csv")
    assert list(df.columns) == list(r.waves.columns)
    assert df["admissible"].tolist() == ["yes", "yes", "no"]
    r2 = _run(rec_path, workers=1)
    assert r2.waves_csv() == (out / "waves.csv").read_text(encoding="utf-8")
    s1 = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    s2 = json.loads(r2.summary_json())
    for s in (s1, s2):
        s.pop("run")
    assert s1 == s2
    # existing result without force: OutputError and nothing touched
    before = _tree(out)
    with pytest.raises(OutputError, match="--force"):
        r2.save(out)
    assert _tree(out) == before
    # with force: replaced by the complete new result
    r2.summary["theory"]["overall"] = "second run"
    r2.save(out, force=True)
    assert json.loads((out / "summary.json").read_text())["theory"]["overall"] == "second run"
    assert [p.name for p in out.parent.iterdir()] == ["run1"]


def test_failure_while_saving_leaves_previous_result(rec_path, tmp_path, monkeypatch):
    r = _run(rec_path)
    out = tmp_path / "res"
    r.save(out)
    before = _tree(out)

    def boom(*a, **k):
        raise RuntimeError("disk full (simulated)")

    monkeypatch.setattr(type(r), "render_pngs", boom)
    with pytest.raises(RuntimeError):
        r.save(out, force=True)
    assert _tree(out) == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith("res")] == ["res"]
    monkeypatch.setattr(type(r), "render_pngs", boom)
    with pytest.raises(RuntimeError):
        r.save(tmp_path / "fresh")
    assert not (tmp_path / "fresh").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("fresh")]


def test_figures_are_lazy_and_named(rec_path):
    r = _run(rec_path)
    assert list(r.figures) == ["montage", "spacetime", "existence", "slip_profiles"]
    assert r.figures.made() == []
    fig = r.figures["existence"]
    assert fig.axes and r.figures.made() == ["existence"]
    with pytest.raises(KeyError):
        r.figures["force_trace"]


def test_save_does_not_hold_the_figures_it_draws(rec_path, tmp_path):
    """Figures made only for their PNG are dropped after it (memory of the save); one the
    user asked for stays; the PNGs are all written and each figure can be made again."""
    r = _run(rec_path)
    kept = r.figures["existence"]
    out = r.save(tmp_path / "res")
    assert r.figures.made() == ["existence"] and r.figures["existence"] is kept
    assert sorted(p.stem for p in (out / "figures").iterdir()) == sorted(r.figures)
    assert r.figures["spacetime"].axes                    # made again on request


def test_package_level_api(rec_path):
    """``from pipeline import analyze`` works although the name is also the submodule's."""
    import pipeline
    from pipeline import Result, analyze

    r = analyze(rec_path, pixel_size_m=fm.PX, frame_interval_s=fm.DT, v0_m_s=fm.V0, progress=False)
    assert isinstance(r, Result) and isinstance(pipeline.analyze(rec_path, progress=False,
                                                                 pixel_size_m=fm.PX, frame_interval_s=fm.DT), Result)
    assert r.summary["parameters"]["nu"] == {**r.summary["parameters"]["nu"], "value": 0.46, "source": "default"}


def test_figures_drawn_on_workers_are_the_bytes_of_a_serial_drawing(rec_path):
    """render_pngs on two forked workers gives, figure by figure, the PNG bytes of
    drawing them one after the other here (compared with workers=1)."""
    from pipeline.parallel import processes_available

    assert processes_available(), "this Linux test machine can fork"
    r = _run(rec_path)
    kept = r.figures["spacetime"]          # one figure the user holds: drawn from its copy
    on_workers = r.render_pngs(workers=2)
    serial = r.render_pngs(workers=1, reuse=False)
    assert list(on_workers) == list(serial) == list(r.figures)
    for name in serial:
        assert on_workers[name] == serial[name], name
    assert r.figures["spacetime"] is kept
