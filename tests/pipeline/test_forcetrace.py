"""pipeline.forcetrace: reading shear-force files and the stick-phase stress.

References: hand-written or generated files with known values (in SI: 1 lbf =
4.4482216152605 N and 1 kgf = 9.80665 N exactly, by definition of the units);
the stick-phase stress of a linear ramp (closed form). Also: columns read by
their header names and units, inputs read with limits, bounded excerpts, and
the warning for a trace that misses the waves (issue 12: M2, M3, L7, the force
half of L2).
"""
import io
import os
import threading
import warnings

import numpy as np
import pytest

from pipeline.errors import ConfigError, DetwaveWarning
from pipeline.forcetrace import (FORCE_CSV_MAX_BYTES, FORCE_CSV_MAX_LINE, ForceTrace, read_force_csv,
                                 stick_phase_stress)


@pytest.mark.parametrize("text,t,f", [
    ("time_s,force_n\n0,0.5\n0.001,0.75\n", [0, 0.001], [0.5, 0.75]),
    ("0 0.5\n0.001 0.75\n", [0, 0.001], [0.5, 0.75]),                       # plain two columns
    ("# Kistler 9254\nt [ms];Fx [mN]\n0;500\n1;750\n", [0, 0.001], [0.5, 0.75]),
    ("Time (s)\tShear force (N)\n0\t0.5\n0.001\t0.75\n", [0, 0.001], [0.5, 0.75]),
    ("time_s,force_n,normal_n\n0,0.5,0.05\n0.001,0.75,0.05\n", [0, 0.001], [0.5, 0.75]),  # extra columns ignored
])
def test_reads_common_layouts(tmp_path, text, t, f):
    p = tmp_path / "force.csv"
    p.write_text(text, encoding="utf-8")
    tr = read_force_csv(p)
    np.testing.assert_allclose(tr.time_s, t)
    np.testing.assert_allclose(tr.force_n, f)
    assert tr.source == str(p)


@pytest.mark.parametrize("text,line,fragment", [
    ("time_s,force_n\n0,1\n0.001,abc\n", 3, "two numbers"),
    ("time_s,force_n\n0,1\n0.001\n", 3, "two numbers"),
    ("time_s,force_n\n0.002,1\n0.001,1\n", 3, "does not increase"),
    ("time_s,force_n\n0,1\n0.001,inf\n", 3, "finite"),
    ("t [fortnight],F [N]\n0,1\n", 1, "unknown time unit"),
    ("t [s],F [dyn]\n0,1\n", 1, "unknown force unit"),
    ("time_hours,force_n\n0,1\n", 1, "unknown time unit 'hours'"),
    ("time_s\n0.0\n0.001\n", 1, "header or two numbers"),
])
def test_malformed_names_file_and_line(tmp_path, text, line, fragment):
    p = tmp_path / "bad force.csv"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as ei:
        read_force_csv(p)
    assert ei.value.where == str(p)
    assert f"line {line}:" in ei.value.problem and fragment in ei.value.problem


@pytest.mark.parametrize("content,fragment", [(b"", "at least two"), (bytes(range(256)) * 4, "not a text file"),
                                              (None, "not found")])
def test_empty_binary_missing(tmp_path, content, fragment):
    p = tmp_path / "f.csv"
    if content is not None:
        p.write_bytes(content)
    with pytest.raises(ConfigError, match=fragment):
        read_force_csv(p)


def test_stick_phase_stress_is_the_end_of_the_ramp():
    # force ramps 0 -> 1 N over each 1 s stick phase, drops during the 0.1 s waves: the stress
    # that loads the interface when a wave sets off is the ramp's end (closed form: f = mod(t, 1.1))
    t = np.arange(0, 3.0001, 0.001)
    f = np.mod(t, 1.1) / 1.0
    tr = ForceTrace(t, f)
    starts, ends = np.array([2.2, 1.0]), np.array([2.3, 1.1])   # unordered on purpose
    area = 2e-5
    got = stick_phase_stress(tr, area, starts, ends)
    # wave at 1.0: stick phase [0, 1.0], the ramp reaches 1.0 N
    assert got[1] == pytest.approx(1.0 / area, rel=1e-3)
    # wave at 2.2: stick phase [1.1, 2.2] (after the first wave), the ramp reaches 1.1 N (the
    # phase's first samples sit on the drop of the previous ramp and tilt the line by ~0.4 %)
    assert got[0] == pytest.approx(1.1 / area, rel=6e-3)


def test_stick_phase_stress_error_covers_the_noise():
    # a noisy ramp: over many noise draws, the error bars cover the true end-of-ramp stress as
    # often as a normal standard error should (independent check: the known ramp)
    from pipeline.forcetrace import stick_phase_stress_stderr

    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 200)
    z = []
    for _ in range(2000):
        tr = ForceTrace(t, 0.2 + 0.8 * t + rng.normal(0, 0.02, t.size))
        got = stick_phase_stress(tr, 1.0, [0.9], [0.95])[0]
        se = stick_phase_stress_stderr(tr, 1.0, [0.9], [0.95])[0]
        z.append((got - (0.2 + 0.8 * 0.9)) / se)
    # 95 % expected; ±2.5 binomial standard deviations of 2000 draws
    assert 0.938 <= np.mean(np.abs(z) < 1.96) <= 0.962


