"""Files for other tools (pipeline.exports): Fiji-calibrated TIFFs, bands/tracks/slip CSVs.

The TIFFs are read back with tifffile and their ImageJ calibration checked two
ways: the TIFF resolution tags (what Fiji turns into pixel width/height) and
the ImageJ description text parsed by hand. tracks.csv is checked against
trackpy's column contract (trackpy is not a dependency: ``trackpy.link`` needs
numeric ``x, y`` and an integer ``frame``; its output adds ``particle``, one
row per particle and frame) and round-tripped through pandas.
"""
import io

import numpy as np
import pandas as pd
import pytest
import tifffile

import _fake_measurement as fm

import pipeline.job as A
from pipeline import exports as E


def _imagej_description(tif: tifffile.TiffFile) -> dict:
    text = tif.pages[0].tags["ImageDescription"].value
    return dict(line.split("=", 1) for line in text.splitlines() if "=" in line)


def test_spacetime_tiff_carries_the_imagej_scale():
    rng = np.random.default_rng(0)
    img = rng.random((37, 53)).astype(np.float16)     # a compact diagram: float16 cast to float32
    data = E.spacetime_tiff(img, pixel_size_m=2.8e-6, frame_interval_s=0.2e-3, label="P1 intensity")
    with tifffile.TiffFile(io.BytesIO(data)) as tif:
        assert tif.is_imagej
        page = tif.pages[0]
        back = page.asarray()
        xr, yr = page.tags["XResolution"].value, page.tags["YResolution"].value
        desc = _imagej_description(tif)
    assert back.dtype == np.float32 and back.shape == (37, 53)
    np.testing.assert_array_equal(back, img.astype(np.float32))      # float16 -> float32 is exact
    # Fiji: pixel width = 1 / XResolution in `unit`, pixel height = 1 / YResolution in `yunit`;
    # the rational tags are exact to ~1e-7 (tifffile limits the denominator)
    assert xr[1] / xr[0] == pytest.approx(2.8, rel=1e-6)
    assert yr[1] / yr[0] == pytest.approx(0.2, rel=1e-6)
    assert desc["unit"] == "um" and desc["yunit"] == "ms"
    assert float(desc["min"]) == pytest.approx(float(img.min())) and float(desc["max"]) == pytest.approx(float(img.max()))


def test_spacetime_tiff_refuses_a_bad_calibration():
    with pytest.raises(ValueError, match="positive"):
        E.spacetime_tiff(np.zeros((2, 2)), pixel_size_m=0.0, frame_interval_s=1e-3)
    with pytest.raises(ValueError, match="2-D"):
        E.spacetime_tiff(np.zeros((2, 2, 2)), pixel_size_m=1e-6, frame_interval_s=1e-3)


def _tracks():
    # two particles seen in 3 and 2 frames, of two waves, in a shuffled order
    return pd.DataFrame({"wave_id": [1, 0, 0, 1, 0], "track_id": [5, 2, 2, 5, 2], "frame": [8, 3, 1, 7, 2],
                         "x_px": [40.5, 12.25, 10.0, 38.0, 11.0], "y_px": [7.0, 20.0, 20.5, 7.25, 20.0]})


def test_tracks_csv_follows_trackpys_column_contract_and_round_trips():
    times = np.arange(10) * 0.2e-3 + 0.01
    text = E.tracks_csv(_tracks(), pixel_size_m=2.8e-6, frame_times_s=times)
    df = pd.read_csv(io.StringIO(text))
    assert tuple(df.columns) == E.TRACKS_COLUMNS
    assert tuple(df.columns[:4]) == ("particle", "frame", "x", "y")     # trackpy's linked form
    assert pd.api.types.is_integer_dtype(df["frame"]) and pd.api.types.is_integer_dtype(df["particle"])
    assert all(pd.api.types.is_float_dtype(df[c]) for c in ("x", "y", "x_um", "y_um", "t_s"))
    assert not df.duplicated(["particle", "frame"]).any()               # one row per particle and frame
    assert (df.groupby("particle")["frame"].apply(lambda f: f.is_monotonic_increasing)).all()
    # the input's values, found again by (particle, frame) (an independent lookup)
    src = _tracks().set_index(["track_id", "frame"])
    for r in df.itertuples():
        s = src.loc[(r.particle, r.frame)]
        assert (r.x, r.y, r.wave_id) == (s.x_px, s.y_px, s.wave_id)      # written with 9 digits: exact here
        # µm and s from the calibration (9 significant digits in the file)
        assert r.x_um == pytest.approx(s.x_px * 2.8, rel=1e-8) and r.y_um == pytest.approx(s.y_px * 2.8, rel=1e-8)
        assert r.t_s == pytest.approx(0.01 + r.frame * 0.2e-3, rel=1e-8)
    with pytest.raises(ValueError, match="outside"):
        E.tracks_csv(_tracks(), pixel_size_m=2.8e-6, frame_times_s=times[:5])


