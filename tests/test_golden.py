"""The outputs of ``detwave analyze`` against the stored golden outputs (tests/golden/).

Compared with: the files written by ``scripts/golden.py write`` on the three
bundled samples and a generated '+' train. This test pins behaviour — what a
user gets — so that a refactor cannot change a result unnoticed;
``scripts/golden.py check`` checks the same files for byte identity.

Tolerance: text and integer columns must match exactly; floats to a relative
1e-6 (and an absolute 1e-12 of their column's scale for values near zero).
Other versions of numpy/scipy/OpenCV sum in a different order (FFT, BLAS), which
moves results by ~1e-12 relative; the stated standard errors are ~1e-3 relative,
so 1e-6 is far below anything a user could read while far above round-off.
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

RTOL = 1e-6
CASES = (*golden.SAMPLES, "bench")


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    work = tmp_path_factory.mktemp("golden")
    return {name: golden.stored_files(*golden.run_case(name, work)) for name in CASES}


def assert_tables_match(new: bytes, old: bytes, what: str) -> None:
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
        np.testing.assert_allclose(fa[numeric], fb[numeric], rtol=RTOL, atol=1e-12 * scale,
                                   equal_nan=True, err_msg=f"{what}: column {col}")


def assert_json_match(new, old, where: str) -> None:
    if isinstance(old, dict):
        assert isinstance(new, dict) and sorted(new) == sorted(old), f"{where}: keys changed"
        for k in old:
            assert_json_match(new[k], old[k], f"{where}.{k}")
    elif isinstance(old, list):
        assert isinstance(new, list) and len(new) == len(old), f"{where}: length changed"
        for i, (n, o) in enumerate(zip(new, old)):
            assert_json_match(n, o, f"{where}[{i}]")
    elif isinstance(old, float) and not isinstance(old, bool):
        assert isinstance(new, (int, float)), f"{where}: {new!r} is not a number"
        assert math.isclose(new, old, rel_tol=RTOL, abs_tol=1e-300), f"{where}: {new} != {old}"
    else:
        assert new == old, f"{where}: {new!r} != {old!r}"




@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("table", golden.TABLES)
def test_tables_match_the_golden_outputs(outputs, name, table):
    old = golden.GOLDEN / name / table
    assert table in outputs[name], f"{name}: {table} is no longer written"
    assert_tables_match(outputs[name][table], old.read_bytes(), f"{name}/{table}")


@pytest.mark.parametrize("name", CASES)
def test_summary_matches_the_golden_output(outputs, name):
    new = json.loads(outputs[name]["summary.json"])
    old = json.loads((golden.GOLDEN / name / "summary.json").read_text())
    assert_json_match(new, old, name)


@pytest.mark.parametrize("name", CASES)
def test_spacetime_diagrams_match_the_golden_output(outputs, name):
    new = json.loads(outputs[name]["spacetime.json"])
    old = json.loads((golden.GOLDEN / name / "spacetime.json").read_text())
    assert sorted(new) == sorted(old)
    for tif, digest in old.items():
        assert new[tif]["shape"] == digest["shape"] and new[tif]["dtype"] == digest["dtype"]
        np.testing.assert_allclose(np.array(new[tif]["block_means"], float),
                                   np.array(digest["block_means"], float), rtol=RTOL,
                                   err_msg=f"{name}/{tif}")


def test_a_changed_value_is_caught():
    """The comparison itself can fail: a speed moved by 1e-5 relative is reported."""
    old = (golden.GOLDEN / "plus_wave" / "waves.csv").read_bytes()
    table = pd.read_csv(io.BytesIO(old))
    table.loc[0, "c_m_s"] *= 1 + 1e-5
    buf = io.StringIO()
    table.to_csv(buf, index=False)
    with pytest.raises(AssertionError, match="c_m_s"):
        assert_tables_match(buf.getvalue().encode(), old, "plus_wave/waves.csv")
