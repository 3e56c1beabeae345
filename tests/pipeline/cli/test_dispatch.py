"""The dispatcher's contract: user errors exit 2 in one line, bugs exit 1 in one line."""
from __future__ import annotations

import argparse

import pytest

import pipeline.cli as cli
from pipeline.errors import RecordingError


def _parser_with(func):
    parser = argparse.ArgumentParser(prog="detwave")
    parser.add_argument("--debug", action="store_true")
    sub = parser.add_subparsers(dest="command")
    p = sub.add_parser("boom")
    p.set_defaults(func=func)
    return parser


@pytest.mark.parametrize(
    "exc, status, start",
    [
        (RecordingError("/data/run.tif", "is truncated"), 2, "detwave: error: /data/run.tif: is truncated"),
        (ValueError("Axis limits cannot be NaN or Inf"), 1, "detwave: internal error: ValueError:"),
        (KeyError("wave_id"), 1, "detwave: internal error: KeyError:"),
    ],
)
def test_errors_are_one_line_with_the_right_status(monkeypatch, capsys, exc, status, start):
    def func(args):
        raise exc

    monkeypatch.setattr(cli, "build_parser", lambda: _parser_with(func))
    assert cli.main(["boom"]) == status
    err = capsys.readouterr().err
    assert err.startswith(start) and err.count("\n") == 1 and "Traceback" not in err
    with pytest.raises(type(exc)):
        cli.main(["--debug", "boom"])


def test_theory_parameter_errors_are_user_errors(capsys):
    """A ValueError raised by theory's own validation is the user's input: exit 2."""
    assert cli.main(["theory", "existence", "--nu", "0.7", "--v0-over-c", "0.1", "--tau-r-over-g", "0.5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("detwave: error:") and "nu" in err and err.count("\n") == 1


def test_a_closed_pipe_ends_quietly_and_a_mistyped_flag_gets_a_suggestion():
    """`detwave theory existence | head -1` exits 0 without a word on stderr; an unknown flag close to
    a known one is named with the known one (difflib's ratio ≥ 0.7)."""
    import subprocess
    import sys

    cmd = f"'{sys.executable}' -m pipeline theory existence --nu 0.46 | head -1"
    proc = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("existence boundary") and proc.stderr == ""
    proc = subprocess.run([sys.executable, "-m", "pipeline", "analyze", "rec.tif", "--out", "o",
                           "--tip-lenght-um", "3"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "did you mean --tip-length-um?" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_progress_bars_only_on_a_terminal(tmp_path):
    """With stderr a pipe (a log file), `analyze` draws no bar unless --progress asks for one."""
    import subprocess
    import sys
    from pathlib import Path

    sample = Path(__file__).resolve().parents[3] / "sample_data" / "no_wave"
    run = lambda *extra, out: subprocess.run(  # noqa: E731
        [sys.executable, "-m", "pipeline", "analyze", str(sample), "--out", str(tmp_path / out), *extra],
        capture_output=True, text=True, timeout=300)
    plain = run(out="a")
    assert plain.returncode == 0 and "%|" not in plain.stderr      # tqdm's bar: "  0%|   | 0/40"
    forced = run("--progress", out="b")
    assert forced.returncode == 0 and "%|" in forced.stderr
