"""Fuzzing the text-input parsers: ``recording.toml`` (``pipeline.config.load_config``) and the
shear-force CSV (``pipeline.forcetrace.read_force_csv``): a checked result or a ConfigError.

Three kinds of input: arbitrary text and bytes (mostly not TOML at all); flat
TOML built from the documented keys plus strangers, with values of every TOML
type and awkward numbers (0, negative, nan, inf, huge); and mutations of a
valid ``recording.toml``. The property: ``load_config`` either raises a
:class:`pipeline.errors.DetwaveError` (whose message names the file or the
key) or returns a dict that only holds documented keys with values that pass
the documented checks (finite positive sizes and intervals, 0 <= nu <= 0.5,
sliding_direction '+x'/'-x', an integer bit depth). Never another exception.
"""
from __future__ import annotations

import datetime as dt
import json
import os
import math
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from badinput_cases import VALID_TOML, write_toml
from pipeline.errors import DetwaveError

CI = settings(max_examples=60, deadline=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

KEYS = ["pixel_size_um", "frame_interval_ms", "bit_depth", "v0_mm_s", "sliding_direction", "nu",
        "shear_modulus_mpa", "contact_area_mm2", "normal_stress_kpa", "shear_force_csv",
        "description"]
POSITIVE = ["pixel_size_um", "frame_interval_ms", "shear_modulus_mpa", "contact_area_mm2"]


def check_accepted(cfg, path: Path) -> None:
    """What load_config returns must be what the docs promise."""
    assert isinstance(cfg, dict), type(cfg)
    unknown = set(cfg) - set(KEYS)
    assert not unknown, f"accepted unknown keys {unknown}"
    for key, value in cfg.items():
        if value is None:
            continue
        if key == "description":
            assert isinstance(value, str), (key, value)
        elif key == "shear_force_csv":  # documented: an existing file, returned absolute
            assert os.path.isabs(os.fspath(value)) and os.path.isfile(value), (key, value)
        elif key == "sliding_direction":
            assert value in ("+x", "-x"), (key, value)
        elif key == "bit_depth":
            assert isinstance(value, (int, float)) and not isinstance(value, bool), (key, value)
            assert value == int(value) and 1 <= value <= 32, (key, value)
        else:
            assert isinstance(value, (int, float)) and not isinstance(value, bool), (key, value)
            assert math.isfinite(value), f"accepted non-finite {key} = {value}"
            if key in POSITIVE:
                assert value > 0, f"accepted {key} = {value}"
            if key == "nu":
                assert 0.0 <= value <= 0.5, f"accepted nu = {value}"
            if key == "v0_mm_s":
                assert value > 0, f"accepted v0_mm_s = {value}"


def run_config(data: bytes) -> str:
    from pipeline.config import load_config

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "recording.toml"
        path.write_bytes(data)
        try:
            cfg = load_config(path)
        except DetwaveError as exc:
            assert exc.where, "the error names no file or key"
            return f"rejected: {type(exc).__name__}"
        check_accepted(cfg, path)
        return "accepted"


# ---- strategies ------------------------------------------------------------

def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(v, (dt.datetime, dt.date, dt.time)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


NUMBERS = st.one_of(
    st.sampled_from([0, -1, 1, 12, 16, 2**63 - 1, -2**63, 0.0, -0.0, 1e-300, 1e300, -2.8, 0.5,
                     0.5000001, float("nan"), float("inf"), float("-inf")]),
    st.integers(-2**63, 2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
)
SCALARS = st.one_of(
    NUMBERS,
    st.booleans(),
    st.text(max_size=20).filter(lambda s: "\x7f" not in s),
    st.sampled_from(["+x", "-x", "x", "", "2.8", "0.2 ms", "nan"]),
    st.datetimes(min_value=dt.datetime(1900, 1, 1), max_value=dt.datetime(2100, 1, 1)),
    st.dates(),
)
VALUES = st.one_of(SCALARS, st.lists(NUMBERS, max_size=3),
                   st.dictionaries(st.sampled_from(["a", "b"]), NUMBERS, max_size=2))
BARE_KEY = st.from_regex(r"[A-Za-z0-9_-]{1,16}", fullmatch=True)

RANDOM_TOML = st.dictionaries(st.one_of(st.sampled_from(KEYS), BARE_KEY), VALUES, max_size=8)


def _perturb(args):
    """A valid file with one key changed, added or removed."""
    key, value, drop = args
    entries = {**VALID_TOML, "contact_area_mm2": 25.0, "normal_stress_kpa": 2.0}
    if drop:
        entries.pop(key, None)
    else:
        entries[key] = value
    return entries


PERTURBED_TOML = st.tuples(st.one_of(st.sampled_from(KEYS), BARE_KEY), VALUES,
                           st.booleans()).map(_perturb)
FLAT_TOML = st.one_of(RANDOM_TOML, PERTURBED_TOML)


def flat_toml_bytes(entries: dict) -> bytes:
    return ("\n".join(f"{k} = {_toml_value(v)}" for k, v in entries.items()) + "\n").encode()


def _valid_toml_bytes() -> bytes:
    with tempfile.TemporaryDirectory() as d:
        return write_toml(Path(d) / "r.toml", {**VALID_TOML, "contact_area_mm2": 25.0,
                                               "normal_stress_kpa": 2.0}).read_bytes()


VALID_BYTES = _valid_toml_bytes()

BYTE_MUTS = st.lists(st.one_of(
    st.tuples(st.just("set"), st.integers(0, 10_000), st.integers(0, 255)),
    st.tuples(st.just("insert"), st.integers(0, 10_000),
              st.sampled_from([b"=", b'"', b"[", b"]", b"\n", b"#", b"nan", b"-", b"e999",
                               b"\xff", b"\x00", b"[x]\n", b"= 1\n", b"inf"])),
    st.tuples(st.just("delete"), st.integers(0, 10_000), st.integers(1, 10)),
    st.tuples(st.just("truncate"), st.integers(0, 10_000)),
), min_size=1, max_size=5)


def mutate_text(data: bytes, muts) -> bytes:
    buf = bytearray(data)
    for m in muts:
        n = max(len(buf), 1)
        if m[0] == "set" and buf:
            buf[m[1] % n] = m[2]
        elif m[0] == "insert":
            i = m[1] % (len(buf) + 1)
            buf[i:i] = m[2]
        elif m[0] == "delete":
            del buf[m[1] % n: m[1] % n + m[2]]
        elif m[0] == "truncate":
            del buf[m[1] % (len(buf) + 1):]
    return bytes(buf)


# ---- targets -----------------------------------------------------------------

def target_config_text(text: str) -> str:
    return run_config(text.encode("utf-8", errors="surrogatepass"))


def target_config_bytes(data: bytes) -> str:
    return run_config(data)


def target_config_flat(entries: dict) -> str:
    return run_config(flat_toml_bytes(entries))


def target_config_mutated(muts) -> str:
    return run_config(mutate_text(VALID_BYTES, muts))


def run_force_csv(data: bytes) -> str:
    """``pipeline.forcetrace.read_force_csv``: a ForceTrace that makes sense, or a ConfigError."""
    import numpy as np

    from pipeline.forcetrace import read_force_csv

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "force.csv"
        path.write_bytes(data)
        try:
            trace = read_force_csv(path)
        except DetwaveError as exc:
            assert exc.where, "the error names no file"
            return f"rejected: {type(exc).__name__}"
    t = np.asarray(trace.time_s, float)
    f = np.asarray(trace.force_n, float)
    assert len(t) == len(f) >= 2
    assert np.all(np.isfinite(t)) and np.all(np.isfinite(f)), "non-finite samples accepted"
    assert np.all(np.diff(t) > 0), "time not increasing"
    return "accepted"


CSV_TOKEN = st.one_of(
    st.sampled_from(["0", "0.001", "1e-3", "-1", "nan", "inf", "1e999", "abc", "", " ", "1,5",
                     "time_s", "force_n", "t [ms]", "F (mN)", "s", "kN", "1_000", "0x10", "٣"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=6),
)
RANDOM_LINES = st.lists(st.lists(CSV_TOKEN, min_size=0, max_size=4), max_size=8)


def _valid_lines(args):
    """A plausible trace (header, increasing times) with at most one damaged token."""
    n, dt, damage = args
    lines = [["time_s", "force_n"]] + [[repr(k * dt), repr(1.0 + 0.1 * k)] for k in range(n)]
    if damage is not None:
        row, col, tok = damage
        line = lines[row % len(lines)]
        line[col % len(line)] = tok
    return lines


VALID_LINES = st.tuples(st.integers(0, 8), st.sampled_from([1e-4, 1e-3, 0.0, -1e-3, 1e300]),
                        st.one_of(st.none(), st.tuples(st.integers(0, 9), st.integers(0, 1),
                                                       CSV_TOKEN))).map(_valid_lines)
CSV_LINES = st.one_of(RANDOM_LINES, VALID_LINES)


def force_csv_bytes(lines, sep=",") -> bytes:
    return ("\n".join(sep.join(tok) for tok in lines) + "\n").encode("utf-8", "surrogatepass")


def target_force_text(data: bytes) -> str:
    return run_force_csv(data)


def target_force_lines(args) -> str:
    lines, sep = args
    return run_force_csv(force_csv_bytes(lines, sep))


TARGETS = {
    "config_text": (lambda: st.text(max_size=200), target_config_text),
    "config_bytes": (lambda: st.binary(max_size=200), target_config_bytes),
    "config_flat": (lambda: FLAT_TOML, target_config_flat),
    "config_mutated": (lambda: BYTE_MUTS, target_config_mutated),
    "force_csv_bytes": (lambda: st.binary(max_size=200), target_force_text),
    "force_csv_lines": (lambda: st.tuples(CSV_LINES, st.sampled_from([",", ";", "\t", " "])),
                        target_force_lines),
}


# ---- the CI profile ----------------------------------------------------------

def test_valid_config_is_accepted():
    from pipeline.config import load_config

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "recording.toml"
        p.write_bytes(VALID_BYTES)
        cfg = load_config(p)
    check_accepted(cfg, p)
    assert cfg["pixel_size_um"] == 2.8 and cfg["sliding_direction"] == "+x"


@CI
@given(st.text(max_size=200))
@example("pixel_size_um = 2.8\npixel_size_um = 3.0\n")   # duplicate key
@example("\ufeffpixel_size_um = 2.8\n")                  # UTF-8 BOM
def test_fuzz_config_text(text):
    target_config_text(text)


@CI
@given(st.binary(max_size=200))
@example(b"\xff\xfe p\x00i\x00")                         # UTF-16 file
def test_fuzz_config_bytes(data):
    target_config_bytes(data)


@CI
@given(FLAT_TOML)
@example({"bit_depth": True})
@example({"nu": float("nan")})
@example({"pixel_size_um": 2**63 - 1})
@example({"frame_interval_ms": 1e-300})
@example({"sliding_direction": "+X"})
@example({"description": 5})
@example({"nu": [0.3]})
def test_fuzz_config_flat(entries):
    target_config_flat(entries)


@CI
@given(BYTE_MUTS)
def test_fuzz_config_mutated(muts):
    target_config_mutated(muts)


@CI
@given(st.binary(max_size=200))
@example(b"time_s,force_n\n0,1\n")
@example(b"\xef\xbb\xbftime_s,force_n\n0,1\n0.1,2\n")
def test_fuzz_force_csv_bytes(data):
    target_force_text(data)


@CI
@given(st.tuples(CSV_LINES, st.sampled_from([",", ";", "\t", " "])))
@example(([["0", "1"], ["1e999", "2"]], ","))
@example(([["t [ms]", "F (mN)"], ["0", "1"], ["1", "2"]], ","))
def test_fuzz_force_csv_lines(args):
    target_force_lines(args)
