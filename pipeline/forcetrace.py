"""Shear-force traces (e.g. a Kistler dynamometer export) and stick-phase stress.

The file is a text table of time and shear force, one sample a line. Accepted:

* an optional header line naming the columns with their units, e.g.
  ``time_s,force_n``, ``t [ms]; Fx [mN]``, ``time(s)\\tforce(N)``,
  ``force_kgf,time_min``. The columns are found by their names (a time word:
  t, time, zeit, timestamp; a force word: f, force, fx, fy, fz, shear, load,
  friction, kraft), in any order and among other columns; without such names
  the first two columns are time and force. Units (default s and N):

  ===== ================================ ===== ======================================
  time  s (sec), ms, us (µs), min, h     force N, mN, kN, lbf (4.4482216152605 N),
                                               kgf (9.80665 N)
  ===== ================================ ===== ======================================

  any other unit is refused, naming it;
* or no header at all: two numeric columns, seconds and newtons;
* separators: comma, semicolon, tab or spaces; ``#`` starts a comment.

Only a regular file of at most :data:`FORCE_CSV_MAX_BYTES` with lines of at most
:data:`FORCE_CSV_MAX_LINE` characters is read (:mod:`pipeline.inputfiles`); an
error quotes at most a short excerpt of the offending line, control characters
escaped.

The time axis is taken to share its origin with the recording's frame times
(t = 0 at the first frame), as when the dynamometer and the camera are
triggered together.

Examples
--------
>>> import io
>>> trace = read_force_csv(io.StringIO("time_s,force_n\\n0,0.1\\n0.5,0.2\\n1.0,0.3\\n"))
>>> trace.force_n.tolist()
[0.1, 0.2, 0.3]
"""
from __future__ import annotations

import io
import math
import os
import re
import warnings
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from .errors import ConfigError, DetwaveWarning, escape_for_message as _esc
from .inputfiles import read_regular_file

__all__ = ["ForceTrace", "read_force_csv", "stick_phase_stress", "FORCE_CSV_MAX_BYTES",
           "FORCE_CSV_MAX_LINE"]

#: the largest shear-force file read (an hour at 1 kHz is ~90 MB of text)
FORCE_CSV_MAX_BYTES = 128 << 20
#: the longest line of a shear-force file (a row of a few numbers has tens of characters)
FORCE_CSV_MAX_LINE = 10_000

_TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6, "min": 60.0, "h": 3600.0}
_FORCE_UNITS = {"n": 1.0, "mn": 1e-3, "kn": 1e3, "lbf": 4.4482216152605, "kgf": 9.80665}
_TIME_WORDS = {"t", "time", "zeit", "timestamp"}
_FORCE_WORDS = {"f", "force", "fx", "fy", "fz", "ft", "shear", "load", "friction", "kraft", "shearforce"}
_AXIS_WORDS = {"x", "y", "z"}


@dataclass(frozen=True)
class ForceTrace:
    """A shear-force trace in SI units.

    Attributes
    ----------
    time_s : ndarray
        Sample times, strictly increasing (s).
    force_n : ndarray
        Shear force (N), sign as recorded.
    source : str
        The file it was read from.
    """

    time_s: np.ndarray
    force_n: np.ndarray
    source: str = "<memory>"

    def __len__(self) -> int:
        return int(self.time_s.size)


def _label(label: str) -> tuple[str | None, str | None]:
    """(quantity, unit) of a header label: quantity "time", "force" or None; unit text or None."""
    text = label.strip().lower()
    match = re.search(r"^(.*?)[\[(]\s*([^\])]+?)\s*[\])]\s*$", text)
    name, unit = (match.group(1), match.group(2)) if match else (text, None)
    words = [w for w in re.split(r"[_\s/]+", name) if w]
    if unit is None and len(words) > 1 and words[-1] not in _TIME_WORDS | _FORCE_WORDS | _AXIS_WORDS:
        unit = words[-1]        # "time_s", "force_mN": a trailing unit word
        words = words[:-1]
    kind = ("time" if any(w in _TIME_WORDS for w in words) else
            "force" if any(w in _FORCE_WORDS for w in words) else None)
    return kind, unit


