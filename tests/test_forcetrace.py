"""pipeline.forcetrace: reading shear-force files and the stick-phase stress.

References: hand-written files with known values; the stick-phase mean of a
linear ramp is the ramp's midpoint value (closed form).
"""
import numpy as np
import pytest

from pipeline.errors import ConfigError, DetwaveWarning
from pipeline.forcetrace import ForceTrace, read_force_csv, stick_phase_stress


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
