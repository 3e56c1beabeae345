"""pipeline.schema against the files the analysis writes.

Compared with: the result tables stored in tests/golden/ (written by ``detwave
analyze`` on the three samples and a bench train) and the column lists the
producers themselves use (pipeline.measure.WAVE_COLUMNS, the columns
pipeline.link.link_waves appends, the headers pipeline.exports writes). A column
written but not documented, documented but not written, written by another
module than the one named, or whose cells do not read back as its dtype fails here.
"""
import io
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline import exports, schema, summary
from pipeline.link import link_waves
from pipeline.measure import WAVE_COLUMNS

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
CASES = sorted(p.name for p in GOLDEN.iterdir() if p.is_dir())


def _golden(case: str, file: str) -> pd.DataFrame:
    return pd.read_csv(GOLDEN / case / file, dtype=str, keep_default_na=False)


def test_the_golden_cases_are_there():
    assert {"plus_wave", "minus_wave", "no_wave", "bench"} <= set(CASES)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("file", sorted(schema.FILES))
def test_every_written_column_is_documented_in_its_order(case, file):
    header = list(_golden(case, file).columns)
    assert header == list(schema.names(file)), f"{case}/{file}: written {header}"


@pytest.mark.parametrize("file", sorted(schema.FILES))
def test_cells_read_back_as_their_dtype(file):
    seen = {c.name: 0 for c in schema.FILES[file]}
    for case in CASES:
        table = _golden(case, file)
        for col in schema.FILES[file]:
            cells = table[col.name][table[col.name] != ""]      # empty: a missing value
            seen[col.name] += len(cells)
            if col.dtype == "int":
                assert cells.str.fullmatch(r"-?\d+").all(), f"{case}/{file}:{col.name}"
            elif col.dtype == "float":
                assert np.isfinite(pd.to_numeric(cells, errors="coerce")).all(), f"{case}/{file}:{col.name}"
            elif col.dtype == "bool":
                assert cells.isin(["true", "false"]).all(), f"{case}/{file}:{col.name}"
            else:
                assert col.dtype == "str", col
    if file == "waves.csv":   # the dtype checks above saw real values of most columns
        assert sum(n > 0 for n in seen.values()) >= 0.8 * len(seen)


def test_the_measured_wave_columns_are_pipeline_measures():
    assert list(schema.names("waves.csv", producer=schema.MEASURE)) == list(WAVE_COLUMNS)


def test_the_link_columns_are_the_ones_link_waves_appends():
    waves = pd.DataFrame({"wave_id": [0], "c_m_s": [0.01], "dx_um": [50.0]})
    out = link_waves(waves, None, v0_m_s=1e-3, nu=0.5)
    assert list(out.columns[len(waves.columns):]) == list(schema.names("waves.csv", producer=schema.LINK))


def test_waves_csv_has_exactly_the_measured_then_the_linked_columns():
    producers = [c.producer for c in schema.FILES["waves.csv"]]
    n = producers.count(schema.MEASURE)
    assert producers == [schema.MEASURE] * n + [schema.LINK] * (len(producers) - n)


def test_the_exports_write_the_schema_headers():
    bands = pd.DataFrame({"wave_id": [0], "line": ["P1"], "v_px_s": [1.0], "x0_px": [0.0], "t_ref_s": [0.0],
                          "se_v_px_s": [0.1], "t_first_s": [0.0], "t_last_s": [1.0], "n": [3]})
    waves = pd.DataFrame({"wave_id": [0], "frame_first": [0], "frame_last": [3]})
    tracks = pd.DataFrame({"wave_id": [0], "track_id": [1], "frame": [0], "x_px": [1.0], "y_px": [2.0]})
    prof = {0: pd.DataFrame({"t_s": [0.0], "x_m": [1e-4], "ux_m": [1e-6]})}
    written = {"bands.csv": exports.bands_csv(bands, waves, pixel_size_m=1e-6),
               "tracks.csv": exports.tracks_csv(tracks, pixel_size_m=1e-6, frame_times_s=[0.0]),
               "slip_profiles.csv": exports.slip_profiles_csv(prof, sliding_sign=1)}
    for file, text in written.items():
        assert text.splitlines()[0].split(",") == list(schema.names(file)), file
        assert {c.producer for c in schema.FILES[file]} == {schema.EXPORTS}


# a unit follows from the name's suffix (the house convention); longest suffix first
SUFFIX_UNITS = (("_px_s", "px/s"), ("_m_s", "m/s"), ("_per_m", "1/m"), ("_um", "µm"), ("_px", "px"),
                ("_s", "s"), ("_m", "m"))


@pytest.mark.parametrize("file", sorted(schema.FILES))
def test_units_follow_the_names(file):
    for col in schema.FILES[file]:
        unit = next((u for suffix, u in SUFFIX_UNITS if col.name.endswith(suffix)), None)
        if col.name in ("x", "y"):          # trackpy's names, in pixels
            unit = "px"
        if col.dtype in ("int", "bool") or (col.dtype == "str" and unit is None):
            assert col.unit == "", col
        elif unit is not None:
            assert col.unit == unit, col
        else:
            assert col.unit in ("", "rad"), col       # ratios, counts and the angle α
        if file == "waves.csv":     # summary.json shows the meaning alone: it names the unit
            assert col.unit in col.meaning, f"{col.name}: the meaning does not name {col.unit}"


def test_stderr_and_report_columns_exist():
    for file, cols in schema.FILES.items():
        names = {c.name for c in cols}
        assert len(names) == len(cols), f"{file}: a column twice"
        for c in cols:
            assert c.dtype in schema.DTYPES and c.meaning, c
            assert not c.stderr or c.stderr in names, c
            assert not c.stderr or re.search("stderr", c.stderr), c
    labelled = [c.name for c in schema.FILES["waves.csv"] if c.label]
    assert sorted(labelled) == sorted(schema.REPORT_WAVE_COLUMNS)


@pytest.mark.parametrize("case", CASES)
def test_summary_json_documents_the_columns_from_the_schema(case):
    stored = json.loads((GOLDEN / case / "summary.json").read_text())["columns"]
    expected = schema.meanings("waves.csv", exclude=summary.SUMMARY_UNDOCUMENTED)
    assert stored == expected
    assert summary.COLUMN_DOC == expected


def test_csv_text_writes_missing_values_empty_and_booleans_in_lower_case():
    df = pd.DataFrame({"f": [1 / 3, np.nan], "b": [True, False], "o": [None, False], "i": [1, 2]})
    text = schema.csv_text(df, comment=True)
    lines = text.splitlines()
    assert lines[0].startswith("# detwave ") and schema.FORMAT_VERSION in lines[0]
    assert lines[1:] == ["f,b,o,i", "0.333333333,true,,1", ",false,false,2"]
    back = pd.read_csv(io.StringIO(text), comment="#")
    assert back["f"][0] == pytest.approx(1 / 3, rel=1e-9)     # 9 significant digits
