"""detwave batch on a real dask.distributed LocalCluster (2 worker processes, loopback only).

Several tiny synthetic recordings (pipeline.synth, 160 x 48 px x 60 frames)
plus two broken ones (a text file named .tif, a truncated TIFF) go through
``run_batch`` and ``detwave batch --scheduler <address>``. Every output is
checked against an independent source: each recording's own result folder
(``waves.csv``), a direct in-process ``pipeline.analyze`` of the same file,
and the known list of inputs.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

distributed = pytest.importorskip("distributed")  # the 'dask' extra (part of 'test')

from pipeline import synth  # noqa: E402
from pipeline.batch import SUMMARY_NAME, WAVES_NAME, recording_names, run_batch  # noqa: E402
from pipeline.cli import main  # noqa: E402

PIXEL_SIZE_M = 2.8e-6
FRAME_INTERVAL_S = 2e-4
SMALL = dict(width=160, height=48, n_frames=60, pixel_size_m=PIXEL_SIZE_M,
             frame_interval_s=FRAME_INTERVAL_S)


@pytest.fixture(scope="module")
def cluster():
    """A real LocalCluster: 2 worker processes, 1 thread each, loopback only, no dashboard."""
    lc = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    client = distributed.Client(lc)
    yield lc, client
    client.close()
    lc.close()


def _write(cfg, folder: Path, name: str) -> Path:
    """One synthetic multi-page TIFF by SYNTH's writer, in its own folder (with its sidecar)."""
    synth.write(cfg, folder / name, fmt="tiff", prefix=name)
    return folder / name / f"{name}.tif"


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """(good paths, broken paths, all paths in batch order)."""
    d = tmp_path_factory.mktemp("recs")
    plus = _write(synth.SynthConfig(**SMALL, n_waves=1, wave_branch="+", seed=1), d, "plus")
    minus = _write(synth.SynthConfig(**SMALL, n_waves=1, wave_branch="-", seed=2), d, "minus")
    quiet = _write(synth.SynthConfig(**SMALL, n_waves=0, seed=3), d, "quiet")
    (d / "broken").mkdir()
    text = d / "broken" / "notes.tif"
    text.write_text("this is not a TIFF file\n")
    truncated = d / "broken" / "cut.tif"
    data = plus.read_bytes()
    truncated.write_bytes(data[: len(data) // 3])  # header intact, pixel data missing
    good = [plus, minus, quiet]
    bad = [text, truncated]
    order = [plus, text, minus, truncated, quiet]  # failures between successes
    return good, bad, order


def _check_outputs(out: Path, good, bad, order, table: pd.DataFrame | None, address: str):
    names = recording_names(order)
    name_of = dict(zip(map(str, order), names))

    # per-recording folders: exactly the good ones, each a complete analyze result
    for p in good:
        folder = out / name_of[str(p)]
        for f in ("waves.csv", "summary.json", "report.html"):
            assert (folder / f).is_file(), folder / f
    for p in bad:
        assert not (out / name_of[str(p)]).exists()
    assert not list(out.glob(".*tmp*")), "temporary files left behind"

    # all_waves.csv = the concatenation of every good recording's own waves.csv
    all_waves = pd.read_csv(out / WAVES_NAME)
    assert all_waves.columns[0] == "recording"
    per = {name_of[str(p)]: pd.read_csv(out / name_of[str(p)] / "waves.csv") for p in good}
    assert len(all_waves) == sum(len(w) for w in per.values())
    assert len(all_waves) >= 1  # else the concatenation checks below check nothing
    counts = all_waves["recording"].value_counts().to_dict()
    for name, w in per.items():
        assert counts.get(name, 0) == len(w)
        mine = all_waves[all_waves["recording"] == name].drop(columns="recording").reset_index(drop=True)
        if len(w):
            pd.testing.assert_frame_equal(mine[list(w.columns)], w, check_dtype=False)
    assert set(all_waves["recording"]) <= {name_of[str(p)] for p in good}

    # batch_summary.json
    summary = json.loads((out / SUMMARY_NAME).read_text())
    recs = summary["recordings"]
    assert [r["recording"] for r in recs] == names  # input order
    assert [r["path"] for r in recs] == [os.path.abspath(p) for p in order]
    for r in recs:
        p = Path(r["path"])
        if p in bad:
            assert r["status"] == "failed"
            assert r["error_type"] == "RecordingError"
            assert str(p) in r["error"] and "\n" not in r["error"]
            assert r["n_waves"] is None and r["out_dir"] is None
        else:
            assert r["status"] == "ok" and r["error"] is None and r["error_type"] is None
            assert r["n_waves"] == len(per[r["recording"]])
            assert r["out_dir"] == str(out / r["recording"])
            assert r["analyze_s"] > 0 and r["task_s"] >= r["analyze_s"]
            # the folder's own summary agrees on the number of waves
            own = json.loads((out / r["recording"] / "summary.json").read_text())
            assert own["counts"]["n_waves"] == r["n_waves"]
    tot = summary["totals"]
    assert (tot["n_recordings"], tot["n_ok"], tot["n_failed"]) == (len(order), len(good), len(bad))
    assert tot["n_waves"] == len(all_waves)
    prov = summary["provenance"]
    assert prov["scheduler_address"] == address
    assert prov["n_workers"] == 2
    assert prov["analyze_kwargs"]["pixel_size_m"] == pytest.approx(PIXEL_SIZE_M)
    assert prov["versions"]["detwave"]

    if table is not None:
        assert list(table["recording"]) == names
        assert list(table["status"]) == [r["status"] for r in recs]
        assert [None if pd.isna(x) else int(x) for x in table["n_waves"]] == [r["n_waves"] for r in recs]
    return summary, all_waves


def test_run_batch_on_local_cluster(cluster, recordings, tmp_path):
    lc, client = cluster
    good, bad, order = recordings
    out = tmp_path / "results"
    table = run_batch(order, out, scheduler=lc.scheduler_address, progress=False,
                      pixel_size_m=PIXEL_SIZE_M, frame_interval_s=FRAME_INTERVAL_S)
    _, all_waves = _check_outputs(out, good, bad, order, table, lc.scheduler_address)

    # the batch passes the options through: one recording analysed directly, in
    # this process, gives the same waves
    from pipeline.analysis import analyze

    direct = analyze(good[0], pixel_size_m=PIXEL_SIZE_M, frame_interval_s=FRAME_INTERVAL_S,
                     workers=1, progress=False).waves
    mine = all_waves[all_waves["recording"] == "plus"].reset_index(drop=True)
    assert len(mine) == len(direct)
    for col in ("c_m_s", "dx_um", "branch"):
        if col in direct.columns and len(direct):
            a, b = mine[col].to_numpy(), direct[col].to_numpy()
            if a.dtype.kind == "f" or b.dtype.kind == "f":
                np.testing.assert_allclose(a.astype(float), b.astype(float), rtol=1e-6)
            else:
                assert list(a) == list(b)

    # the worker plugin capped OpenCV's threads on every worker
    import cv2

    assert set(client.run(cv2.getNumThreads).values()) == {1}

    # results exist now: a second run without force is refused before anything starts
    from pipeline.errors import OutputError

    with pytest.raises(OutputError):
        run_batch(order, out, scheduler=lc.scheduler_address, progress=False)


def test_cli_batch_with_scheduler_address(cluster, recordings, tmp_path, capsys):
    lc, _ = cluster
    good, bad, order = recordings
    out = tmp_path / "cli"
    status = main(["batch", *map(str, order), "--out", str(out), "--scheduler", lc.scheduler_address,
                   "--pixel-size-um", str(PIXEL_SIZE_M * 1e6),
                   "--frame-interval-ms", str(FRAME_INTERVAL_S * 1e3), "--quiet"])
    captured = capsys.readouterr()
    assert status == 1  # some recordings failed, the others were written
    _check_outputs(out, good, bad, order, None, lc.scheduler_address)
    for p in bad:
        assert f"FAILED (RecordingError)" in captured.out and str(p) in captured.out
    assert "3 of 5 recordings analysed" in captured.out

    # all good, with --force into the same folder: exit status 0
    status = main(["batch", str(good[2]), "--out", str(out), "--scheduler", lc.scheduler_address,
                   "--pixel-size-um", str(PIXEL_SIZE_M * 1e6),
                   "--frame-interval-ms", str(FRAME_INTERVAL_S * 1e3), "--quiet", "--force"])
    assert status == 0
    summary = json.loads((out / SUMMARY_NAME).read_text())
    assert [r["recording"] for r in summary["recordings"]] == ["quiet"]
    assert summary["provenance"]["force"] is True


@pytest.mark.parametrize("flags, where", [
    (["--pixel-size-um", "-2"], "--pixel-size-um"),
    (["--frame-interval-ms", "nan"], "--frame-interval-ms"),
    (["--nu", "0.7"], "--nu"),
    (["--n-workers", "0"], "--n-workers"),
])
def test_cli_bad_usage_exits_2_before_starting(flags, where, tmp_path, capsys):
    rec = tmp_path / "r.tif"
    rec.write_bytes(b"")
    status = main(["batch", str(rec), "--out", str(tmp_path / "o"), "--quiet", *flags])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("detwave: error: ") and where in err
    assert not (tmp_path / "o").exists()  # nothing started, nothing written


def test_cli_existing_results_without_force_exit_2(tmp_path, capsys):
    rec = tmp_path / "run.tif"
    rec.write_bytes(b"")
    (tmp_path / "o" / "run").mkdir(parents=True)
    status = main(["batch", str(rec), "--out", str(tmp_path / "o"), "--quiet"])
    assert status == 2
    assert "--force" in capsys.readouterr().err


def test_recording_names_unique_in_order(tmp_path):
    (tmp_path / "seq_a").mkdir()
    names = recording_names(["x/run.tif", "y/run.tif", str(tmp_path / "seq_a"), "z/run-2.tif", "c.b16",
                             "d/day3/img_*.tif"])
    # two 'run' get run, run-2; a real 'run-2' then cannot reuse that name; a glob is named by its folder
    assert names == ["run", "run-2", "seq_a", "run-2-2", "c", "day3"]
    assert len(set(names)) == len(names)


def test_recordings_named_like_the_batch_files_or_formulas(cluster, recordings, tmp_path):
    """Issue 12 L4 and L5: recordings named all_waves.csv.tif / batch_summary.json.tif get their
    own folders (the batch's files keep theirs), and a file name starting with '=' reaches
    all_waves.csv as text, not as a spreadsheet formula."""
    import shutil

    lc, _ = cluster
    plus = recordings[0][0]
    d = tmp_path / "in"
    d.mkdir()
    shutil.copy(plus.parent / "recording.toml", d / "recording.toml")
    names = ["all_waves.csv.tif", "batch_summary.json.tif", '=HYPERLINK("http:__x","y").tif']
    paths = [d / n for n in names]
    for p in paths:
        shutil.copy(plus, p)
    out = tmp_path / "results"
    table = run_batch(paths, out, scheduler=lc.scheduler_address, progress=False,
                      pixel_size_m=PIXEL_SIZE_M, frame_interval_s=FRAME_INTERVAL_S)
    assert list(table["status"]) == ["ok"] * 3, table["error"].tolist()
    assert list(table["recording"]) == ["all_waves.csv-2", "batch_summary.json-2", '=HYPERLINK("http:__x","y")']
    assert (out / WAVES_NAME).is_file() and (out / SUMMARY_NAME).is_file()
    waves = pd.read_csv(out / WAVES_NAME)
    cells = set(waves["recording"])
    assert cells == {"all_waves.csv-2", "batch_summary.json-2", '\'=HYPERLINK("http:__x","y")'}
    assert not any(str(c).startswith(("=", "+", "-", "@")) for c in cells)


def _force_csv(path: Path) -> Path:
    """A constant shear-force trace (time s, force N) longer than the 60-frame recordings."""
    t = np.linspace(0.0, 0.1, 201)
    pd.DataFrame({"time_s": t, "force_n": np.full_like(t, 0.3)}).to_csv(path, index=False)
    return path


def test_cli_batch_config_shear_force_pattern_and_quiet(cluster, recordings, tmp_path, capsys):
    """--config reaches every recording (source "config"), --shear-force '{stem}_force.csv'
    gives each its own trace (source "flag"), a recording without its file fails alone,
    and -q prints no progress bar."""
    import shutil

    lc, _ = cluster
    plus, minus = recordings[0][0], recordings[0][1]
    d = tmp_path / "in"
    d.mkdir()
    paths = [shutil.copy(plus, d / "a.tif"), shutil.copy(minus, d / "b.tif"), shutil.copy(plus, d / "c.tif")]
    _force_csv(d / "a_force.csv")
    _force_csv(d / "b_force.csv")     # c has none: it alone fails
    cfg = tmp_path / "lab.toml"
    cfg.write_text(f"pixel_size_um = {PIXEL_SIZE_M * 1e6!r}\nframe_interval_ms = {FRAME_INTERVAL_S * 1e3!r}\n"
                   "shear_modulus_mpa = 0.6\ncontact_area_mm2 = 25\n", encoding="utf-8")
    out = tmp_path / "o"
    status = main(["batch", *map(str, paths), "--out", str(out), "--scheduler", lc.scheduler_address,
                   "--config", str(cfg), "--shear-force", "{stem}_force.csv", "-q"])
    captured = capsys.readouterr()
    assert status == 1, captured.err
    assert "recordings:" not in captured.err          # -q: no progress bar
    summary = json.loads((out / SUMMARY_NAME).read_text())
    by_name = {r["recording"]: r for r in summary["recordings"]}
    assert by_name["a"]["status"] == by_name["b"]["status"] == "ok"
    assert by_name["c"]["status"] == "failed" and "c_force.csv" in by_name["c"]["error"]
    for name in ("a", "b"):
        params = json.loads((out / name / "summary.json").read_text())["parameters"]
        assert params["shear_force"]["value"] == str(d / f"{name}_force.csv")
        assert params["shear_force"]["source"] == "flag"
        assert params["pixel_size_m"]["source"] == "config"
        # 0.6 MPa in Pa: a product by 10**6, within an ulp of 6e5
        assert params["shear_modulus_pa"]["source"] == "config"
        assert abs(params["shear_modulus_pa"]["value"] - 6e5) <= 1e-9


def test_cli_batch_bad_config_or_pattern_exit_2_before_starting(tmp_path, capsys):
    rec = tmp_path / "r.tif"
    rec.write_bytes(b"")
    cfg = tmp_path / "lab.toml"
    cfg.write_text("pixel_size = 2.8\n", encoding="utf-8")
    assert main(["batch", str(rec), "--out", str(tmp_path / "o"), "--config", str(cfg)]) == 2
    assert "did you mean 'pixel_size_um'" in capsys.readouterr().err
    assert main(["batch", str(rec), "--out", str(tmp_path / "o"), "--shear-force", "{name}.csv"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("detwave: error: --shear-force") and "{stem}" in err
    assert not (tmp_path / "o").exists()


def test_own_local_cluster_starts_and_stops_without_dask_warnings(recordings, tmp_path, capfd):
    """run_batch's own LocalCluster (no scheduler given) while port 8787, dask's default, is taken
    (as by another user's cluster): no warning about the port, none about killing workers."""
    import socket
    import warnings

    holder = socket.socket()
    try:
        holder.bind(("127.0.0.1", 8787))
        holder.listen()
    except OSError:
        pass                 # someone else holds it already: the same situation
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            table = run_batch([recordings[0][2]], tmp_path / "o", n_workers=1, progress=False,
                              pixel_size_m=PIXEL_SIZE_M, frame_interval_s=FRAME_INTERVAL_S)
    finally:
        holder.close()
    assert list(table["status"]) == ["ok"], table["error"].tolist()
    texts = [str(w.message) for w in caught] + capfd.readouterr().err.splitlines()
    assert not [t for t in texts if "8787" in t or "still alive" in t], texts
