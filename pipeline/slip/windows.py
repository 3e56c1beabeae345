"""Where a wave is, which columns its zone covers in each frame, and the windows it crossed.

:class:`WaveGeometry` is a wave's fitted centre law; :func:`coverage` marks, per
frame, the columns covered by some wave's zone (with a guard and a wake);
:func:`window_plan` lays windows along the crossing with the frame just before
the zone reaches each and just after it (and its wake) left, and
:func:`texture_windows` turns each plan into a :class:`TextureWindow`: the clean
frames averaged on either side, the rows and columns read, the state the steps
of :func:`pipeline.slip.measure_slip` fill in.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["WaveGeometry", "WindowPlan", "TextureWindow", "clean_frames", "coverage", "window_plan",
           "texture_windows"]


@dataclass
class WaveGeometry:
    """Where a wave is: centre ``x(t) = x0 + v (t - t_ref)`` (px, px/s), half-width (px),
    the range of centre positions where it was observed and its first and last frames.

    Examples
    --------
    >>> g = WaveGeometry(x0=10.0, v=2e4, t_ref=0.0, half_width=3.0, x_seen_min=10.0,
    ...                  x_seen_max=200.0, frame_first=0, frame_last=95)
    >>> float(g.x(1e-3)), float(g.t_at(30.0))
    (30.0, 0.001)
    """

    x0: float
    v: float
    t_ref: float
    half_width: float
    x_seen_min: float
    x_seen_max: float
    frame_first: int
    frame_last: int

    @classmethod
    def from_track(cls, tr) -> "WaveGeometry":
        """From a :class:`pipeline.waves.WaveTrack` (its centre fit, width and frames)."""
        f = tr.fits["centre"]
        xs_seen = f.x(tr.times)
        hw = 0.5 * (tr.width_px if np.isfinite(tr.width_px) else 4.0)
        return cls(f.x0, f.v, f.t_ref, hw, float(np.min(xs_seen)), float(np.max(xs_seen)),
                   int(tr.frames.min()), int(tr.frames.max()))

    def x(self, t):
        """Centre (px) at time(s) ``t`` (s)."""
        return self.x0 + self.v * (np.asarray(t, float) - self.t_ref)

    def t_at(self, x):
        """Time (s) at which the centre is at ``x`` (px)."""
        return self.t_ref + (np.asarray(x, float) - self.x0) / self.v


def clean_frames(covered: np.ndarray, x0: int, x1: int) -> np.ndarray:
    """Per frame, True when no wave zone (nor its guard / wake) covers columns ``x0:x1``.

    Examples
    --------
    >>> cov = np.zeros((4, 10), bool); cov[1, 6] = True
    >>> clean_frames(cov, 0, 5).tolist(), clean_frames(cov, 5, 8).tolist()
    ([True, True, True, True], [True, False, True, True])
    """
    sub = covered[:, max(x0, 0):max(x1, x0 + 1)]
    return ~sub.any(axis=1)


def coverage(geoms: list["WaveGeometry"], times: np.ndarray, width: int, *, guard_px: float = 4.0,
             wake_px: float | None = None, exposure_s: float = 0.0) -> np.ndarray:
    """Columns covered by some wave's zone in each frame, from the fitted laws of the waves.

    A wave covers, from two frames before its first sighting until its wake has
    passed after its last one, its half-width plus ``guard_px`` and the motion
    blur of the exposure on either side of its centre, and a wake ``wake_px``
    behind it (default: its width, at least 12 px).

    Parameters
    ----------
    geoms : list of WaveGeometry
    times : ndarray (n_frames,)
        Frame times (s).
    width : int
        Image width (px).
    guard_px : float
        Margin on either side of the zone (px).
    wake_px : float, optional
        Wake behind the zone (px).
    exposure_s : float
        Exposure time (s): the zone is blurred by its travel during it.

    Returns
    -------
    ndarray (n_frames, width) bool

    Examples
    --------
    >>> g = WaveGeometry(x0=0.0, v=1e4, t_ref=0.0, half_width=2.0, x_seen_min=0.0,
    ...                  x_seen_max=50.0, frame_first=0, frame_last=4)
    >>> cov = coverage([g], np.arange(8) * 1e-3, 60, wake_px=5.0)
    >>> np.flatnonzero(cov[2]).tolist() == list(range(9, 27))     # centre 20: [20-2-4-5, 20+2+4]
    True
    """
    cov = np.zeros((times.size, width), bool)
    xs = np.arange(width)
    increasing = bool(np.all(np.diff(times) > 0))
    for g in geoms:
        wake = max(2.0 * g.half_width, 12.0) if wake_px is None else wake_px
        f0 = max(g.frame_first - 2, 0)
        # the wake lingers after the zone has left the view: extend by the time it needs
        # (a zone stops existing after its last sighting plus the time to cross the wake:
        # the frames after that are not covered, and not computed — times increase)
        t_end = times[min(g.frame_last, times.size - 1)] + (wake + 2 * g.half_width) / max(abs(g.v), 1e-12)
        f1 = times.size - 1
        if increasing:
            f1 = min(f1, int(np.searchsorted(times, t_end, side="right")) - 1)
        if f1 < f0:
            continue
        t = times[f0:f1 + 1]
        xc = g.x(t)
        blur = abs(g.v) * exposure_s / 2
        lo = xc - g.half_width - guard_px - blur
        hi = xc + g.half_width + guard_px + blur
        if g.v > 0:
            lo = lo - wake
        else:
            hi = hi + wake
        # a zone only exists from its first sighting (it may nucleate in view)
        m = (xs[None, :] >= lo[:, None]) & (xs[None, :] <= hi[:, None])
        m[t > t_end] = False          # (none left when the times increase)
        cov[f0:f1 + 1] |= m
    return cov


def _pick(clean: np.ndarray, start: int, step: int, k: int) -> list[int]:
    """Up to ``k`` contiguous clean frames from ``start`` walking by ``step``."""
    out = []
    i = start
    n = clean.size
    while 0 <= i < n and len(out) < k:
        if not clean[i]:
            if out:
                break
        else:
            out.append(i)
        i += step
        if not out and abs(i - start) > 3 * k + 10:
            break
    return sorted(out)


@dataclass(frozen=True)
class WindowPlan:
    """Columns ``[xa, xb)`` a wave fully crossed; ``i_before``: the frame just before the
    zone reaches them, ``i_after``: just after it (and its wake) left."""

    xa: int
    xb: int
    i_before: int
    i_after: int


def window_plan(geom: WaveGeometry, times: np.ndarray, width: int, win: int,
                guard_px: float, wake_px: float, *, guard_frames: int = 2) -> list[WindowPlan]:
    """Windows ``win`` px wide, half a window apart, that the wave fully crossed.

    Parameters
    ----------
    geom : WaveGeometry
        The wave.
    times : ndarray (n_frames,)
        Frame times (s).
    width : int
        Image width (px).
    win : int
        Window width (px).
    guard_px, wake_px : float
        Margin ahead of the zone, and its wake behind it (px).
    guard_frames : int
        Frames kept between the zone (or its wake) and the frames before (after).

    Returns
    -------
    list of WindowPlan
        In increasing ``xa``; a window whose frames before or after fall outside the
        recording is left out (below: the first, which the zone enters at t < 0).
        A crossing narrower than a window gives one window centred on it (if it
        fits in the image).

    Examples
    --------
    >>> g = WaveGeometry(x0=0.0, v=1e4, t_ref=0.0, half_width=3.0, x_seen_min=0.0, x_seen_max=100.0,
    ...                  frame_first=0, frame_last=99)
    >>> [(p.xa, p.xb) for p in window_plan(g, np.arange(200) * 1e-4, 100, 40, 4.0, 12.0)]
    [(20, 60), (40, 80), (60, 100)]
    """
    lo = max(geom.x_seen_min, 0.0)
    hi = min(geom.x_seen_max, width)
    plans = []
    if hi - lo < win:
        c = 0.5 * (lo + hi)
        starts = [int(round(c - win / 2))]
    else:
        starts = list(range(int(np.ceil(lo)), int(hi - win) + 1, max(win // 2, 1)))
    for xa in starts:
        xb = xa + win
        if xa < 0 or xb > width:
            continue
        if geom.v > 0:
            t_in = geom.t_at(xa - geom.half_width - guard_px)
            t_out = geom.t_at(xb + geom.half_width + wake_px)
        else:
            t_in = geom.t_at(xb + geom.half_width + guard_px)
            t_out = geom.t_at(xa - geom.half_width - wake_px)
        i_in = int(np.searchsorted(times, t_in)) - 1 - guard_frames
        i_out = int(np.searchsorted(times, t_out)) + guard_frames
        if i_in < 0 or i_out >= times.size:
            continue
        plans.append(WindowPlan(xa, xb, i_in, i_out))
    return plans


@dataclass
class TextureWindow:
    """One window of :func:`pipeline.slip.measure_slip` through its steps.

    Rows are relative to the frame cache's first row. Set by :func:`texture_windows`:
    the plan, the clean frames averaged before and after, the window's rows
    ``ra:rb``, the after-strip's rows searched ``r_lo:r_hi`` (the window's, plus the
    row shifts of a match), the rows read ``a0:a1`` (plus a shifted match's rows),
    the columns read ``s0:s1`` (widened when a search needs more), and the valid
    pixels of the window. Filled by the steps: ``before`` (mean before-window),
    ``before_bp`` (its untapered band-pass), ``after`` (mean after-strip, rows
    ``a0:a1``, columns ``s0:s1``), ``scores``/``dys`` (coarse correlation and row
    shift per x-shift in ``±search``), and the integer match ``kx``/``ky`` with
    its correlation ``coarse_quality``.
    """

    xa: int
    xb: int
    i_before: int
    i_after: int
    frames_before: list
    frames_after: list
    ra: int
    rb: int
    r_lo: int
    r_hi: int
    a0: int
    a1: int
    s0: int
    s1: int
    valid: np.ndarray
    before: np.ndarray | None = field(default=None, repr=False)
    before_bp: np.ndarray | None = field(default=None, repr=False)
    after: np.ndarray | None = field(default=None, repr=False)
    scores: np.ndarray | None = field(default=None, repr=False)
    dys: np.ndarray | None = field(default=None, repr=False)
    kx: int = 0
    ky: int = 0
    coarse_quality: float = float("nan")


def _window_rows(ch, xa: int, xb: int, r0: int, rows_frac) -> tuple[int, int]:
    """Rows ``ra:rb`` (relative to ``r0``) of a window: the fractions ``rows_frac`` across
    the channel, or the whole channel where that leaves fewer than 4 rows."""
    xs = np.array([xa, xb - 1], float)
    ra = int(np.ceil(max(ch.line_rows(rows_frac[0], xs)))) - r0
    rb = int(np.floor(min(ch.line_rows(rows_frac[1], xs)))) + 1 - r0
    if rb - ra < 4:
        ra = int(np.ceil(max(ch.top(xs)))) - r0
        rb = int(np.floor(min(ch.bottom(xs)))) + 1 - r0
    return ra, rb


def texture_windows(plans: list[WindowPlan], mm, covered: np.ndarray, rows: tuple[int, int], *,
                    search: int, n_avg: int = 8, rows_frac=(0.12, 0.88), y_pad: int = 2) -> list[TextureWindow]:
    """The windows of ``plans`` that have clean frames on both sides and at least 3 rows.

    Parameters
    ----------
    plans : list of WindowPlan
        From :func:`window_plan`.
    mm : MaskModel
        Its channel (rows of the windows) and valid mask.
    covered : ndarray (n_frames, width) bool
        From :func:`coverage`.
    rows : (int, int)
        The rows ``r0, r1`` the frame cache holds.
    search : int
        Largest x-shift searched (px): the columns read around each window.
    n_avg : int
        Clean frames averaged on either side.
    rows_frac : (float, float)
        Fractions across the channel bounding the window's rows.
    y_pad : int
        Largest row shift of a match.

    Returns
    -------
    list of TextureWindow

    Examples
    --------
    >>> from pipeline.masks import Channel, MaskModel
    >>> ch = Channel(5.0, 0.0, 35.0, 0.0, width=100, height=40)
    >>> C = np.ones((40, 100), np.float32)
    >>> mm = MaskModel(C, 0 * C, C, 0.5, ch, np.ones((40, 100), bool))
    >>> cov = np.zeros((50, 100), bool); cov[20:30] = True
    >>> tw = texture_windows([WindowPlan(20, 60, 19, 30)], mm, cov, (0, 40), search=40)
    >>> tw[0].frames_before, tw[0].frames_after, (tw[0].ra, tw[0].rb), (tw[0].s0, tw[0].s1)
    ([12, 13, 14, 15, 16, 17, 18, 19], [30, 31, 32, 33, 34, 35, 36, 37], (9, 32), (0, 100))
    """
    ch = mm.channel
    w = ch.width
    r0, r1 = rows
    hc = r1 - r0
    out = []
    for p in plans:
        clean = clean_frames(covered, p.xa - 2, p.xb + 2)
        fb = _pick(clean, p.i_before, -1, n_avg)
        fa = _pick(clean, p.i_after, +1, n_avg)
        if not fb or not fa:
            continue
        ra, rb = _window_rows(ch, p.xa, p.xb, r0, rows_frac)
        if rb - ra < 3:
            continue
        r_lo, r_hi = max(ra - y_pad, 0), min(rb + y_pad, hc)
        out.append(TextureWindow(p.xa, p.xb, p.i_before, p.i_after, fb, fa, ra, rb, r_lo, r_hi,
                                 a0=max(r_lo - y_pad, 0), a1=min(r_hi + y_pad, hc),
                                 s0=max(0, p.xa - search), s1=min(w, p.xb + search),
                                 valid=mm.valid_mask[r0 + ra:r0 + rb, p.xa:p.xb]))
    return out