def test_bands_csv_in_si_with_the_frame_range():
    bands = pd.DataFrame({"wave_id": [0, 0, 1], "line": ["centre", "P1", "centre"], "v_px_s": [1.0e4, 1.02e4, -3.0e3],
                          "x0_px": [100.0, 99.0, 50.0], "t_ref_s": [0.01, 0.01, 0.03], "se_v_px_s": [20.0, 30.0, 5.0],
                          "t_first_s": [0.005, 0.005, 0.025], "t_last_s": [0.015, 0.015, 0.04], "n": [50, 49, 75]})
    waves = pd.DataFrame({"wave_id": [0, 1], "frame_first": [25, 125], "frame_last": [75, 200]})
    df = pd.read_csv(io.StringIO(E.bands_csv(bands, waves, pixel_size_m=2e-6)))
    assert tuple(df.columns) == E.BANDS_COLUMNS
    assert df["frame_first"].tolist() == [25, 25, 125] and df["frame_last"].tolist() == [75, 75, 200]
    # wave 0 centre by hand: x(0.005 s) = 100 px + 1e4 px/s * (-0.005 s) = 50 px = 1e-4 m
    assert df.loc[0, "x_first_m"] == pytest.approx(1e-4, rel=1e-8)
    assert df.loc[0, "x_last_m"] == pytest.approx(3e-4, rel=1e-8)
    assert df.loc[2, "v_m_s"] == pytest.approx(-6e-3, rel=1e-8) and df.loc[2, "v_stderr_m_s"] == pytest.approx(1e-5)


def test_slip_profiles_csv_is_along_the_image_axis():
    prof = {0: pd.DataFrame({"t_s": [0.0, 0.1], "x_m": [1e-4, 1e-4], "ux_m": [0.0, 4e-5],
                             "method": ["texture", "texture"], "frame": [1, 2]}),
            3: pd.DataFrame({"t_s": [0.2], "x_m": [2e-4], "ux_m": [3e-5]}),      # no method/frame columns
            4: pd.DataFrame(columns=["t_s", "x_m", "ux_m"])}
    plus = pd.read_csv(io.StringIO(E.slip_profiles_csv(prof, sliding_sign=+1)))
    minus = pd.read_csv(io.StringIO(E.slip_profiles_csv(prof, sliding_sign=-1)))
    assert tuple(plus.columns) == E.SLIP_COLUMNS and len(plus) == 3
    assert plus["wave_id"].tolist() == [0, 0, 3] and plus["method"].tolist() == ["texture"] * 3
    # the measurement's u_x is along V0: with V0 towards −x it is minus the image-axis displacement
    np.testing.assert_array_equal(minus["ux_m"].to_numpy(), -plus["ux_m"].to_numpy())
    np.testing.assert_array_equal(minus["x_m"].to_numpy(), plus["x_m"].to_numpy())


def _real_bands(waves):
    rows = []
    for w in waves.itertuples():
        for line in ("centre", "P1", "P2", "P3"):
            rows.append(dict(wave_id=w.wave_id, line=line, v_px_s=w.c_m_s / fm.PX, x0_px=48.0, t_ref_s=w.t_center_s,
                             se_v_px_s=w.c_stderr_m_s / fm.PX, t_first_s=w.t_first_s, t_last_s=w.t_last_s, n=30))
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    root = tmp_path_factory.mktemp("exp")
    rec = root / "rec.tif"
    tifffile.imwrite(rec, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))

    def measure(r, **kw):
        m = fm.make()
        m.bands = _real_bands(m.waves)
        m.tracks = m.tracks.assign(wave_id=0)
        return m

    mp = pytest.MonkeyPatch()
    mp.setattr(A, "_measure_recording", measure)
    try:
        res = A.analyze(rec, pixel_size_m=fm.PX, frame_interval_s=fm.DT, v0_m_s=fm.V0, nu=fm.NU, progress=False)
        plain = res.save(root / "plain")
        commented = res.save(root / "commented", csv_comment=True)
    finally:
        mp.undo()
    return res, plain, commented


