"""Where a wave is, which columns its zone covers in each frame, and the windows it crossed.

:class:`WaveGeometry` is a wave's fitted centre law; :func:`coverage` marks, per
frame, the columns covered by some wave's zone (with a guard and a wake);
:func:`window_plan` lays windows along the crossing with the frame just before
the zone reaches each and just after it (and its wake) left.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["WaveGeometry", "clean_frames", "coverage", "window_plan"]


@dataclass
class WaveGeometry:
    """Where a wave is: centre ``x(t) = x0 + v (t - t_ref)`` (px, px/s), half-width (px),
    and the range of centre positions where it was observed."""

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
        return self.x0 + self.v * (np.asarray(t, float) - self.t_ref)

    def t_at(self, x):
        return self.t_ref + (np.asarray(x, float) - self.x0) / self.v



def clean_frames(covered: np.ndarray, x0: int, x1: int) -> np.ndarray:
    """Per frame, True when no wave zone (nor its guard / wake) covers columns ``x0:x1``."""
    sub = covered[:, max(x0, 0):max(x1, x0 + 1)]
    return ~sub.any(axis=1)


def coverage(geoms: list["WaveGeometry"], times: np.ndarray, width: int, guard_px: float = 4.0,
             wake_px: float | None = None, exposure_s: float = 0.0) -> np.ndarray:
    """(n_frames, width) bool: columns covered by some wave's zone (blurred extent, guard,
    and a wake behind it) in each frame, from the fitted laws of the waves."""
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


def window_plan(geom: WaveGeometry, times: np.ndarray, width: int, win: int,
                guard_px: float, wake_px: float, guard_frames: int = 2) -> list[dict]:
    """Windows [xa, xb) the wave fully crossed, with the frame index just before the zone
    reaches each and just after it (and its wake) left."""
    lo = max(geom.x_seen_min, 0.0)
    hi = min(geom.x_seen_max, width)
    plans = []
    if hi - lo < win:
        # narrow crossing: one window centred on it (if it fits in the image)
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
        plans.append({"xa": xa, "xb": xb, "i_before": i_in, "i_after": i_out})
    return plans
