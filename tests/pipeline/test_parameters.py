"""pipeline.parameters: the one table of analysis parameters, and what is derived from it.

Compared with: the documented lab units (1 µm = 1e-6 m ...), the keys a user
writes in recording.toml, the flags a user types, and the messages they get.
"""
from __future__ import annotations

import argparse
import math

import pytest

from pipeline import config, parameters as P
from pipeline.cli import build_parser
from pipeline.errors import ConfigError, MetadataError, ParameterError


def _parses(argv: list[str]) -> bool:
    try:
        build_parser().parse_args(argv)
    except SystemExit:
        return False
    return True


_EXAMPLE = {"number": "1", "integer": "12", "direction": "-x", "path": "force.csv", "fractions": "0.2,0.8",
            "rows": "20,30", "frames": "10:90", "crop": "0:64,0:32"}


# the lab units by their definition, independent of the table's exponents
LAB = {"µm": 1e-6, "ms": 1e-3, "mm/s": 1e-3, "MPa": 1e6, "mm²": 1e-6, "kPa": 1e3, "bits": 1.0, "": 1.0}


@pytest.mark.parametrize("name", [n for n, p in P.SPECS.items() if p.kind == "number"])
def test_to_si_is_the_lab_unit_by_its_definition(name):
    p = P.SPECS[name]
    for lab in (0.1, 2.5, 2.8, 7.0, 123.456):
        # the table's exact power of ten against the unit's definition: the two roundings
        # (of 10**k and of the product) differ by at most an ulp or two
        assert math.isclose(P.to_si(p, lab), lab * LAB[p.lab_unit], rel_tol=4e-16)


def test_a_micrometre_value_is_the_double_a_user_would_write_in_si():
    # 2.5 µm must be the double the literal 2.5e-06 denotes (a correctly rounded division):
    # the same number, whichever of flag, recording.toml or argument gave it
    assert P.to_si(P.SPECS["pixel_size_m"], 2.5).hex() == (2.5e-06).hex()
    assert config.config_to_si({"pixel_size_um": 2.8})["pixel_size_m"].hex() == \
        P.kwargs_from_flags(argparse.Namespace(pixel_size_um=2.8), ["pixel_size_m"])["pixel_size_m"].hex()


def test_recording_toml_keys_are_the_table_keys():
    assert set(config.KEYS) == {p.toml_key for p in P.SPECS.values() if p.toml_key}
    assert {p.toml_key for p in P.SPECS.values() if p.toml_key} >= {"pixel_size_um", "frame_interval_ms",
                                                                     "v0_mm_s", "shear_force_csv"}


@pytest.mark.parametrize("command", ["analyze", "batch"])
@pytest.mark.parametrize("name", [n for n, p in P.SPECS.items() if p.flag])
def test_every_flag_of_the_table_is_an_option_of_the_command(command, name, capsys):
    p = P.SPECS[name]
    argv = [command, "rec.tif", "--out", "o", "--config", "r.toml", "-q"]
    assert _parses(argv + [f"{p.flag}={_EXAMPLE[p.kind]}"]), capsys.readouterr().err
    assert not _parses(argv + [f"{p.flag}x=1"])      # and argparse still refuses what is not a flag


@pytest.mark.parametrize("name", [n for n, p in P.SPECS.items() if p.kind == "number" and p.toml_key and p.flag])
def test_flag_and_recording_toml_accept_the_same_range(name, tmp_path):
    """Just inside and just outside each end of the range: the flag check and the file check agree."""
    p = P.SPECS[name]
    inside = [p.low if p.low_inclusive else p.low * (1 + 1e-9) + 1e-300, p.high]
    outside = [p.high * (1 + 1e-9), (p.low if not p.low_inclusive else p.low * (1 - 1e-9) - 1e-300)]
    for value in inside:
        assert P.check_parameter(name, value, p.flag, lab=True) == value
        assert config.validate_config({p.toml_key: value})[p.toml_key] == value
    for value in outside:
        with pytest.raises(ParameterError, match=p.flag):
            P.check_parameter(name, value, p.flag, lab=True)
        with pytest.raises(ConfigError, match=p.toml_key):
            config.validate_config({p.toml_key: value})


def test_si_argument_range_is_the_lab_range_converted():
    with pytest.raises(ParameterError, match="must be at least 1e-09"):
        P.check_parameter("v0_m_s", 1e-12)          # below 1 nm/s: the theory's V0/c underflows
    with pytest.raises(ParameterError, match="must be positive"):
        P.check_parameter("v0_m_s", -1.0)
    assert P.check_parameter("v0_m_s", 1e-9) == 1e-9


@pytest.mark.parametrize("value, words", [("abc", "integer"), (12.5, "integer"), (0, "integer"), (33, "integer")])
def test_bit_depth_flag(value, words):
    with pytest.raises(ParameterError, match=words):
        P.check_parameter("bit_depth", value, "--bit-depth", lab=True)


def test_bit_depth_from_a_flag_is_an_integer():
    assert P.kwargs_from_flags(argparse.Namespace(bit_depth=12.0), ["bit_depth"]) == {"bit_depth": 12}


@pytest.mark.parametrize("key, close", [("pixel_size", "pixel_size_um"), ("frame_interval", "frame_interval_ms"),
                                        ("v0_mm", "v0_mm_s"), ("shear_force", "shear_force_csv")])
def test_unknown_toml_key_says_did_you_mean(tmp_path, key, close):
    toml = tmp_path / "recording.toml"
    toml.write_text(f"{key} = 1\n", encoding="utf-8")
    with pytest.raises(ConfigError) as e:
        config.load_config(toml)
    msg = str(e.value)
    assert f"did you mean '{close}'" in msg and str(toml) in msg and f"'{key}'" in msg and "\n" not in msg


@pytest.mark.parametrize("key", ["camera_model", "frame_rate_hz"])   # a rate is no frame interval
def test_unknown_toml_key_far_from_any_has_no_guess(key):
    with pytest.raises(ConfigError) as e:
        config.validate_config({key: 1})
    assert "did you mean" not in str(e.value) and "known keys" in str(e.value)


def test_every_missing_required_value_is_named_at_once(tmp_path):
    """A recording without pixel size and frame interval: one error naming both, with how to give each."""
    import numpy as np
    import tifffile

    from pipeline.analysis import analyze

    rec = tmp_path / "rec.tif"
    tifffile.imwrite(rec, np.zeros((6, 8, 16), np.uint16), photometric="minisblack")
    with pytest.raises(MetadataError) as e:
        analyze(rec, progress=False, workers=1)
    msg = str(e.value)
    for words in ("pixel size", "frame interval", "--pixel-size-um", "--frame-interval-ms",
                  "pixel_size_um = ...", "frame_interval_ms = ...", str(rec)):
        assert words in msg, words


def test_one_missing_value_is_named_alone(tmp_path):
    import numpy as np
    import tifffile

    from pipeline.analysis import analyze

    rec = tmp_path / "rec.tif"
    tifffile.imwrite(rec, np.zeros((6, 8, 16), np.uint16), photometric="minisblack")
    with pytest.raises(MetadataError, match="the frame interval is unknown: give --frame-interval-ms") as e:
        analyze(rec, pixel_size_m=2e-6, progress=False, workers=1)
    assert "pixel size" not in str(e.value)


def test_summary_names_the_advertised_flags_and_keys():
    """PARAMETERS, the view summary.json reports, follows the table."""
    for name, (unit, default, flag, key) in P.PARAMETERS.items():
        p = P.SPECS[name]
        assert (unit, default, key) == (p.unit, p.default, p.toml_key)
        assert flag == (p.flag if p.advertised else None)
