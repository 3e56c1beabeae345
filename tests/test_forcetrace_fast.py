"""pipeline.forcetrace: the numpy fast path of read_force_csv gives exactly what the
line-by-line parser gives (the reference: pipeline.forcetrace._parse_lines), on the
formats a DAQ writes; anything unusual falls back to the line parser, so its error
messages (naming the line) are unchanged."""
import io

import numpy as np
import pytest

from pipeline.errors import ConfigError
from pipeline.forcetrace import _parse_fast, _parse_lines, read_force_csv

N = 500
_t = np.arange(N) * 1e-4
_f = 4.5 + 0.5 * np.sin(300 * _t)


def _text(header, sep, fmt="{:.6f}"):
    rows = [sep.join([fmt.format(a), fmt.format(b)]) for a, b in zip(_t, _f)]
    return ((header + "\n") if header else "") + "\n".join(rows) + "\n"


CASES = [
    ("time_s,force_n", ","), ("t [ms]; F [mN]", ";"), ("time\tforce", "\t"), ("", ","), ("time_s force_N", " "),
    ("Time (us), Fx (kN)", ", "), ("time_s,force_n", ","),
]


@pytest.mark.parametrize("header,sep", CASES)
@pytest.mark.parametrize("fmt", ["{:.6f}", "{:.17g}", "{:+.3e}"])
def test_fast_path_equals_the_line_parser(header, sep, fmt):
    text = _text(header, sep, fmt)
    lines = text.splitlines()
    fast = _parse_fast(lines, "f.csv")
    assert fast is not None                                   # the common formats take the fast path
    ref = _parse_lines(lines, "f.csv")
    np.testing.assert_array_equal(fast.time_s, ref.time_s)
    np.testing.assert_array_equal(fast.force_n, ref.force_n)
    got = read_force_csv(io.StringIO(text))
    np.testing.assert_array_equal(got.time_s, ref.time_s)


@pytest.mark.parametrize("mutate", [
    lambda L: L[:40] + ["0.1, abc"] + L[40:],                 # a bad line: the line parser names it
    lambda L: L[:40] + [L[39]] + L[40:],                       # time does not increase
    lambda L: L[:40] + ["0.5, nan"] + L[40:],                  # not finite
    lambda L: ["0.0, 1.0, abc"] + L[1:],                       # first line neither header nor numbers
    lambda L: L[:1] + ["# a comment"] + L[1:],                 # comments: line parser
    lambda L: ["time_s, force_furlong"] + L[1:],               # unknown unit
    lambda L: L[:10] + ["0.00095; 4.6"] + L[10:],              # another delimiter
    lambda L: L[:20] + ["   ", ""] + L[20:],                   # blank lines (numpy's reader refuses them)
])
def test_unusual_files_give_the_line_parsers_result(mutate):
    lines = mutate(_text("time_s, force_n", ", ").splitlines())
    try:
        want = _parse_lines(lines, "f.csv")
    except ConfigError as exc:
        with pytest.raises(ConfigError) as got:
            read_force_csv(io.StringIO("\n".join(lines)))
        assert str(got.value).replace("<shear-force>", "f.csv") == str(exc)
    else:
        got = read_force_csv(io.StringIO("\n".join(lines)))
        np.testing.assert_array_equal(got.time_s, want.time_s)
        np.testing.assert_array_equal(got.force_n, want.force_n)
