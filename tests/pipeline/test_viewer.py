"""``pipeline.viewer`` and ``detwave view``: the layers napari is given, and napari taking them.

The layer-building tests need no napari and always run; each compares a layer
with something independent of the code that built it: the recording's file read
by tifffile, the space–time diagram the analysis streamed (for the recomputed
masks), the synthetic sample's true strip (for the lines), bands.csv's own
x_ref/v/t_ref columns (for the band segments), the CSV writer (for the points).
The napari tests run where the [viewer] extra is installed and are skipped,
saying so, where it is not.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tifffile

pytest.importorskip("dask.array", reason="the viewer reads lazily with dask (the [viewer] or [test] extra)")

import pipeline  # noqa: E402
from pipeline.cli import main as cli_main  # noqa: E402
from pipeline.errors import DetwaveWarning, OutputError, RecordingError  # noqa: E402
from pipeline.exports import tracks_csv  # noqa: E402
from pipeline.masks import Channel  # noqa: E402
from pipeline.viewer import (  # noqa: E402
    INSTALL_HINT, add_layers, lines_layer, read_result, split_layers, tracks_layer, view_layers,
)

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_data" / "plus_wave"


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """plus_wave analysed once (the same job as ``detwave analyze``)."""
    out = tmp_path_factory.mktemp("viewer") / "plus_wave"
    pipeline.analyze(SAMPLE, workers=1, progress=False).save(out)
    return out


@pytest.fixture(scope="module")
def layers(result):
    return view_layers(result)


def _by_name(layers):
    return {kw["name"]: (data, kw, kind) for data, kw, kind in layers}


def test_layers_in_order_with_their_kinds(layers):
    names = [(kw["name"], kind) for _, kw, kind in layers]
    assert names[:4] == [("recording", "image"), ("detached zone", "labels"), ("lines", "shapes"),
                         ("particles (0 tracked)", "points")]
    main, diagrams = split_layers(layers)
    assert [kw["name"] for _, kw, _ in main] == [n for n, _ in names[:4]]
    diagram_names = [kw["name"] for _, kw, _ in diagrams]
    assert diagram_names[:2] == ["P1", "P1 detached"] and "channel detached" in diagram_names
    assert {"P1 bands", "P2 bands", "P3 bands"} <= set(diagram_names)


def test_recording_layer_is_lazy_and_the_file_s_pixels(layers):
    data, kw, _ = _by_name(layers)["recording"]
    truth = tifffile.imread(SAMPLE / "plus_wave.tif")
    assert data.chunks[0] == (1,) * truth.shape[0]           # one frame per chunk: napari reads one
    np.testing.assert_array_equal(data[57].compute(), truth[57])   # integers: exact
    # world units: ms per frame and µm per pixel from the analysis's calibration (0.2 ms, 2.8 µm)
    np.testing.assert_allclose(kw["scale"], (0.2, 2.8, 2.8), rtol=1e-12)


def test_recomputed_masks_agree_with_the_streamed_detached_diagram(result, layers):
    data, _, _ = _by_name(layers)["detached zone"]
    _, lines_kw, _ = _by_name(layers)["lines"]
    lines_data = _by_name(layers)["lines"][0]
    p2 = lines_data[lines_kw["features"]["line"].index("P2")]
    diagram = tifffile.imread(result / "spacetime" / "P2_detached.tif")   # the analysis's own pass
    cols = np.arange(diagram.shape[1])
    centre_rows = np.rint(np.interp(cols, p2[:, 1], p2[:, 0])).astype(int)
    checked = 0
    for frame in (20, 45, 60, 120):
        mask = data[frame].compute()
        on_line = mask[centre_rows, cols]
        # where the whole line width is detached (or none of it), its centre pixel is too
        full, none = diagram[frame] >= 0.999, diagram[frame] <= 0.001
        assert on_line[full].all() and not on_line[none].any()
        checked += full.sum()
    assert checked > 50, "no frame of the sample crossed by a wave on P2"


def test_lines_follow_the_true_strip(layers):
    data, kw, _ = _by_name(layers)["lines"]
    names = kw["features"]["line"]
    assert names == ["P1", "P2", "P3", "edge top", "edge bottom"]
    truth = json.loads((SAMPLE / "truth.json").read_text())["strip"]
    cols = np.arange(len(truth["centre_row_by_column"]))
    bow = truth["bow_px"]
    for name, key, mean_tol in (("P2", "centre_row_by_column", 0.25), ("edge top", "top_row_by_column", 0.5),
                                ("edge bottom", "bottom_row_by_column", 0.5)):
        seg = data[names.index(name)]
        off = np.interp(cols, seg[:, 1], seg[:, 0]) - np.asarray(truth[key])
        # the true strip is bowed (bow_px = 2) and its edges blurred; the analysis fits straight
        # edges: on average on the true line (the edges, found at another level of the blurred
        # profile, within half a pixel), nowhere farther than the bow plus half a pixel
        assert abs(off.mean()) < mean_tol, name
        assert np.abs(off).max() < bow + 0.5, name
    assert kw["scale"] == pytest.approx((2.8, 2.8))


def test_line_fractions_on_a_tilted_strip():
    ch = Channel(top_a=10.0, top_b=0.05, bottom_a=30.0, bottom_b=0.05, width=201, height=60)
    data, kw, kind = lines_layer(ch, (0.25, 0.5, 0.75), scale=(1.0, 1.0))
    # closed form: row = top + f (bottom - top) at both ends; the lines keep the strip's tilt
    for shape, f in zip(data, (0.25, 0.5, 0.75)):
        np.testing.assert_allclose(shape[:, 0], [10 + 20 * f, 20 + 20 * f], atol=1e-12)
        np.testing.assert_allclose(shape[:, 1], [0.0, 200.0])
    assert kind == "shapes" and kw["shape_type"] == "line"


def test_particles_from_the_tracks_csv_writer(tmp_path):
    tracks = pd.DataFrame({"wave_id": [0, 0, 1], "track_id": [4, 4, 9], "frame": [3, 4, 7],
                           "x_px": [10.25, 12.5, 80.0], "y_px": [30.0, 30.5, 22.0]})
    path = tmp_path / "tracks.csv"
    path.write_text(tracks_csv(tracks, pixel_size_m=2.8e-6, frame_times_s=np.arange(10) * 2e-4, comment=True))
    data, kw, kind = tracks_layer(pd.read_csv(path, comment="#"), scale=(0.2, 2.8, 2.8))
    assert kind == "points" and kw["name"] == "particles (2 tracked)"
    # each point at (frame, y, x) in pixels, as the writer was given them
    np.testing.assert_allclose(data, tracks[["frame", "y_px", "x_px"]].to_numpy(float), rtol=1e-9)
    np.testing.assert_array_equal(kw["features"]["particle"], [4, 4, 9])


def test_tracks_without_trackpy_columns_are_refused():
    with pytest.raises(ValueError, match="particle"):
        tracks_layer(pd.DataFrame({"frame": [1], "x": [1.0], "y": [1.0]}), scale=(1, 1, 1))


def test_diagrams_are_the_exported_tiffs_and_bands_their_fits(result, layers):
    by = _by_name(layers)
    for name in ("P1", "P2 detached", "channel"):
        stem = name.replace(" detached", "_detached")
        np.testing.assert_array_equal(np.asarray(by[name][0]), tifffile.imread(result / "spacetime" / f"{stem}.tif"))
    assert by["P1"][1]["translate"] == (0.0, 0.0) and by["P2"][1]["translate"][1] > 256
    assert by["P2 detached"][1]["translate"] == by["P2"][1]["translate"]
    bands = pd.read_csv(result / "bands.csv")
    segs, kw, _ = by["P2 bands"]
    p2 = bands[bands.line == "P2"].reset_index(drop=True)
    assert len(segs) == len(p2) == 2
    dt = 2e-4                                    # the sample's frame interval (recording.toml)
    for seg, row in zip(segs, p2.itertuples()):
        # independent: the fit x(t) = x_ref + v (t - t_ref) in pixels, at the band's two ends;
        # the CSV keeps 9 significant digits: agreement to 1e-5 px
        for (r, x), t in zip(seg, (row.t_first_s, row.t_last_s)):
            assert r == pytest.approx(t / dt, abs=1e-6)
            assert x == pytest.approx(row.x_ref_px + row.v_px_s * (t - row.t_ref_s), abs=1e-5)
    assert kw["translate"] == by["P2"][1]["translate"]


def test_not_a_result_folder(tmp_path):
    with pytest.raises(OutputError, match="not a folder"):
        read_result(tmp_path / "missing")
    (tmp_path / "summary.json").write_text("{}")
    with pytest.raises(OutputError, match="not a detwave result"):
        read_result(tmp_path)


def test_recording_gone_moved_or_another(result, tmp_path):
    moved = tmp_path / "moved"
    shutil.copytree(result, moved)
    summary = json.loads((result / "summary.json").read_text())
    summary["provenance"]["input"]["path"] = str(tmp_path / "gone.tif")
    # the marker holds the summary's digest: rewrite both as a moved result would have them
    (moved / "summary.json").write_text(json.dumps(summary))
    from pipeline.atomic import write_result_marker

    write_result_marker(moved)
    with pytest.raises(RecordingError, match="--recording"):
        view_layers(moved)
    names = [kw["name"] for _, kw, _ in view_layers(moved, recording=SAMPLE / "plus_wave.tif", masks=False)]
    assert "detached zone" not in names and names[0] == "recording"
    with pytest.raises(RecordingError, match="118 frames.*--recording"):
        view_layers(result, recording=ROOT / "sample_data" / "minus_wave")


def test_another_recording_of_the_same_shape_is_named_in_a_warning(result, tmp_path):
    flipped = tmp_path / "flipped.tif"
    tifffile.imwrite(flipped, tifffile.imread(SAMPLE / "plus_wave.tif")[:, ::-1])   # the strip tilts the other way
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        view_layers(result, recording=flipped, masks=False)
    ours = [str(w.message) for w in got if issubclass(w.category, DetwaveWarning)]
    assert len(ours) == 1 and "--recording" in ours[0] and "not the analysed one" in ours[0]


def test_the_analysed_recording_gives_no_warning(result):
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        view_layers(result, masks=False)
    assert not [w for w in got if issubclass(w.category, DetwaveWarning)]


def test_cli_without_napari_says_to_install_the_extra(result, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "napari", None)       # import napari -> ImportError
    assert cli_main(["view", str(result)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("detwave: error: ") and "install detwave[viewer]" in err
    assert INSTALL_HINT in err


def _fake_napari(monkeypatch, calls):
    """A stand-in napari module: the CLI's wiring is tested without Qt."""
    import types

    fake = types.ModuleType("napari")
    fake.run = lambda: calls.append("run")
    monkeypatch.setitem(sys.modules, "napari", fake)
    monkeypatch.setitem(sys.modules, "napari.qt", types.ModuleType("napari.qt"))
    monkeypatch.setattr("pipeline.viewer.open_viewer",
                        lambda result, **kw: calls.append((result, kw)) or (None, None))


