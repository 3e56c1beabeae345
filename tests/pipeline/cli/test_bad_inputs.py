"""The bad-input catalogue (``tests/badinput_cases.py``) run through the real CLI.

Every case is run in-process through :func:`pipeline.cli.main` (the same code
path as the ``detwave`` command: argument parsing, dispatch, error printing),
and a representative subset through a real ``python -m pipeline`` child process,
to prove that no traceback reaches stderr and that ``--debug`` shows one.

For each bad input the user must get: exit status 2, exactly one line on stderr
starting ``detwave: error:``, naming the file/folder/flag, saying what is wrong
(a regular expression per case), no traceback; their data left untouched; no
result folder (not even a half-written one, nor a temporary sibling) left
behind.
"""
from __future__ import annotations

import builtins
import os
from pathlib import Path

import pytest

import badinput_cases as bic
from pipeline import errors as perrors


def _listing(folder: Path) -> list[str]:
    return sorted(os.fspath(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() \
        else []


@pytest.mark.parametrize("case", bic.CASES, ids=bic.CASE_IDS)
def test_case_in_process(case: bic.Case, tmp_path: Path) -> None:
    prep = case.build(tmp_path)
    inputs_before = bic.snapshot_inputs(tmp_path)
    out_parent = tmp_path / "out_parent"
    parent_before = _listing(out_parent)
    pre_existing_out = prep.out is not None and prep.out.exists()

    code, out, err = bic.run_prepared(case, prep.argv)
    outcome = bic.Outcome(code, err, out, prep)
    bad = bic.problems(case, outcome)
    assert not bad, f"{case.id}: {'; '.join(bad)}\nstderr:\n{err}"

    # the user's data are never written to or changed
    assert bic.snapshot_inputs(tmp_path) == inputs_before, "the input folder was changed"
    if case.expected_exit == 2:
        # no result, half-written or complete, and no temporary sibling left behind
        if prep.out is not None and not pre_existing_out:
            assert not prep.out.exists(), "a result folder was left behind after an error"
        assert _listing(out_parent) == parent_before, (
            f"something was left beside the target: {_listing(out_parent)}")
    if prep.after is not None:
        prep.after(tmp_path)


def _error_class(name: str) -> type:
    return getattr(perrors, name, None) or getattr(builtins, name)


DEBUG_IDS = ["missing-path", "truncated-tiff", "b16-size-field", "seq-mixed-shapes",
             "no-pixel-size", "no-strip", "out-exists", "flag--nu=0.7",
             "flag--pixel-size-um=nan", "toml-unknown-key", "force-csv-non-numeric"]


@pytest.mark.parametrize("case_id", DEBUG_IDS)
def test_debug_reraises_the_specific_error(case_id: str, tmp_path: Path) -> None:
    """With --debug the exception propagates, and it is the documented subclass."""
    from pipeline.cli import main

    case = bic.by_id(case_id)
    prep = case.build(tmp_path)
    with pytest.raises(perrors.DetwaveError) as info:
        main(["--debug", *prep.argv])
    allowed = tuple(_error_class(n) for n in case.errors)
    assert isinstance(info.value, allowed), (
        f"{case_id}: raised {type(info.value).__name__}, expected one of {case.errors}")
    # the error carries where it is about, as the contract says
    assert info.value.where, f"{case_id}: the error names no file or parameter"


SUBPROCESS_IDS = ["missing-path", "truncated-b16", "rgb-stack", "flag--v0-mm-s=nan",
                  "toml-wrong-type-str", "out-under-file"]


@pytest.mark.parametrize("case_id", SUBPROCESS_IDS)
def test_case_real_process(case_id: str, tmp_path: Path) -> None:
    """A real ``python -m pipeline`` child: one line on stderr, exit 2, no traceback."""
    case = bic.by_id(case_id)
    outcome = bic.run_case(case, tmp_path, subprocess=True)
    bad = bic.problems(case, outcome)
    assert not bad, f"{case_id}: {'; '.join(bad)}\nstderr:\n{outcome.stderr}"
    assert outcome.stdout.strip() == "", "bad input printed something on stdout"


@pytest.mark.parametrize("case_id", ["truncated-tiff", "toml-unknown-key"])
def test_debug_shows_traceback_real_process(case_id: str, tmp_path: Path) -> None:
    case = bic.by_id(case_id)
    outcome = bic.run_case(case, tmp_path, subprocess=True, debug=True)
    assert outcome.exit_code != 0
    assert "Traceback (most recent call last)" in outcome.stderr
    assert any(name in outcome.stderr for name in case.errors), outcome.stderr[-2000:]


def test_catalogue_covers_the_issues() -> None:
    """Every bad input named in the recordings, analysis and link issues has a case."""
    ids = set(bic.CASE_IDS)
    required = {
        # recordings issue
        "missing-path", "empty-folder", "not-a-recording", "truncated-tiff", "truncated-b16",
        "seq-mixed-shapes", "seq-mixed-dtypes", "rgb-stack", "float-stack", "b16-size-field",
        # analysis issue
        "no-strip", "strip-along-y", "too-few-frames", "nothing-measurable",
        # reliability issue
        "out-exists", "out-under-file", "toml-unknown-key", "toml-wrong-type-str",
        "force-csv-garbage", "single-frame", "too-dark", "unicode-path",
    }
    assert required <= ids, sorted(required - ids)
    for flag in ("--pixel-size-um", "--frame-interval-ms", "--v0-mm-s", "--nu",
                 "--shear-modulus-mpa"):
        for kind in ("0", "nan"):
            if flag == "--nu":
                kind = {"0": "0.7", "nan": "nan"}[kind]
            assert f"flag{flag}={kind}" in ids, (flag, kind)


def test_wave_recording_in_non_ascii_path_works(tmp_path: Path) -> None:
    """A real recording with a wave, in folders with spaces and non-ASCII names, must just work.

    A one-wave synthetic '+' recording is written as PCO .b16 files (with its
    recording.toml) under a Cyrillic/umlaut path with spaces, and analysed by a
    real ``python -m pipeline analyze`` child; the wave must be found and all
    outputs written under an equally awkward --out path.
    """
    import json

    from pipeline.synth import SynthConfig, write

    cfg = SynthConfig(width=160, height=48, n_frames=40, n_waves=1, wave_c_m_s=0.05,
                      frame_interval_s=2e-4, v0_m_s=0.5e-3, seed=1)
    rec = tmp_path / "Прогон 1" / "PCO dimax µ ü"
    truth = write(cfg, rec, fmt="b16")
    out = tmp_path / "Ergebnisse ü 1" / "résultat ñ"
    code, stdout, stderr = bic.run_subprocess(["analyze", str(rec), "--out", str(out), "--quiet",
                                               "--workers", "1"])
    assert code == 0, stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["counts"]["n_waves"] == len(truth["waves"]) == 1, summary["counts"]
    rows = [ln for ln in (out / "waves.csv").read_text(encoding="utf-8").splitlines() if ln.strip()]
    assert len(rows) == 2 and rows[1].split(",")[1] == "+", rows
    assert (out / "report.html").stat().st_size > 0


API_BAD = [
    ("pixel_size_m", float("nan")), ("pixel_size_m", -2.8e-6), ("frame_interval_s", 0.0),
    ("v0_m_s", -5e-4), ("v0_m_s", float("inf")), ("nu", 0.7), ("nu", -0.1),
    ("shear_modulus_pa", 0.0), ("sliding_direction", "up"), ("workers", 0),
]


@pytest.mark.parametrize("name,value", API_BAD, ids=[f"{n}={v}" for n, v in API_BAD])
def test_python_api_rejects_bad_parameters(name, value, tmp_path: Path) -> None:
    """pipeline.analyze (the notebook API) gives the same specific errors as the CLI."""
    import pipeline

    rec = bic.write_tiff_stack(tmp_path / "still.tif", bic.strip_frames())
    kwargs = dict(pixel_size_m=2.8e-6, frame_interval_s=2e-4, v0_m_s=5e-4, progress=False,
                  workers=1)
    kwargs[name] = value
    with pytest.raises(perrors.DetwaveError) as info:
        pipeline.analyze(rec, **kwargs)
    assert isinstance(info.value, (perrors.ParameterError, perrors.ConfigError)), type(info.value)
    stem = name.rsplit("_", 1)[0] if name.endswith(("_m", "_s", "_pa")) else name
    assert stem.split("_")[0] in str(info.value).lower(), str(info.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["still.tif"], "something was written"
