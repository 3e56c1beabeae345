"""``detwave`` names the failures of the machine and keeps every line one escaped line
(issue 12: L1, L6, L8).

The image analysis is replaced by tests/_fake_measurement.py; the failures (disk full,
a killed worker, no memory) are raised where the real ones come from (the save, the
measurement) so that the CLI's translation is what is tested.
"""
import errno
import sys
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np
import pytest
import tifffile

TESTS = Path(__file__).resolve().parents[2]   # the shared helpers (_fake_measurement)
sys.path.insert(0, str(TESTS))
import _fake_measurement as fm  # noqa: E402

import pipeline.analysis as job  # noqa: E402
from pipeline.cli import main  # noqa: E402

FLAGS = ["--pixel-size-um", "2.8", "--frame-interval-ms", "0.2", "--v0-mm-s", "0.5", "--quiet",
         "--workers", "1"]


@pytest.fixture
def rec(tmp_path, monkeypatch):
    monkeypatch.setattr(job, "run_measurement", lambda r, **kw: fm.make())
    p = tmp_path / "data" / "rec.tif"
    p.parent.mkdir()
    tifffile.imwrite(p, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
    return p


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("detwave: error: "), err
    return err


@pytest.mark.parametrize("flag,value,words", [
    ("--v0-mm-s", "-1e3", "must be positive, not -1000"),
    ("--nu", "-inf", "must be a finite number, not -inf"),
    ("--pixel-size-um", "-2.5e-1", "must be at least 0.001, not -0.25"),
    ("--v0-mm-s", "1e-300", "must be at least 1e-06"),     # the theory's V0/c would underflow
])
def test_negative_and_tiny_numbers_after_a_flag_are_one_line(rec, tmp_path, capsys, flag, value, words):
    argv = ["analyze", str(rec), "--out", str(tmp_path / "o"), *FLAGS, flag, value]
    assert main(argv) == 2
    err = _one_line(capsys)
    assert f"{flag}: {words}" in err


@pytest.mark.parametrize("argv", [["analyze"], ["analyze", "x", "--out", "y", "--bogus"], [],
                                  ["batch", "--out", "o"]])
def test_usage_errors_are_one_line(capsys, argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = _one_line(capsys)
    assert "--help" in err


def test_control_characters_in_paths_are_escaped(tmp_path, capsys):
    bad = tmp_path / "rec\n\x1b]0;pwned\x07\x1b[2J.tif"
    assert main(["analyze", str(bad), "--out", str(tmp_path / "o"), *FLAGS]) == 2
    err = _one_line(capsys)
    assert "\x1b" not in err and "\x07" not in err
    assert "rec\\n\\x1b]0;pwned\\x07\\x1b[2J.tif" in err


def _fail_in_save(exc):
    def boom(self, *a, **k):
        raise exc
    return boom


@pytest.mark.parametrize("exc,words", [
    (OSError(errno.ENOSPC, "No space left on device", "/data/out.detwave-tmp-x/figures/montage.png"),
     "montage.png: no space left on the device while writing it: the result needs more than the 0.0 MiB"),
    (OSError(errno.EDQUOT, "Disk quota exceeded", "/data/out/summary.json"), "disk quota exceeded"),
    (OSError(errno.EROFS, "Read-only file system", "/mnt/ro/out"), "read-only file system"),
    (OSError(errno.ENAMETOOLONG, "File name too long", "/data/xxx"), "name is too long"),
    (BrokenProcessPool("A process in the process pool was terminated abruptly"),
     "--workers: a worker process died"),
    (MemoryError(), "memory: not enough memory"),
])
def test_machine_failures_are_named_not_called_bugs(rec, tmp_path, capsys, monkeypatch, exc, words):
    monkeypatch.setattr(job.Result, "render_pngs", _fail_in_save(exc))
    assert main(["analyze", str(rec), "--out", str(tmp_path / "o"), *FLAGS]) == 2
    err = _one_line(capsys)
    assert words in err and "bug" not in err
    assert not (tmp_path / "o").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["data"]   # no temporary folder either


def test_a_real_bug_is_still_called_one(rec, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(job.Result, "render_pngs", _fail_in_save(KeyError("figure")))
    assert main(["analyze", str(rec), "--out", str(tmp_path / "o"), *FLAGS]) == 1
    err = capsys.readouterr().err
    assert err.startswith("detwave: internal error: KeyError") and "bug" in err


def test_deeply_nested_toml_is_one_line(rec, tmp_path, capsys):
    cfg = tmp_path / "deep.toml"
    cfg.write_text("pixel_size_um = " + "[" * 100_000 + "]" * 100_000 + "\n", encoding="utf-8")
    assert main(["analyze", str(rec), "--out", str(tmp_path / "o"), *FLAGS, "--config", str(cfg)]) == 2
    err = _one_line(capsys)
    assert "deep.toml" in err and ("nest" in err or "must be a number" in err)


def test_non_utf8_file_names_are_written_losslessly(tmp_path, capsys, monkeypatch):
    """M5: a Latin-1 'Jänner' folder (byte 0xE4, not UTF-8) used to fail at summary.json after the
    whole analysis; now summary.json is valid UTF-8 JSON whose path gives the exact bytes back."""
    import json
    import os

    monkeypatch.setattr(job, "run_measurement", lambda r, **kw: fm.make())
    root = os.fsencode(tmp_path)
    folder = root + b"/J\xe4nner"
    os.mkdir(folder)
    rec = folder + b"/rec.tif"
    tifffile.imwrite(os.fsdecode(rec), (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
    out = root + b"/Ergebnis \xe4"
    assert main(["analyze", os.fsdecode(rec), "--out", os.fsdecode(out), *FLAGS]) == 0, capsys.readouterr().err
    raw = open(out + b"/summary.json", "rb").read()
    summary = json.loads(raw.decode("utf-8"))               # valid UTF-8
    assert os.fsencode(summary["recording"]["path"]) == rec  # lossless: the exact bytes
    assert b"\\udce4" in raw
    html = open(out + b"/report.html", "rb").read().decode("utf-8")
    assert "J\\xe4nner" in html
