"""recording.toml: validation naming the key, conversion to SI, where the sidecar is found."""
from __future__ import annotations

import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.config import KEYS, config_to_si, find_sidecar, load_config, validate_config
from pipeline.errors import ConfigError

FULL = """
pixel_size_um = 2.5
frame_interval_ms = 0.1
bit_depth = 12
v0_mm_s = 0.5
sliding_direction = "-x"
nu = 0.49
shear_modulus_mpa = 0.3
contact_area_mm2 = 12
normal_stress_kpa = 40.0
tip_length_um = 0.25
shear_force_csv = "force/kistler.csv"
description = "PDMS on glass, Ø 25 mm lens"
lines = [0.2, 0.5, 0.8]
line_rows = "20, 32"
roi_file = "rois/RoiSet.zip"
frames = "100:"
crop = "0:512,16:80"
"""


def _write(tmp_path, text, name="recording.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _force_file(folder, name="force/kistler.csv"):
    p = folder / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("time_s,force_n\n0,1\n0.001,1\n", encoding="utf-8")
    return p


def test_full_file_and_si_conversion(tmp_path):
    force = _force_file(tmp_path)
    rois = _force_file(tmp_path, "rois/RoiSet.zip")   # only its existence is checked here
    cfg = load_config(_write(tmp_path, FULL))
    assert set(cfg) == set(KEYS)
    assert cfg["bit_depth"] == 12 and isinstance(cfg["bit_depth"], int)
    assert isinstance(cfg["contact_area_mm2"], float)
    si = config_to_si(cfg)
    # conversions written out by hand: 1 µm = 1e-6 m, 1 ms = 1e-3 s, 1 mm/s = 1e-3 m/s, 1 MPa = 1e6 Pa,
    # 1 mm² = 1e-6 m², 1 kPa = 1e3 Pa, 0.25 µm = 2.5e-7 m
    assert si["pixel_size_m"] == pytest.approx(2.5e-6)
    assert si["frame_interval_s"] == pytest.approx(1e-4)
    assert si["v0_m_s"] == pytest.approx(5e-4)
    assert si["shear_modulus_pa"] == pytest.approx(3e5)
    assert si["contact_area_m2"] == pytest.approx(12e-6)
    assert si["normal_stress_pa"] == pytest.approx(4e4)
    assert si["tip_length_m"] == pytest.approx(0.25e-6)
    assert si["sliding_sign"] == -1 and si["nu"] == 0.49 and si["bit_depth"] == 12
    assert si["description"].startswith("PDMS")
    # steering keys: parsed, normalised; the ROI file's path made absolute like the force trace's
    assert si["lines"] == (0.2, 0.5, 0.8) and si["line_rows"] == (20.0, 32.0)
    assert si["frames"] == "100:" and si["crop"] == "0:512,16:80"
    assert si["roi"] == str(rois.resolve())
    # the relative path is taken from the TOML file's folder, returned absolute
    assert si["shear_force_path"] == str(force.resolve())
    assert config_to_si({"sliding_direction": "+x"}) == {"sliding_sign": 1}
    assert config_to_si({}) == {}


def test_empty_file_is_fine(tmp_path):
    assert load_config(_write(tmp_path, "# nothing\n")) == {}


@pytest.mark.parametrize("line, key", [
    ("pixel_size = 2.5", "pixel_size"),
    ("Pixel_Size_um = 2.5", "Pixel_Size_um"),
    ("[camera]\nbit_depth = 12", "camera"),
])
def test_unknown_key_is_named(tmp_path, line, key):
    with pytest.raises(ConfigError, match=f"'{key}'|\\[{key}\\]") as e:
        load_config(_write(tmp_path, line + "\n"))
    assert "recording.toml" in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("line, key, words", [
    ('pixel_size_um = "2.5"', "pixel_size_um", "must be a number"),
    ("bit_depth = 12.0", "bit_depth", "integer"),
    ("bit_depth = true", "bit_depth", "integer"),
    ("v0_mm_s = [1, 2]", "v0_mm_s", "must be a number"),
    ("sliding_direction = 'x'", "sliding_direction", r'\+x'),
    ("sliding_direction = 1", "sliding_direction", r'\+x'),
    ("description = 3", "description", "string"),
    ("pixel_size_um = nan", "pixel_size_um", "finite"),
    ("frame_interval_ms = inf", "frame_interval_ms", "finite"),
    ("pixel_size_um = 0", "pixel_size_um", "range"),
    ("pixel_size_um = -2.5", "pixel_size_um", "range"),
    ("pixel_size_um = 1e9", "pixel_size_um", "range"),
    ("frame_interval_ms = 0.0", "frame_interval_ms", "range"),
    ("v0_mm_s = 0", "v0_mm_s", "positive"),
    ("v0_mm_s = -0.5", "v0_mm_s", "positive"),
    ("v0_mm_s = 1e7", "v0_mm_s", "range"),
    ("nu = 0.7", "nu", "range"),
    ("nu = -0.1", "nu", "range"),
    ("shear_modulus_mpa = 0", "shear_modulus_mpa", "positive"),
    ("contact_area_mm2 = -1", "contact_area_mm2", "positive"),
    ("normal_stress_kpa = 1e12", "normal_stress_kpa", "range"),
    ("bit_depth = 0", "bit_depth", "range"),
    ("bit_depth = 64", "bit_depth", "range"),
])
def test_bad_values_name_the_key(tmp_path, line, key, words):
    with pytest.raises(ConfigError, match=words) as e:
        load_config(_write(tmp_path, line + "\n"))
    assert f"'{key}'" in str(e.value) and "\n" not in str(e.value)


def test_shear_force_csv_relative_to_the_toml_folder_not_the_cwd(tmp_path, monkeypatch):
    d = tmp_path / "run1"
    d.mkdir()
    force = _force_file(d, "shear_force.csv")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    cfg = load_config(_write(d, 'shear_force_csv = "shear_force.csv"\n'))
    assert cfg["shear_force_csv"] == str(force.resolve())
    # an absolute path inside the TOML's folder is kept as it is
    inside = _force_file(d / "forces", "abs.csv")
    cfg = load_config(_write(d, f'shear_force_csv = "{inside.as_posix()}"\n'))
    assert cfg["shear_force_csv"] == str(inside)


@pytest.mark.parametrize("target", ["parent", "absolute", "proc", "symlink"])
def test_toml_may_not_name_a_file_outside_its_folder(tmp_path, target):
    """Issue 12 M1: a shipped recording.toml cannot make detwave read files elsewhere
    (/proc/self/environ, ../secret), not even through a symbolic link inside its folder;
    the refusal quotes the value the TOML holds, never the file's content."""
    d = tmp_path / "run1"
    d.mkdir()
    secret = tmp_path / "secret.csv"
    secret.write_text("PASSWORD=hunter2\n", encoding="utf-8")
    value = {"parent": "../secret.csv", "absolute": secret.as_posix(), "proc": "/proc/self/environ",
             "symlink": "link.csv"}[target]
    if target == "symlink":
        (d / "link.csv").symlink_to(secret)
    with pytest.raises(ConfigError, match="outside the folder of this TOML file") as e:
        load_config(_write(d, f'shear_force_csv = "{value}"\n'))
    assert "hunter2" not in str(e.value) and "--shear-force" in str(e.value)


@pytest.mark.parametrize("value, words", [
    ('"missing.csv"', "not found"),
    ('"sub"', "folder"),
    ('""', "must name a file"),
    ("3", "string"),
])
def test_bad_shear_force_csv_names_key_and_path(tmp_path, value, words):
    (tmp_path / "sub").mkdir()
    with pytest.raises(ConfigError, match=words) as e:
        load_config(_write(tmp_path, f"shear_force_csv = {value}\n"))
    msg = str(e.value)
    assert "'shear_force_csv'" in msg and "recording.toml" in msg and "\n" not in msg
    if words in ("not found", "folder"):
        assert str(tmp_path / value.strip('"')) in msg  # the resolved path, so the user sees where it looked


def test_edges_that_are_valid(tmp_path):
    cfg = load_config(_write(tmp_path, "nu = 0.5\nbit_depth = 16\npixel_size_um = 0.1\n"))
    assert cfg == {"nu": 0.5, "bit_depth": 16, "pixel_size_um": 0.1}
    assert load_config(_write(tmp_path, "nu = 0\n"))["nu"] == 0.0


def test_not_toml(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML") as e:
        load_config(_write(tmp_path, "pixel_size_um = = 2\n"))
    assert "\n" not in str(e.value)


def test_not_utf8(tmp_path):
    p = tmp_path / "recording.toml"
    p.write_bytes(b"description = '\xff\xfe'\n")
    with pytest.raises(ConfigError, match="UTF-8"):
        load_config(p)


def test_missing_and_folder(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "recording.toml")
    with pytest.raises(ConfigError, match="folder"):
        load_config(tmp_path)


def test_non_ascii_path(tmp_path):
    d = tmp_path / "Versuch ü 1"
    d.mkdir()
    assert load_config(_write(d, "pixel_size_um = 1.25\n"))["pixel_size_um"] == 1.25


def test_find_sidecar(tmp_path):
    rec_dir = tmp_path / "rec"
    rec_dir.mkdir()
    f = rec_dir / "stack.tif"
    f.write_bytes(b"")
    assert find_sidecar(f) is None and find_sidecar(rec_dir) is None
    _write(tmp_path, "nu = 0.5\n")
    assert find_sidecar(rec_dir) == tmp_path / "recording.toml"  # a folder looks in its parent too
    assert find_sidecar(f) is None  # a file looks only in its own folder
    _write(rec_dir, "nu = 0.5\n")
    assert find_sidecar(rec_dir) == rec_dir / "recording.toml"
    assert find_sidecar(f) == rec_dir / "recording.toml"
    assert find_sidecar(rec_dir / "img_*.tif") == rec_dir / "recording.toml"


_values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6), st.booleans(),
                    st.text(max_size=5), st.lists(st.integers(), max_size=2))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cfg=st.dictionaries(st.sampled_from(list(KEYS) + ["pixel", "bitdepth"]), _values, max_size=4))
