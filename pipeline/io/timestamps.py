"""PCO binary timestamps: the first 14 pixels of a frame carry its counter and time.

With the camera's binary timestamp mode on, pixel ``k`` (k = 0..13 of the first
row) holds two BCD digits in its low byte:

====== ====================================================
pixel  content
====== ====================================================
0-3    image counter, 8 digits, most significant first
4-5    year (e.g. 0x20, 0x26 -> 2026)
6      month
7      day
8      hour
9      minute
10     second
11-13  microseconds, 6 digits
====== ====================================================

Some setups store the data MSB-aligned (a 12-bit value shifted left by 4 in
its 16-bit container); then the BCD byte sits ``16 - bit_depth`` bits higher.
:func:`find_timestamp_shift` tries both and keeps the one that decodes to a
valid date.
"""
from __future__ import annotations

import bisect
import datetime as _dt
from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = [
    "N_TIMESTAMP_PIXELS",
    "Timestamp",
    "decode_timestamp",
    "find_timestamp_shift",
    "decode_timestamps",
    "timestamp_mask",
    "frame_interval_from_timestamps",
    "dropped_from_counters",
    "consistent_stamps",
    "trusted_stamps",
]

#: Number of pixels at the start of the first row that hold the timestamp.
N_TIMESTAMP_PIXELS = 14

_YEAR_RANGE = (1990, 2199)


@dataclass(frozen=True)
class Timestamp:
    """One decoded PCO timestamp."""

    counter: int
    time: _dt.datetime  # naive, camera clock


def _bcd_digits(byte: int) -> tuple[int, int] | None:
    hi, lo = (byte >> 4) & 0xF, byte & 0xF
    if hi > 9 or lo > 9:
        return None
    return hi, lo


def decode_timestamp(pixels: Sequence[int] | np.ndarray, shift: int = 0) -> Timestamp | None:
    """Decode the 14 timestamp pixels of one frame.

    Parameters
    ----------
    pixels : array_like of int
        At least the first 14 pixels of the first row of a frame.
    shift : int
        Right shift applied before taking the low byte (``16 - bit_depth`` for
        MSB-aligned data, 0 otherwise).

    Returns
    -------
    Timestamp or None
        None when the pixels are not a valid BCD timestamp with a real date.

    Examples
    --------
    >>> px = [0x00, 0x00, 0x01, 0x23, 0x20, 0x26, 0x03, 0x15, 0x12, 0x30, 0x45, 0x12, 0x34, 0x56]
    >>> ts = decode_timestamp(px)
    >>> ts.counter, ts.time.isoformat()
    (123, '2026-03-15T12:30:45.123456')
    """
    arr = np.asarray(pixels).ravel()
    if arr.size < N_TIMESTAMP_PIXELS or not np.issubdtype(arr.dtype, np.integer):
        return None
    vals = [(int(v) >> shift) & 0xFF for v in arr[:N_TIMESTAMP_PIXELS]]
    digits: list[int] = []
    for v in vals:
        d = _bcd_digits(v)
        if d is None:
            return None
        digits.extend(d)

    def num(a: int, b: int) -> int:  # digits[a:b] as a decimal number
        n = 0
        for d in digits[a:b]:
            n = 10 * n + d
        return n

    counter = num(0, 8)
    year, month, day = num(8, 12), num(12, 14), num(14, 16)
    hour, minute, second, micro = num(16, 18), num(18, 20), num(20, 22), num(22, 28)
    if not (_YEAR_RANGE[0] <= year <= _YEAR_RANGE[1]):
        return None
    try:
        t = _dt.datetime(year, month, day, hour, minute, second, micro)
    except ValueError:
        return None
    return Timestamp(counter, t)


def find_timestamp_shift(pixels: np.ndarray, bit_depth: int | None = None) -> int | None:
    """Find how the timestamp is aligned in its pixels.

    Tries no shift first, then ``16 - bit_depth`` (or, when the bit depth is not
    known, the shifts of 14-, 12-, 10- and 8-bit data) and returns the first
    that decodes to a valid date, or None if none does (no timestamp).
    """
    shifts = [0]
    if bit_depth is not None and 0 < 16 - bit_depth <= 8:
        shifts.append(16 - bit_depth)
    shifts += [s for s in (4, 2, 6, 8) if s not in shifts]
    for s in shifts:
        if decode_timestamp(pixels, s) is not None:
            return s
    return None