def test_stick_phase_outside_trace_is_nan():
    tr = ForceTrace(np.linspace(10, 11, 11), np.ones(11))
    with pytest.warns(DetwaveWarning, match="never overlaps"):
        assert np.isnan(stick_phase_stress(tr, 1e-4, [0.5], [0.6])[0])


LONG = 100   # rows of the long variant of each file: the numpy fast path reads it (>= 64 rows)


def _file(tmp_path, header, rows, name="force.csv"):
    p = tmp_path / name
    p.write_text(header + "\n" + "".join(r + "\n" for r in rows), encoding="utf-8")
    return p


@pytest.mark.parametrize("header,row,t_si,f_si", [
    ("time_h,force_n", "{t},2", 3600.0, 2.0),
    ("time_min,force_n", "{t},2", 60.0, 2.0),
    ("t [h],F [N]", "{t},2", 3600.0, 2.0),
    ("t (min); Fx (mN)", "{t};2", 60.0, 2e-3),
    ("time_s,force_lbf", "{t},2", 1.0, 2 * 4.4482216152605),
    ("time_s,force_kgf", "{t},2", 1.0, 2 * 9.80665),
    ("force_n,time_s", "2,{t}", 1.0, 2.0),                        # swapped order, read by name
    ("Fx [kN]\tt [ms]", "2\t{t}", 1e-3, 2e3),
    ("normal_n,time_s,shear_force_n", "9,{t},2", 1.0, 2.0),      # force column found among others
])
@pytest.mark.parametrize("n_rows", [3, LONG])
def test_columns_by_header_name_and_unit(tmp_path, header, row, t_si, f_si, n_rows):
    rows = [row.format(t=k) for k in range(n_rows)]
    tr = read_force_csv(_file(tmp_path, header, rows))
    # a unit factor is one multiplication: relative 1e-15 is a few ulps
    np.testing.assert_allclose(tr.time_s, np.arange(n_rows) * t_si, rtol=1e-15)
    np.testing.assert_allclose(tr.force_n, np.full(n_rows, f_si), rtol=1e-15)


@pytest.mark.parametrize("header,unit", [("time_hours,force_n", "hours"), ("t [d],F [N]", "d"),
                                         ("time_s,force_dyn", "dyn"), ("t [s],F [lb]", "lb")])
@pytest.mark.parametrize("n_rows", [3, LONG])
def test_unknown_unit_is_refused_naming_it(tmp_path, header, unit, n_rows):
    p = _file(tmp_path, header, [f"{k},2" for k in range(n_rows)])
    with pytest.raises(ConfigError, match=f"line 1: unknown (time|force) unit '{unit}'"):
        read_force_csv(p)


def test_fifo_device_and_proc_are_refused_at_once(tmp_path):
    fifo = tmp_path / "force.fifo"
    os.mkfifo(fifo)
    result = {}

    def read(path):
        try:
            read_force_csv(path)
        except ConfigError as exc:
            result[path] = str(exc)

    for path in (str(fifo), "/dev/zero", "/proc/self/environ"):
        th = threading.Thread(target=read, args=(path,), daemon=True)
        th.start()
        th.join(10)      # each is refused before a byte is read: far less than 10 s, never a hang
        assert not th.is_alive(), f"{path}: still reading"
    assert "FIFO" in result[str(fifo)] and "regular files only" in result[str(fifo)]
    assert "pseudo-file" in result["/dev/zero"] and "pseudo-file" in result["/proc/self/environ"]
    assert "PATH=" not in result["/proc/self/environ"]


def test_too_large_file_and_too_long_line(tmp_path):
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:        # sparse: the size is known without writing it
        fh.truncate(FORCE_CSV_MAX_BYTES + 1)
    with pytest.raises(ConfigError, match="more than the 128 MiB"):
        read_force_csv(big)
    token = "7" * (FORCE_CSV_MAX_LINE + 5)
    p = _file(tmp_path, "time_s,force_n", ["0,1", f"0.1,{token}", "0.2,1"])
    with pytest.raises(ConfigError) as info:
        read_force_csv(p)
    msg = str(info.value)
    assert f"line 3 has {FORCE_CSV_MAX_LINE + 9} characters" in msg and len(msg) < 300


def test_bad_token_is_quoted_short_and_escaped(tmp_path):
    token = "x" * 1_000_000 + "\x1b[2J\x07"     # a 1 MB token ending in "clear screen", bell
    p = _file(tmp_path, "time_s,force_n", ["0,1", f"0.1,{token[-9000:]}"])
    with pytest.raises(ConfigError) as info:
        read_force_csv(p)
    msg = str(info.value)
    assert len(msg) < len(str(p)) + 200 and "\x1b" not in msg and "\x07" not in msg
    assert "\\x1b" in msg and "characters" in msg