def _header_columns(tokens: list[str], name: str, lineno: int) -> tuple[int, int, float, float]:
    """(time column, force column, time factor, force factor) of a header line.

    Raises ConfigError naming an unknown unit.
    """
    labels = [_label(tok) for tok in tokens]
    ti = next((i for i, (kind, _u) in enumerate(labels) if kind == "time"), None)
    fi = next((i for i, (kind, _u) in enumerate(labels) if kind == "force"), None)
    if ti is None and fi is None:
        ti, fi = 0, 1
    elif ti is None:
        ti = next(i for i in (0, 1) if i != fi)
    elif fi is None:
        fi = next(i for i in (0, 1) if i != ti)
    factors = []
    for col, table, what, names in ((ti, _TIME_UNITS, "time", "s, ms, us, min or h"),
                                    (fi, _FORCE_UNITS, "force", "N, mN, kN, lbf or kgf")):
        unit = labels[col][1]
        factor = 1.0 if unit is None else table.get(unit)
        if factor is None:
            raise ConfigError(name, f"line {lineno}: unknown {what} unit {_esc(repr(unit), limit=30)} in the "
                              f"header {_esc(repr(tokens[col]), limit=40)} (use {names})")
        factors.append(factor)
    return ti, fi, factors[0], factors[1]


def _split(line: str) -> list[str]:
    # a delimiter character wins over spaces, so "t [ms]; F [N]" keeps its labels whole
    for sep in (",", ";", "\t"):
        if sep in line:
            return [tok.strip() for tok in line.split(sep) if tok.strip() != ""]
    return line.split()


def read_force_csv(source: "str | os.PathLike[str] | io.TextIOBase") -> ForceTrace:
    """Read a two-column (time, shear force) text file.

    Parameters
    ----------
    source : path or text file object

    Returns
    -------
    ForceTrace

    Raises
    ------
    ConfigError
        Naming the file and the line: not a regular file, too large, a line
        too long, a line without two numbers, non-finite values, time not
        strictly increasing, an unknown unit in the header, fewer than two samples.

    Examples
    --------
    >>> import io
    >>> read_force_csv(io.StringIO("t [ms]; Fx [mN]\\n0; 500\\n1; 750\\n")).force_n.tolist()
    [0.5, 0.75]
    """
    if isinstance(source, (str, os.PathLike)):
        name = os.fspath(source)
        raw = read_regular_file(name, max_bytes=FORCE_CSV_MAX_BYTES, what="shear-force CSV file")
        try:
            lines = raw.decode("utf-8-sig", errors="strict").splitlines()
        except UnicodeDecodeError:
            raise ConfigError(name, "is not a text file (expected a CSV of time and force)") from None
        del raw
    else:
        name = getattr(source, "name", "<shear-force>")
        lines = source.read().splitlines()
    longest = max(range(len(lines)), key=lambda i: len(lines[i]), default=None)
    if longest is not None and len(lines[longest]) > FORCE_CSV_MAX_LINE:
        raise ConfigError(name, f"line {longest + 1} has {len(lines[longest])} characters, more than the "
                          f"{FORCE_CSV_MAX_LINE} a line of a shear-force CSV may have")
    return _parse(lines, str(name))


def _parse(lines: Iterable[str], name: str) -> ForceTrace:
    lines = list(lines)
    fast = _parse_fast(lines, name)
    return fast if fast is not None else _parse_lines(lines, name)


def _parse_fast(lines: list[str], name: str) -> ForceTrace | None:
    """The common case (an optional header, then rows of numbers with one delimiter, no
    comments) parsed by numpy's C reader; None when anything is unusual, and then the
    line-by-line parser reads the file (and names the offending line)."""
    first = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if first is None or len(lines) - first < 64:      # small files: the plain parser is as fast
        return None
    body = lines[first:]
    if "#" in body[0]:
        return None
    tokens = _split(body[0].strip())
    t_factor = f_factor = 1.0
    ti, fi = 0, 1
    try:
        float(tokens[0]), float(tokens[1])
        start = 0
        for tok in tokens[2:]:
            float(tok)   # a first line "1, 2, abc" is an error for the line parser: let it say so
    except IndexError:
        return None
    except ValueError:
        if len(tokens) >= 2 and all(_is_number(tok) for tok in tokens[:2]):
            return None
        start = 1   # a header: its columns and units as the line parser reads them
        if len(tokens) < 2:
            return None
        try:
            ti, fi, t_factor, f_factor = _header_columns(tokens, name, first + 1)
        except ConfigError:
            return None     # the line parser says it
    if start >= len(body):
        return None
    text = "\n".join(body[start:])
    if "#" in text:
        return None
    probe = body[start].strip()
    sep = next((s for s in (",", ";", "\t") if s in probe), None)
    # one delimiter in the whole file, as in its first data line (the line parser decides per line;
    # a line without it has one column and fails below)
    if any(o in text for o in (",", ";", "\t") if o != sep):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arr = np.loadtxt(io.StringIO(text), delimiter=sep, usecols=(ti, fi), dtype=float, ndmin=2,
                             comments=None)
    except (ValueError, IndexError):
        return None
    if arr.shape[0] < 2 or not np.all(np.isfinite(arr)):
        return None
    t = arr[:, 0] * t_factor
    if not np.all(t[1:] > t[:-1]):
        return None
    return ForceTrace(np.ascontiguousarray(t), np.ascontiguousarray(arr[:, 1] * f_factor), name)