def test_fuzzed_configs_validate_or_raise_config_error(cfg):
    """Any dict either validates (and converts to SI) or raises ConfigError: nothing else."""
    try:
        out = validate_config(cfg)
    except ConfigError as e:
        assert "\n" not in str(e)
        return
    assert set(out) == set(cfg)
    config_to_si(out)


@settings(max_examples=80, deadline=None)
@given(text=st.text(max_size=60))
def test_fuzzed_toml_text(text):
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return
    try:
        validate_config(data)
    except ConfigError:
        pass


def test_the_documented_ranges_are_the_table_ranges():
    """The key table of pipeline.config's docstring (what a user reads) against pipeline.parameters."""
    import re

    import pipeline.config as C
    from pipeline.parameters import BY_KEY

    for key, p in BY_KEY.items():
        line = next(row for row in C.__doc__.splitlines() if row.startswith(f"``{key}``"))
        if p.kind not in ("number", "integer"):
            continue
        numbers = re.findall(r"(>\s*)?(\d+(?:\.\d+)?(?:e[-+]?\d+)?) \.\. (\d+(?:\.\d+)?(?:e[-+]?\d+)?)\s*$", line)
        assert numbers, line
        exclusive, low, high = numbers[0]
        assert (float(low), float(high), not exclusive) == (p.low, p.high, p.low_inclusive), key


@pytest.mark.parametrize("line, message", [
    ("lines = [0.5, 2.0]", "key 'lines': 2 is not inside the strip"),
    ("lines = 0.5", "key 'lines': must be comma-separated fractions"),
    ('frames = "10"', "key 'frames': '10' is not START:STOP"),
    ('crop = "0:10"', "key 'crop': '0:10' is not X0:X1,Y0:Y1"),
    ('roi_file = "nowhere.zip"', "key 'roi_file'"),
])
def test_bad_steering_keys_name_the_file_and_the_key(tmp_path, line, message):
    path = _write(tmp_path, line + "\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert str(path) in str(err.value) and message in str(err.value)