def test_cli_opens_the_viewer_with_its_options(monkeypatch, tmp_path):
    calls: list = []
    _fake_napari(monkeypatch, calls)
    monkeypatch.setenv("DISPLAY", ":99")
    assert cli_main(["view", "res", "--recording", str(tmp_path / "r.tif"), "--no-masks"]) == 0
    assert calls == [("res", {"recording": str(tmp_path / "r.tif"), "masks": False, "show": True}), "run"]


def test_cli_without_a_display_says_so_in_one_line(monkeypatch, capsys):
    calls: list = []
    _fake_napari(monkeypatch, calls)
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert cli_main(["view", "res"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no display" in err and calls == []


def test_cli_help_lists_view(capsys):
    with pytest.raises(SystemExit) as exc:
        cli_main(["view", "--help"])
    assert exc.value.code == 0 and "--recording" in capsys.readouterr().out


# ---------------------------------------------------------------------------- with napari
def test_napari_takes_every_layer(layers, monkeypatch):
    napari = pytest.importorskip("napari", reason="napari is not installed (pip install 'detwave[viewer]')")
    from napari.components import ViewerModel

    from pipeline.io.recording import Recording

    read: list[int] = []
    rows = Recording.rows

    def counting_rows(self, *args, **kwargs):
        out = rows(self, *args, **kwargs)
        read.append(out.shape[0])
        return out

    monkeypatch.setattr(Recording, "rows", counting_rows)
    main, diagrams = split_layers(layers)
    model = ViewerModel()
    made = add_layers(model, main)
    # napari reads the frame it shows (for the image and for the labels), not the recording
    assert 1 <= sum(read) <= 4
    assert [type(m).__name__ for m in made] == ["Image", "Labels", "Shapes", "Points"]
    assert [m.ndim for m in made] == [3, 3, 2, 3]        # the lines are 2-D: shown on every frame
    assert model.dims.ndim == 3 and model.dims.nsteps[0] == 200
    np.testing.assert_allclose(made[0].scale, (0.2, 2.8, 2.8))
    second = ViewerModel()
    made2 = add_layers(second, diagrams)
    assert all(m.ndim == 2 for m in made2) and not made2[1].visible     # detached fractions start hidden
    assert napari.__version__


def test_napari_qt_viewer_offscreen(result):
    pytest.importorskip("napari", reason="napari is not installed (pip install 'detwave[viewer]')")
    if not os.environ.get("DISPLAY"):
        pytest.skip("napari's canvas needs an OpenGL context, which offscreen Qt gets only from an X "
                    "display here: run under xvfb-run")
    code = ("import sys; from pipeline.viewer import open_viewer\n"
            "main, diagrams = open_viewer(sys.argv[1], show=False)\n"
            "print([l.name for l in main.layers], len(diagrams.layers))\n"
            "main.close(); diagrams.close()\n")
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", PYTHONPATH=os.pathsep.join(sys.path))
    run = subprocess.run([sys.executable, "-c", code, str(result)], capture_output=True, text=True, env=env,
                         timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "['recording', 'detached zone', 'lines', 'particles (0 tracked)'] 11" in run.stdout