def _is_number(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


def _excerpt(raw: str) -> str:
    return _esc(repr(raw.strip()), limit=60)


def _parse_lines(lines: Iterable[str], name: str) -> ForceTrace:
    t_factor, f_factor = 1.0, 1.0
    ti, fi = 0, 1
    times: list[float] = []
    forces: list[float] = []
    header_seen = False
    for lineno, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = _split(line)
        values = []
        for tok in tokens:
            try:
                values.append(float(tok))
            except ValueError:
                values.append(None)
        if not times and not header_seen and any(v is None for v in values):
            # the first non-empty line may be a header naming the columns
            if len(tokens) < 2 or all(v is not None for v in values[:2]):
                raise ConfigError(name, f"line {lineno}: expected a header or two numbers (time, force), "
                                  f"got {_excerpt(raw)}")
            ti, fi, t_factor, f_factor = _header_columns(tokens, name, lineno)
            header_seen = True
            continue
        if len(values) <= max(ti, fi) or values[ti] is None or values[fi] is None:
            raise ConfigError(name, f"line {lineno}: expected two numbers (time, force), got {_excerpt(raw)}")
        t, f = values[ti], values[fi]
        if not (math.isfinite(t) and math.isfinite(f)):
            raise ConfigError(name, f"line {lineno}: time and force must be finite numbers, got {_excerpt(raw)}")
        t *= t_factor
        if times and not t > times[-1]:
            raise ConfigError(name, f"line {lineno}: time {t:g} s does not increase (previous {times[-1]:g} s)")
        times.append(t)
        forces.append(f * f_factor)
    if len(times) < 2:
        raise ConfigError(name, "needs at least two samples of time and force")
    return ForceTrace(np.asarray(times, dtype=float), np.asarray(forces, dtype=float), name)


def stick_phase_stress(
    trace: ForceTrace,
    contact_area_m2: float,
    starts_s: "np.ndarray | list[float]",
    ends_s: "np.ndarray | list[float]",
) -> np.ndarray:
    """Shear stress on the interface when each wave sets off, from the stick phase before it.

    The stick phase of a wave is the interval from the end of the previous
    wave (or the start of the trace) to the start of this wave. While the
    contact sticks the force ramps up, so the stress that loads the
    interface when the wave sets off — the theory's remote τ_r — is the end of
    that ramp: a straight line fitted to the phase's force, evaluated at the
    wave's start (the mean of the phase would lie half a ramp lower). With
    fewer than 3 samples (or all at one time) it is their mean.

    Parameters
    ----------
    trace : ForceTrace
    contact_area_m2 : float
        Nominal contact area A (m²).
    starts_s, ends_s : array_like
        Start and end time of every wave (s), any order.

    Returns
    -------
    ndarray
        |mean force| / A in Pa for each wave, in the input order; NaN where
        the trace has no sample in the stick phase (then a
        :class:`~pipeline.errors.DetwaveWarning` names the file and the time
        ranges of the trace and of the waves).

    Examples
    --------
    >>> tr = ForceTrace(np.linspace(0, 1, 11), np.full(11, 2.0))
    >>> stick_phase_stress(tr, 1e-4, [0.55], [0.6]).round(6).tolist()
    [20000.0]
    >>> ramp = ForceTrace(np.linspace(0, 1, 101), np.linspace(0, 1, 101))   # 1 N/s from 0
    >>> stick_phase_stress(ramp, 1.0, [0.8], [0.9]).round(6).tolist()       # the force at 0.8 s
    [0.8]
    """
    stress = np.array([v for v, _ in _stick_phase_fits(trace, starts_s, ends_s)]) / contact_area_m2
    _warn_missing(trace, np.asarray(starts_s, dtype=float), np.asarray(ends_s, dtype=float), stress)
    return stress


def stick_phase_stress_stderr(
    trace: ForceTrace,
    contact_area_m2: float,
    starts_s: "np.ndarray | list[float]",
    ends_s: "np.ndarray | list[float]",
) -> np.ndarray:
    """Standard error of :func:`stick_phase_stress` from the trace's noise (Pa).

    The error of the fitted line at the wave's start, from the residual scatter
    about it (σ √(1/n + (t − t̄)²/Σ(tᵢ − t̄)²)). The uncertainty of the contact
    area and of G is not included: they are given numbers. NaN with fewer than
    3 samples.

    Examples
    --------
    >>> t = np.linspace(0, 1, 101)
    >>> se = stick_phase_stress_stderr(ForceTrace(t, 1 + t), 1e-4, [0.9], [0.95])
    >>> float(se[0]) < 1e-6                       # a noiseless ramp: exact
    True
    """
    return np.array([e for _, e in _stick_phase_fits(trace, starts_s, ends_s)]) / contact_area_m2


def _stick_phase_fits(trace: ForceTrace, starts_s, ends_s) -> list[tuple[float, float]]:
    """(|force| at each wave's start, its standard error) from its stick phase's straight line."""
    t, f = trace.time_s, trace.force_n
    starts = np.asarray(starts_s, dtype=float)
    out = []
    for t_start, sel in zip(starts, _stick_phases(t, starts_s, ends_s)):
        n = int(np.sum(sel))
        if n == 0:
            out.append((np.nan, np.nan))
        elif n < 3 or np.ptp(t[sel]) == 0:
            out.append((abs(float(np.mean(f[sel]))), np.nan))
        else:
            ts, fs = t[sel], f[sel]
            coef = np.polyfit(ts, fs, 1)
            resid = fs - np.polyval(coef, ts)
            sigma = math.sqrt(float(np.sum(resid ** 2)) / (n - 2))
            lever = 1.0 / n + (t_start - ts.mean()) ** 2 / float(np.sum((ts - ts.mean()) ** 2))
            out.append((abs(float(np.polyval(coef, t_start))), sigma * math.sqrt(lever)))
    return out


def _stick_phases(t: np.ndarray, starts_s, ends_s) -> list[np.ndarray]:
    """For each wave, the samples of its stick phase: from the latest end of a wave that
    finished before it started (waves may overlap), or the trace's start, to its start."""
    starts = np.asarray(starts_s, dtype=float)
    ends = np.asarray(ends_s, dtype=float)
    out = []
    for i in range(starts.size):
        done = ends[(ends <= starts[i]) & (np.arange(starts.size) != i)]
        lo = max(float(done.max()) if done.size else -np.inf, float(t[0]))
        out.append((t >= lo) & (t <= starts[i]))
    return out


def _warn_missing(trace: ForceTrace, starts: np.ndarray, ends: np.ndarray, stress: np.ndarray) -> None:
    """A DetwaveWarning when the trace gives no stress for some or all waves (issue 12 L2)."""
    missing = int(np.isnan(stress).sum())
    finite = np.isfinite(starts) & np.isfinite(ends)
    if not missing or not finite.any():
        return
    span = f"t = {float(np.min(starts[finite])):.6g} .. {float(np.max(ends[finite])):.6g} s"
    covers = f"t = {float(trace.time_s[0]):.6g} .. {float(trace.time_s[-1]):.6g} s"
    where = _esc(trace.source, limit=200)
    if missing == stress.size:
        msg = (f"{where}: the shear-force trace ({covers}) never overlaps the waves ({span}, t = 0 at the "
               "first frame), so no wave has τ_r/G from the force: check the trace's time origin "
               "(--shear-force / shear_force_csv)")
    else:
        msg = (f"{where}: the shear-force trace ({covers}) has no sample in the stick phase before "
               f"{missing} of {stress.size} waves ({span}); those have no τ_r/G from the force "
               "(--shear-force / shear_force_csv)")
    warnings.warn(msg, DetwaveWarning, stacklevel=3)
