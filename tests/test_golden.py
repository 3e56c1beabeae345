"""The outputs of ``detwave analyze`` against the stored golden outputs (tests/golden/).

Compared with: the files written by ``scripts/golden.py write`` on the three
bundled samples and a generated '+' train. This test pins behaviour — what a
user gets — so that a refactor cannot change a result unnoticed;
``scripts/golden.py check`` checks the same files for byte identity.

Tolerance: on the three samples (stored recordings) text and integer columns
must match exactly and floats to a relative 1e-4 (and an absolute 1e-12 of their
column's scale for values near zero). Other versions of numpy/scipy/OpenCV sum
float32 filters and FFTs in another order; at the lowest declared versions
(.ci/lowest-constraints.txt) results move by up to 2e-6 relative, while the
stated standard errors are ~1e-3 relative: 1e-4 is far below anything a user
could read.

The bench train is rendered by ``detwave synth`` when the test runs, and its
pixels depend on the library versions (at the lowest ones its diagrams differ by
8e-5 and its particle positions by 0.015 px): there it is the same scene measured
again, so the test asks for the same waves (count, branch, completeness) and for
each wave's c, Δx and zone width, and the train's frequency, to agree with the
stored ones within 3 combined standard errors. ``scripts/golden.py check`` checks
byte identity of all four cases on one machine.
"""
import importlib.util
import io
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("golden_script", ROOT / "scripts" / "golden.py")
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)

RTOL_SAMPLES = 1e-4        # the module docstring says why
SIGMAS = 3.0               # bench agreement, in combined standard errors
CASES = (*golden.SAMPLES, "bench")


def rtol_of(case: str) -> float:
    return RTOL_SAMPLES


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    work = tmp_path_factory.mktemp("golden")
    return {name: golden.stored_files(*golden.run_case(name, work)) for name in CASES}


def assert_tables_match(new: bytes, old: bytes, what: str, *, rtol: float = RTOL_SAMPLES) -> None:
    a = pd.read_csv(io.BytesIO(new), keep_default_na=False, dtype=str)
    b = pd.read_csv(io.BytesIO(old), keep_default_na=False, dtype=str)
    assert list(a.columns) == list(b.columns), f"{what}: columns changed"
    assert len(a) == len(b), f"{what}: {len(a)} rows instead of {len(b)}"
    for col in b.columns:
        fa = pd.to_numeric(a[col].replace("", "nan"), errors="coerce").to_numpy(float)
        fb = pd.to_numeric(b[col].replace("", "nan"), errors="coerce").to_numpy(float)
        text = np.isnan(fb) & (b[col] != "").to_numpy() & ~b[col].str.lower().isin(["nan", "inf", "-inf"]).to_numpy()
        assert (a[col][text] == b[col][text]).all(), f"{what}: text of column {col} changed"
        numeric = ~text
        scale = np.nanmax(np.abs(fb[numeric]), initial=0.0)
        np.testing.assert_allclose(fa[numeric], fb[numeric], rtol=rtol, atol=1e-12 * scale,
                                   equal_nan=True, err_msg=f"{what}: column {col}")


def assert_json_match(new, old, where: str, *, rtol: float = RTOL_SAMPLES) -> None:
    if isinstance(old, dict):
        assert isinstance(new, dict) and sorted(new) == sorted(old), f"{where}: keys changed"
        for k in old:
            assert_json_match(new[k], old[k], f"{where}.{k}", rtol=rtol)
    elif isinstance(old, list):
        assert isinstance(new, list) and len(new) == len(old), f"{where}: length changed"
        for i, (n, o) in enumerate(zip(new, old)):
            assert_json_match(n, o, f"{where}[{i}]", rtol=rtol)
    elif isinstance(old, float) and not isinstance(old, bool):
        assert isinstance(new, (int, float)), f"{where}: {new!r} is not a number"
        assert math.isclose(new, old, rel_tol=rtol, abs_tol=1e-300), f"{where}: {new} != {old}"
    else:
        assert new == old, f"{where}: {new!r} != {old!r}"




@pytest.mark.parametrize("name", golden.SAMPLES)
@pytest.mark.parametrize("table", golden.TABLES)
def test_tables_match_the_golden_outputs(outputs, name, table):
    old = golden.GOLDEN / name / table
    assert table in outputs[name], f"{name}: {table} is no longer written"
    assert_tables_match(outputs[name][table], old.read_bytes(), f"{name}/{table}", rtol=rtol_of(name))


@pytest.mark.parametrize("name", golden.SAMPLES)
def test_summary_matches_the_golden_output(outputs, name):
    new = json.loads(outputs[name]["summary.json"])
    old = json.loads((golden.GOLDEN / name / "summary.json").read_text())
    assert_json_match(new, old, name, rtol=rtol_of(name))


@pytest.mark.parametrize("name", golden.SAMPLES)
def test_spacetime_diagrams_match_the_golden_output(outputs, name):
    new = json.loads(outputs[name]["spacetime.json"])
    old = json.loads((golden.GOLDEN / name / "spacetime.json").read_text())
    assert sorted(new) == sorted(old)
    for tif, digest in old.items():
        assert new[tif]["shape"] == digest["shape"] and new[tif]["dtype"] == digest["dtype"]
        np.testing.assert_allclose(np.array(new[tif]["block_means"], float),
                                   np.array(digest["block_means"], float), rtol=rtol_of(name),
                                   err_msg=f"{name}/{tif}")


def _agree(new, old, se_new, se_old) -> bool:
    return abs(new - old) <= SIGMAS * math.hypot(se_new, se_old)


def test_bench_train_agrees_with_the_golden_within_its_stated_errors(outputs):
    new = pd.read_csv(io.BytesIO(outputs["bench"]["waves.csv"]))
    old = pd.read_csv(golden.GOLDEN / "bench" / "waves.csv")
    assert len(new) == len(old)
    assert list(new["branch"]) == list(old["branch"]) and list(new["complete"]) == list(old["complete"])
    for (_, a), (_, b) in zip(new.iterrows(), old.iterrows()):
        for value, stderr in (("c_m_s", "c_stderr_m_s"), ("dx_um", "dx_stderr_um"),
                              ("zone_width_um", "zone_width_stderr_um")):
            assert _agree(a[value], b[value], a[stderr], b[stderr]), (a["wave_id"], value, a[value], b[value])
    f_new = json.loads(outputs["bench"]["summary.json"])["frequency"]["+"]
    f_old = json.loads((golden.GOLDEN / "bench" / "summary.json").read_text())["frequency"]["+"]
    assert f_new["n_waves_used"] == f_old["n_waves_used"]
    assert _agree(f_new["frequency_hz"], f_old["frequency_hz"], f_new["stderr_hz"], f_old["stderr_hz"])
    assert _agree(f_new["n_dx_over_v0"], f_old["n_dx_over_v0"], f_new["n_dx_over_v0_stderr"],
                  f_old["n_dx_over_v0_stderr"])


def test_a_changed_value_is_caught():
    """The comparison itself can fail: a speed moved by 1e-3 relative (its own stated error) is reported."""
    old = (golden.GOLDEN / "plus_wave" / "waves.csv").read_bytes()
    table = pd.read_csv(io.BytesIO(old))
    table.loc[0, "c_m_s"] *= 1 + 1e-3
    buf = io.StringIO()
    table.to_csv(buf, index=False)
    with pytest.raises(AssertionError, match="c_m_s"):
        assert_tables_match(buf.getvalue().encode(), old, "plus_wave/waves.csv")
