"""``detwave analyze`` on the command line: exit codes, one-line errors, atomic
results under interruption (a real child process killed with SIGINT, SIGTERM
and SIGKILL while it writes its result).

The image analysis is replaced by tests/_fake_measurement.py so that these
tests are about the command line and the result folder only.
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import tifffile

TESTS = Path(__file__).resolve().parents[2]   # the shared helpers (_fake_measurement)
sys.path.insert(0, str(TESTS))
import _fake_measurement as fm  # noqa: E402

import pipeline.analysis as A  # noqa: E402
from pipeline.atomic import atomic_folder  # noqa: E402
from pipeline.cli import main  # noqa: E402

FLAGS = ["--pixel-size-um", "2.8", "--frame-interval-ms", "0.2", "--v0-mm-s", "0.5", "--nu", "0.46", "--quiet"]

CHILD = f"""
import sys
sys.path.insert(0, {str(TESTS)!r})
import _fake_measurement as fm
import pipeline.analysis as A
A.run_measurement = lambda rec, **kw: fm.make()
from pipeline.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.fixture
def rec_path(tmp_path):
    p = tmp_path / "data" / "rec.tif"
    p.parent.mkdir()
    tifffile.imwrite(p, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
    return p


@pytest.fixture(autouse=True)
def fake_measure(monkeypatch):
    monkeypatch.setattr(A, "run_measurement", lambda rec, **kw: fm.make())


@pytest.fixture(scope="module")
def previous(tmp_path_factory):
    """One complete result (made by the CLI in this process), copied by the tests that need one."""
    root = tmp_path_factory.mktemp("prev")
    rec = root / "data" / "rec.tif"
    rec.parent.mkdir()
    tifffile.imwrite(rec, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
    mp = pytest.MonkeyPatch()
    mp.setattr(A, "run_measurement", lambda r, **kw: fm.make())
    try:
        assert main(["analyze", str(rec), "--out", str(root / "res"), *FLAGS]) == 0
    finally:
        mp.undo()
    return root / "res"


def _tree(folder: Path) -> dict:
    return {os.fspath(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_success_writes_result(previous):
    out = previous
    assert {"waves.csv", "summary.json", "report.html"} <= set(_tree(out))
    s = json.loads((out / "summary.json").read_text())
    assert s["parameters"]["v0_m_s"]["source"] == "flag"
    assert s["parameters"]["v0_m_s"]["value"] == pytest.approx(0.5e-3)     # mm/s -> m/s once
    assert s["parameters"]["pixel_size_m"]["value"] == pytest.approx(2.8e-6)
    assert s["parameters"]["frame_interval_s"]["value"] == pytest.approx(0.2e-3)
    assert s["run"]["command_line"][0] == "detwave"


@pytest.mark.parametrize("flag,value", [("--v0-mm-s", "0"), ("--v0-mm-s", "nan"), ("--pixel-size-um", "-1"),
                                        ("--frame-interval-ms", "1e12"), ("--nu", "0.51"),
                                        ("--shear-modulus-mpa", "abc"), ("--contact-area-mm2", "-3"),
                                        ("--sigma-r-over-g", "inf"), ("--workers", "0"), ("--workers", "1.5"),
                                        ("--workers", "nan"), ("--bit-depth", "12.5"), ("--bit-depth", "nan")])
def test_bad_number_is_one_line_naming_the_flag(rec_path, tmp_path, capsys, flag, value):
    out = tmp_path / "res"
    argv = ["analyze", str(rec_path), "--out", str(out), *FLAGS, flag, value]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"detwave: error: {flag}: ")
    assert not out.exists()


def test_out_exists_without_force_touches_nothing(rec_path, tmp_path, capsys):
    out = tmp_path / "res"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    assert main(["analyze", str(rec_path), "--out", str(out), *FLAGS]) == 2
    err = capsys.readouterr().err
    assert "already exists" in err and "--force" in err
    assert _tree(out) == {"mine.txt": b"keep"}
    # --force does not replace a folder that is not a detwave result either
    assert main(["analyze", str(rec_path), "--out", str(out), *FLAGS, "--force"]) == 2
    err = capsys.readouterr().err
    assert "not a detwave result" in err and err.count("\n") == 1
    assert _tree(out) == {"mine.txt": b"keep"}
    # ... but it replaces a previous result; without --quiet the command says where it is
    res = tmp_path / "res2"
    assert main(["analyze", str(rec_path), "--out", str(res), *FLAGS]) == 0
    (res / "stale.txt").write_text("from the previous run")
    capsys.readouterr()
    assert main(["analyze", str(rec_path), "--out", str(res), *FLAGS[:-1], "--force"]) == 0
    cap = capsys.readouterr()
    assert cap.out == "" and "report.html" in cap.err and str(res) in cap.err
    assert (res / "waves.csv").is_file() and not (res / "stale.txt").exists()


def test_malformed_force_csv_names_file_and_line(rec_path, tmp_path, capsys):
    csv = tmp_path / "kistler export.csv"
    csv.write_text("time_s,force_n\n0,1\n0.1,x\n")
    argv = ["analyze", str(rec_path), "--out", str(tmp_path / "r"), *FLAGS, "--shear-force", str(csv),
            "--contact-area-mm2", "20", "--shear-modulus-mpa", "0.6"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == f"detwave: error: {csv}: line 3: expected two numbers (time, force), got '0.1,x'\n"


def test_debug_shows_traceback(rec_path, tmp_path):
    with pytest.raises(Exception, match="--v0-mm-s"):
        main(["--debug", "analyze", str(rec_path), "--out", str(tmp_path / "r"), *FLAGS, "--v0-mm-s", "-1"])


def test_input_is_not_modified_and_nothing_written_beside_it(rec_path, tmp_path, capsys):
    before = _tree(rec_path.parent)
    assert main(["analyze", str(rec_path), "--out", str(tmp_path / "r"), *FLAGS]) == 0
    assert _tree(rec_path.parent) == before
    cap = capsys.readouterr()
    assert cap.err == "" and cap.out == ""     # --quiet is silent


def _start_child(rec_path, out, *extra):
    return subprocess.Popen([sys.executable, "-c", CHILD, "analyze", str(rec_path), "--out", str(out), *FLAGS, *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _wait_for_tmp(out: Path, proc, timeout=60.0) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if any(p.name.startswith(out.name + ".detwave-tmp-") for p in out.parent.iterdir()):
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.005)
    return False


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_killed_mid_save_leaves_previous_result(rec_path, tmp_path, previous, sig):
    out = tmp_path / "res"
    shutil.copytree(previous, out)
    before = _tree(out)
    proc = _start_child(rec_path, out, "--force")
    try:
        assert _wait_for_tmp(out, proc), f"the child never started writing: {proc.communicate()[1][-2000:]!r}"
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0
    assert _tree(out) == before                # the previous result, complete and unchanged
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith("res.")]
    if sig == signal.SIGKILL:
        # a SIGKILL cannot be caught: the temporary folder stays until the next write of res cleans it
        with atomic_folder(out, force=True) as tmp:
            (tmp / "waves.csv").write_text("new\n")
        assert (out / "waves.csv").read_text() == "new\n"
        assert not [p.name for p in tmp_path.iterdir() if p.name.startswith("res.")]
    else:
        assert leftovers == [], leftovers
        assert proc.returncode in (130, 128 + sig, -sig)


def test_killed_without_previous_result_leaves_nothing(rec_path, tmp_path):
    out = tmp_path / "fresh"
    proc = _start_child(rec_path, out)
    try:
        assert _wait_for_tmp(out, proc)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("fresh")]


@pytest.mark.parametrize("level", ["folder", "ancestor", "same"])
def test_force_never_replaces_a_folder_holding_the_input(rec_path, tmp_path, capsys, level):
    out = {"folder": rec_path.parent, "ancestor": tmp_path, "same": rec_path}[level]
    before = _tree(rec_path.parent)
    assert main(["analyze", str(rec_path), "--out", str(out), *FLAGS, "--force"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"detwave: error: {out}: holds the input") and err.count("\n") == 1
    assert _tree(rec_path.parent) == before


def test_sliding_direction(rec_path, tmp_path, capsys):
    assert main(["analyze", str(rec_path), "--out", str(tmp_path / "r"), *FLAGS, "--sliding-direction", "up"]) == 2
    assert capsys.readouterr().err.startswith('detwave: error: --sliding-direction: must be "+x" or "-x"')
    assert main(["analyze", str(rec_path), "--out", str(tmp_path / "r"), *FLAGS, "--sliding-direction=-x"]) == 0
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert s["parameters"]["sliding_direction"] == {**s["parameters"]["sliding_direction"], "value": "-x",
                                                    "source": "flag"}


def test_force_trace_named_in_recording_toml_then_flag_wins(rec_path, tmp_path, capsys):
    """The sidecar's shear_force_csv is used with its G and area; --shear-force overrides it (source 'flag')."""
    G, A_m2 = 0.6e6, 25e-6
    t = np.arange(-0.02, 0.04, 1e-4)
    for name, tau in (("sidecar.csv", 0.3), ("flag.csv", 0.8)):
        (rec_path.parent / name).write_text(
            "time_s,force_n\n" + "".join(f"{a:.6f},{tau * G * A_m2:.9g}\n" for a in t), encoding="utf-8")
    (rec_path.parent / "recording.toml").write_text(
        'shear_force_csv = "sidecar.csv"\nshear_modulus_mpa = 0.6\ncontact_area_mm2 = 25\n', encoding="utf-8")
    assert main(["analyze", str(rec_path), "--out", str(tmp_path / "a"), *FLAGS]) == 0
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["parameters"]["shear_force"]["source"] == "sidecar"
    assert s["theory"]["verdicts"][0]["tau_source"] == "force"
    assert s["theory"]["verdicts"][0]["tau_r_over_g"] == pytest.approx(0.3)
    assert (tmp_path / "a" / "figures" / "force_trace.png").is_file()
    assert main(["analyze", str(rec_path), "--out", str(tmp_path / "b"), *FLAGS,
                 "--shear-force", str(rec_path.parent / "flag.csv")]) == 0
    s = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s["parameters"]["shear_force"]["source"] == "flag"
    assert s["theory"]["verdicts"][0]["tau_r_over_g"] == pytest.approx(0.8)


def test_recording_toml_naming_a_missing_force_file_is_one_line(rec_path, tmp_path, capsys):
    (rec_path.parent / "recording.toml").write_text('shear_force_csv = "nope.csv"\n', encoding="utf-8")
    assert main(["analyze", str(rec_path), "--out", str(tmp_path / "a"), *FLAGS]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "shear_force_csv" in err[0] and "nope.csv" in err[0]
    assert not (tmp_path / "a").exists()