def test_trace_that_never_overlaps_the_waves_warns(tmp_path):
    """L2: a trace recorded on another clock (t = 100..101 s) leaves every wave without τ_r/G;
    the warning names the file and both time ranges."""
    tr = ForceTrace(np.linspace(100, 101, 11), np.ones(11), source=str(tmp_path / "kistler.csv"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = stick_phase_stress(tr, 1e-4, [0.5, 0.7], [0.6, 0.8])
    assert np.isnan(out).all()
    msgs = [str(w.message) for w in caught if issubclass(w.category, DetwaveWarning)]
    assert len(msgs) == 1 and "never overlaps" in msgs[0], msgs
    assert "kistler.csv" in msgs[0] and "t = 100 .. 101 s" in msgs[0] and "t = 0.5 .. 0.8 s" in msgs[0]
    assert "\n" not in msgs[0] and "--shear-force" in msgs[0]
    # a trace covering the waves gives no warning
    tr = ForceTrace(np.linspace(0, 1, 11), np.ones(11))
    with warnings.catch_warnings():
        warnings.simplefilter("error", DetwaveWarning)
        assert np.isfinite(stick_phase_stress(tr, 1e-4, [0.5], [0.6])).all()


# --- generated files as a DAQ writes them (long enough for the reader's vectorised path)
N = 500
_T = np.arange(N) * 1e-4
_F = 4.5 + 0.5 * np.sin(300 * _T)


def _daq_text(header, sep, fmt, t_unit=1.0, f_unit=1.0):
    rows = [sep.join([fmt.format(a / t_unit), fmt.format(b / f_unit)]) for a, b in zip(_T, _F)]
    return ((header + "\n") if header else "") + "\n".join(rows) + "\n"


@pytest.mark.parametrize("header,sep,t_unit,f_unit", [
    ("time_s,force_n", ",", 1.0, 1.0), ("t [ms]; F [mN]", ";", 1e-3, 1e-3), ("time\tforce", "\t", 1.0, 1.0),
    ("", ",", 1.0, 1.0), ("time_s force_N", " ", 1.0, 1.0), ("Time (us), Fx (kN)", ", ", 1e-6, 1e3),
])
@pytest.mark.parametrize("fmt,rel", [("{:.6f}", 0.0), ("{:.17g}", 1e-15), ("{:+.3e}", 5e-4)])
def test_generated_files_read_back_their_values(header, sep, t_unit, f_unit, fmt, rel):
    """The values written, back in SI, to the rounding of the written format: half a unit
    of its last digit (6 decimals: 5e-7 of the unit; 4 significant digits: 5e-4 relative;
    17 digits: exact but for the unit's multiplication, 1e-15)."""
    got = read_force_csv(io.StringIO(_daq_text(header, sep, fmt, t_unit, f_unit)))
    assert got.time_s.size == N
    for have, want, unit in ((got.time_s, _T, t_unit), (got.force_n, _F, f_unit)):
        atol = 0.5e-6 * unit * (1 + 1e-9) if fmt == "{:.6f}" else 0.0
        np.testing.assert_allclose(have, want, rtol=rel + 1e-15, atol=atol)


@pytest.mark.parametrize("mutate,outcome", [
    (lambda L: L[:40] + ["0.1, abc"] + L[40:], "line 41: expected two numbers (time, force), got '0.1, abc'"),
    (lambda L: L[:40] + [L[39]] + L[40:], "line 41: time 0.0038 s does not increase (previous 0.0038 s)"),
    (lambda L: L[:40] + ["0.5, nan"] + L[40:], "line 41: time and force must be finite numbers, got '0.5, nan'"),
    (lambda L: ["0.0, 1.0, abc"] + L[1:], "line 1: expected a header or two numbers (time, force)"),
    (lambda L: ["time_s, force_furlong"] + L[1:], "line 1: unknown force unit 'furlong'"),
    (lambda L: L[:10] + ["0.00095; 4.6"] + L[10:], "line 12: time 0.0009 s does not increase"),
    (lambda L: L[:1] + ["# a comment"] + L[1:], None),               # comments are skipped
    (lambda L: L[:20] + ["   ", ""] + L[20:], None),                  # so are blank lines
])
def test_unusual_lines_in_a_long_file(mutate, outcome):
    """An unusual line among many: the error names its line (as in a short file), or it is skipped."""
    lines = mutate(_daq_text("time_s, force_n", ", ", "{:.6f}").splitlines())
    if outcome is None:
        got = read_force_csv(io.StringIO("\n".join(lines)))
        np.testing.assert_allclose(got.force_n, _F, atol=0.5e-6 * (1 + 1e-9), rtol=0)
        return
    with pytest.raises(ConfigError) as info:
        read_force_csv(io.StringIO("\n".join(lines)))
    assert outcome in info.value.problem