def test_save_writes_every_export(saved):
    res, out, _ = saved
    for name in ("P1", "P2", "P3"):
        for suffix in ("", "_detached"):
            with tifffile.TiffFile(out / "spacetime" / f"{name}{suffix}.tif") as tif:
                xr, yr = tif.pages[0].tags["XResolution"].value, tif.pages[0].tags["YResolution"].value
                assert tif.pages[0].shape == (20, 96)
                assert xr[1] / xr[0] == pytest.approx(fm.PX * 1e6, rel=1e-6)
                assert yr[1] / yr[0] == pytest.approx(fm.DT * 1e3, rel=1e-6)
    bands = pd.read_csv(out / "bands.csv")
    assert len(bands) == 4 * len(res.waves)
    tracks = pd.read_csv(out / "tracks.csv")
    assert len(tracks) == len(res.measurement.tracks) and tracks["t_s"].iloc[-1] == pytest.approx(19 * fm.DT)
    slip = pd.read_csv(out / "slip_profiles.csv")
    assert len(slip) == sum(len(p) for p in res.measurement.slip_profiles.values())
    import json

    assert json.loads((out / "summary.json").read_text())["format_version"] == E.FORMAT_VERSION


def test_csv_comment_is_optional_and_waves_csv_never_has_it(saved):
    _res, plain, commented = saved
    assert (plain / "waves.csv").read_bytes() == (commented / "waves.csv").read_bytes()
    assert not (plain / "waves.csv").read_text().startswith("#")
    for name in ("bands.csv", "tracks.csv", "slip_profiles.csv"):
        a, b = (plain / name).read_text(), (commented / name).read_text()
        assert not a.startswith("#")
        first, rest = b.split("\n", 1)
        assert first.startswith("# detwave ") and E.FORMAT_VERSION in first and rest == a
        pd.testing.assert_frame_equal(pd.read_csv(plain / name), pd.read_csv(commented / name, comment="#"))


# ----------------------------------------------------------------------------- figure formats
def test_default_save_writes_the_same_pngs_as_before(saved):
    """By default figures/ holds exactly the report's PNGs (what save wrote before the option)."""
    res, out, _ = saved
    pngs = res.render_pngs()
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(f"{n}.png" for n in pngs)
    for name, data in pngs.items():
        assert (out / "figures" / f"{name}.png").read_bytes() == data


@pytest.fixture(scope="module")
def vector(saved, tmp_path_factory):
    res = saved[0]
    root = tmp_path_factory.mktemp("vec")
    a = res.save(root / "a", figure_formats="png,svg,pdf", dpi=200)
    b = res.save(root / "b", figure_formats=("svg", "pdf"), dpi=200)   # same dpi: images inside alike
    return res, a, b


def test_svg_and_pdf_are_vector_files_without_a_date(vector):
    import xml.etree.ElementTree as ET

    res, a, b = vector
    for name in res.figures:
        svg = (a / "figures" / f"{name}.svg").read_bytes()
        assert ET.fromstring(svg).tag.endswith("svg")                 # well-formed XML, an <svg> root
        pdf = (a / "figures" / f"{name}.pdf").read_bytes()
        assert pdf.startswith(b"%PDF-") and b"/CreationDate" not in pdf
        # same content, same bytes: no date, no random ids (two saves compared)
        assert (b / "figures" / f"{name}.svg").read_bytes() == svg
        assert (b / "figures" / f"{name}.pdf").read_bytes() == pdf
    assert not list((b / "figures").glob("*.png"))                     # png not asked for
    # the report still embeds its PNGs
    assert (b / "report.html").read_text().count("data:image/png;base64,") == len(res.figures)


def test_dpi_scales_the_png(vector):
    from PIL import Image

    res, a, _ = vector
    for name, data in res.render_pngs().items():
        w0, h0 = Image.open(io.BytesIO(data)).size
        w1, h1 = Image.open(a / "figures" / f"{name}.png").size
        # 200 dpi against the default 100: twice the pixels, ±1 for the rounding of the canvas
        assert abs(w1 - 2 * w0) <= 1 and abs(h1 - 2 * h0) <= 1


@pytest.mark.parametrize("formats, dpi, where", [("gif", None, "--figure-format"), ("", None, "--figure-format"),
                                                 ("png", 5, "--dpi"), ("png", "x", "--dpi"), ("png", 150.5, "--dpi")])
def test_bad_figure_options_are_one_line_errors(tmp_path, capsys, formats, dpi, where):
    from pipeline.cli import main

    argv = ["analyze", str(tmp_path / "missing.tif"), "--out", str(tmp_path / "o"), "--figure-format", formats]
    if dpi is not None:
        argv += ["--dpi", str(dpi)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"detwave: error: {where}: ")
    assert not (tmp_path / "o").exists()
