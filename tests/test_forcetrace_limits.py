"""pipeline.forcetrace: columns read by their header names and units, inputs read with
limits, bounded excerpts, and the warning for a trace that misses the waves (issue 12:
M2, M3, L7, the force half of L2).

References: hand-written files whose values in SI are known (1 lbf = 4.4482216152605 N
and 1 kgf = 9.80665 N exactly, by definition of the units).
"""
import os
import threading
import warnings

import numpy as np
import pytest

from pipeline.errors import ConfigError, DetwaveWarning
from pipeline.forcetrace import (FORCE_CSV_MAX_BYTES, FORCE_CSV_MAX_LINE, ForceTrace, read_force_csv,
                                 stick_phase_stress)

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