def decode_timestamps(first_rows: np.ndarray, shift: int) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Decode the timestamps of many frames.

    Parameters
    ----------
    first_rows : ndarray, shape (n, >=14)
        The first pixels of the first row of each frame.
    shift : int
        As found by :func:`find_timestamp_shift`.

    Returns
    -------
    counters : ndarray of int64, shape (n,)
        Image counters (-1 where the timestamp did not decode).
    times_s : ndarray of float64, shape (n,)
        Seconds since the first decoded timestamp (NaN where it did not decode),
        computed in integer microseconds so no precision is lost over long runs.
    bad : list of int
        Indices of frames whose timestamp did not decode.
    """
    rows = np.asarray(first_rows)
    n = rows.shape[0]
    counters = np.full(n, -1, dtype=np.int64)
    times = np.full(n, np.nan)
    bad: list[int] = []
    t0: _dt.datetime | None = None
    for i in range(n):
        ts = decode_timestamp(rows[i], shift)
        if ts is None:
            bad.append(i)
            continue
        if t0 is None:
            t0 = ts.time
        counters[i] = ts.counter
        d = ts.time - t0
        times[i] = (d.days * 86400 * 1_000_000 + d.seconds * 1_000_000 + d.microseconds) * 1e-6
    return counters, times, bad


def frame_interval_from_timestamps(counters: np.ndarray, times_s: np.ndarray) -> float | None:
    """Frame interval = median over consecutive frames of Δt / Δcounter.

    Pairs where either timestamp did not decode, or the counter did not
    increase, are ignored. Returns None when no pair is usable.
    """
    c = np.asarray(counters, dtype=np.int64)
    t = np.asarray(times_s, dtype=float)
    ok = (c[:-1] >= 0) & (c[1:] >= 0) & np.isfinite(t[:-1]) & np.isfinite(t[1:])
    dc = (c[1:] - c[:-1])[ok]
    dt = (t[1:] - t[:-1])[ok]
    good = (dc > 0) & (dt > 0)
    if not np.any(good):
        return None
    return float(np.median(dt[good] / dc[good]))


def dropped_from_counters(counters: np.ndarray) -> list[tuple[int, int]]:
    """Dropped frames from gaps in the image counter.

    Returns
    -------
    list of (after_index, n_missing)
        ``after_index`` is the index (in the recording) of the last frame before
        the gap; ``n_missing`` how many counter values are missing.
    """
    c = np.asarray(counters, dtype=np.int64)
    out: list[tuple[int, int]] = []
    valid = np.flatnonzero(c >= 0)
    for a, b in zip(valid[:-1], valid[1:]):
        # frames between a and b that did not decode still count as present
        gap = int(c[b] - c[a]) - int(b - a)
        if gap > 0:
            out.append((int(b) - 1, gap))
    return out


def timestamp_mask(shape: tuple[int, int], has_timestamps: bool) -> np.ndarray:
    """(h, w) bool mask, False on the timestamp pixels when there is a timestamp."""
    m = np.ones(shape, dtype=bool)
    if has_timestamps:
        m[0, : min(N_TIMESTAMP_PIXELS, shape[1])] = False
    return m


def _increasing_subsequence(values: np.ndarray) -> np.ndarray:
    """Indices of a longest strictly increasing subsequence (patience sorting, O(n log n))."""
    v = np.asarray(values)
    n = len(v)
    if n == 0:
        return np.zeros(0, np.intp)
    tails: list = []  # tails[k]: smallest last value of an increasing run of length k + 1
    tail_idx: list[int] = []
    prev = np.full(n, -1, np.intp)
    for i in range(n):
        k = bisect.bisect_left(tails, v[i])
        if k == len(tails):
            tails.append(v[i])
            tail_idx.append(i)
        else:
            tails[k] = v[i]
            tail_idx[k] = i
        prev[i] = tail_idx[k - 1] if k else -1
    out = []
    i = tail_idx[-1]
    while i >= 0:
        out.append(i)
        i = prev[i]
    return np.asarray(out[::-1], np.intp)


def consistent_stamps(counters: np.ndarray, times_s: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int, int]]]:
    """Which decoded stamps can be trusted, and where the counter contradicts the clock.

    A corrupt stamp can still decode to a valid date; a camera clock can be reset
    mid-recording. Trusted are the stamps of one longest run in which both the
    counter and the time strictly increase; the others are treated like stamps
    that did not decode (their frames are timed from their neighbours).

    Returns
    -------
    keep : ndarray of bool, shape (n,)
        The trusted stamps.
    counter_jumps : list of (index, counter_step, clock_step)
        Consecutive trusted frames whose counter advances by more than the
        clock allows (``clock_step`` = Δt / frame interval, rounded): such a
        gap is not a run of dropped frames.

    Examples
    --------
    >>> c = np.array([1, 2, 3, 4, 9000, 6])
    >>> t = np.array([0.0, 1.0, 2.0, -5.0, 4.0, 5.0])  # frame 3's clock went back
    >>> keep, jumps = consistent_stamps(c, t)
    >>> keep.astype(int).tolist(), jumps
    ([1, 1, 1, 0, 0, 1], [])
    """
    c = np.asarray(counters, dtype=np.int64)
    t = np.asarray(times_s, dtype=float)
    valid = np.flatnonzero((c >= 0) & np.isfinite(t))
    keep = np.zeros(len(c), bool)
    chain = valid[_increasing_subsequence(c[valid])]
    chain = chain[_increasing_subsequence(t[chain])]
    keep[chain] = True
    jumps: list[tuple[int, int, int]] = []
    interval = frame_interval_from_timestamps(np.where(keep, c, -1), np.where(keep, t, np.nan))
    if interval and len(chain) > 1:
        dc = np.diff(c[chain])
        steps = np.rint(np.diff(t[chain]) / interval).astype(np.int64)
        for k in np.flatnonzero(dc > np.maximum(steps, 1)):
            jumps.append((int(chain[k + 1]), int(dc[k]), int(steps[k])))
    return keep, jumps


_HINT = "check the camera's timestamp mode, or give --frame-interval-ms to time the frames"


def trusted_stamps(counters: np.ndarray, times_s: np.ndarray) -> tuple:
    """The stamps to time the frames with, and what to tell the user about the others.

    Returns
    -------
    counters, times_s : ndarray or None
        -1 / NaN where a stamp is not trusted (:func:`consistent_stamps`), and at
        a counter jump the clock does not see (no dropped frames invented); both
        None when fewer than two stamps can be trusted (time the frames from the
        frame interval instead).
    untrusted : list of int
        Frames whose stamp decoded but is not trusted.
    messages : list of str
        One-line warnings (without the file name).
    """
    c = np.asarray(counters, dtype=np.int64)
    t = np.asarray(times_s, dtype=float)
    decoded = c >= 0
    keep, jumps = consistent_stamps(c, t)
    untrusted = [int(i) for i in np.flatnonzero(decoded & ~keep)]
    messages: list[str] = []
    if keep.sum() < 2:
        if decoded.sum() >= 2:
            messages.append(f"the PCO timestamps of {int(decoded.sum())} frames do not advance (frozen, corrupt or "
                            f"going backwards): frame times from the frame interval instead; {_HINT}")
        return None, None, untrusted, messages
    if untrusted:
        messages.append(f"{len(untrusted)} PCO timestamp(s) go backwards or out of order (first at frame "
                        f"{untrusted[0]}): those frames are timed from their neighbours and the frame interval; "
                        f"{_HINT}")
    c = np.where(keep, c, -1)
    t = np.where(keep, t, np.nan)
    for index, _step, clock in jumps:
        c[index] = -1  # the counter lies here: no dropped frames from it
        if clock < 1:
            t[index] = np.nan
    if jumps:
        index, step, clock = jumps[0]
        messages.append(f"the PCO image counter jumps by {step} at frame {index} where the clock advances {clock} "
                        f"frame interval(s) ({len(jumps)} such jump(s)): not counted as dropped frames; {_HINT}")
    return c, t, untrusted, messages


def fill_undecoded_times(times: np.ndarray, interval: float | None) -> np.ndarray:
    """Frame times with those of undecodable stamps interpolated from their neighbours.

    A NaN time would poison every fit and figure downstream; the frames whose
    stamp did not decode stay listed in ``Metadata.bad_timestamps``.
    """
    times = np.asarray(times, dtype=float).copy()
    bad = ~np.isfinite(times)
    if not bad.any():
        return times
    index = np.arange(len(times), dtype=float)
    good = ~bad
    if good.sum() >= 2:
        slope = np.polyfit(index[good], times[good], 1)[0] if interval is None else interval
    else:
        slope = interval if interval is not None else np.nan
    times[bad] = np.interp(index[bad], index[good], times[good])
    first, last = np.flatnonzero(good)[[0, -1]]
    head, tail = bad & (index < first), bad & (index > last)
    times[head] = times[first] - (first - index[head]) * slope
    times[tail] = times[last] + (index[tail] - last) * slope
    return times
