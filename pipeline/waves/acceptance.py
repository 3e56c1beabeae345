"""Every rule that rejects a candidate track, each under the name it reports.

A rule returns its reason (the text counted in ``info["rejected"]`` and written to
summary.json) when the track fails it, else None. The reasons are the attributes
of :class:`Rejected`; :func:`count` records one.
"""
from __future__ import annotations

import numpy as np

from .diagrams import DerivedRows
from .._stats import median_1d
from .settings import WaveSettings
from .types import LineFit, WaveTrack

__all__ = ["Rejected", "count", "too_few_frames", "short_track_with_gaps", "travel_too_small",
           "inconsistent_velocity", "fit_not_significant", "motion_check", "not_seen_on_lines",
           "not_dark_across_channel", "speed_not_significant", "never_seen_whole", "static_spots",
           "in_wake", "drop_wakes", "superseded", "short_and_concurrent", "same_wave", "frame_dt"]


class Rejected:
    """The reasons a candidate is not a wave, as reported in ``info["rejected"]``."""

    TOO_FEW_FRAMES = "seen in fewer than 3 frames"
    SHORT_WITH_GAPS = "short track with gaps"
    TRAVEL_TOO_SMALL = "did not move coherently (travel too small)"
    INCONSISTENT_VELOCITY = "inconsistent velocity"
    NOT_SIGNIFICANT = "speed not significant"
    NO_EDGES = "no edges to fit"
    NOT_ON_LINES = "short track not seen on the lines"
    NOT_ACROSS_CHANNEL = "not dark across the whole channel (a particle, not a detached zone)"
    NEVER_WHOLE = "never seen whole (no zone width)"
    STATIC_SPOTS = "static spots (dark before the track arrived)"
    IN_WAKE = "in the wake of a stronger wave"
    SUPERSEDED = "superseded by the difference diagram"


def count(info: dict, reason: str) -> None:
    """Count one rejection for ``reason`` in ``info["rejected"]``.

    Examples
    --------
    >>> info = {"rejected": {}}
    >>> count(info, Rejected.IN_WAKE); count(info, Rejected.IN_WAKE)
    >>> info["rejected"]
    {'in the wake of a stronger wave': 2}
    """
    info["rejected"][reason] = info["rejected"].get(reason, 0) + 1


def frame_dt(times_s: np.ndarray) -> float:
    """The median frame interval (0 for a single frame)."""
    return float(np.median(np.diff(times_s))) if times_s.size > 1 else 0.0


def too_few_frames(tr: WaveTrack, min_frames: int) -> str | None:
    """A wave is seen in at least ``min_frames`` frames.

    Examples
    --------
    >>> from pipeline.waves import Segment
    >>> tr = WaveTrack(segments=[Segment(f, f * 1e-3, 0.0, 4.0, 2.0, 1.0, 4.0) for f in range(2)])
    >>> too_few_frames(tr, 3)
    'seen in fewer than 3 frames'
    """
    return Rejected.TOO_FEW_FRAMES if len(tr.segments) < min_frames else None


def short_track_with_gaps(tr: WaveTrack, min_frames: int, coverage: float) -> str | None:
    """A track of fewer than ``2 * min_frames`` segments has one in at least ``coverage``
    of the frames it spans: a zone moving at constant speed is seen in (nearly) every
    frame it crosses; a short chain of spots picked up in scattered frames is static
    texture or noise near the detection level that the linker happened to line up."""
    if len(tr.segments) >= 2 * min_frames:
        return None
    fr = [s.frame for s in tr.segments]
    return Rejected.SHORT_WITH_GAPS if len(fr) < coverage * (max(fr) - min(fr) + 1) else None


def travel_too_small(f_c: LineFit, t: np.ndarray, width: float, min_travel_px: float) -> str | None:
    """The centre travels at least ``min_travel_px`` and half the zone's width."""
    travel = abs(f_c.v) * np.ptp(t)
    return Rejected.TRAVEL_TOO_SMALL if travel < max(min_travel_px, 0.5 * (width if np.isfinite(width) else 0)) \
        else None


def inconsistent_velocity(f_c: LineFit, t: np.ndarray) -> str | None:
    """The centre's robust residual is at most max(2 px, 15 % of the travel)."""
    travel = abs(f_c.v) * np.ptp(t)
    return Rejected.INCONSISTENT_VELOCITY if f_c.resid_scale > max(2.0, 0.15 * travel) else None


def fit_not_significant(f_c: LineFit) -> str | None:
    """The centre fit's slope is more than 4 of its standard errors.

    Examples
    --------
    >>> fit_not_significant(LineFit(v=100.0, x0=0.0, t_ref=0.0, se_v=30.0, n=5, resid_scale=0.2, rho1=0.0))
    'speed not significant'
    """
    return None if abs(f_c.v) > 4 * f_c.se_v else Rejected.NOT_SIGNIFICANT


def motion_check(f_c: LineFit, t: np.ndarray, width: float, min_travel_px: float) -> str | None:
    """The verdicts of a track's centre fit alone, in order: coherent travel,
    consistent velocity, significant velocity."""
    return (travel_too_small(f_c, t, width, min_travel_px) or inconsistent_velocity(f_c, t)
            or fit_not_significant(f_c))


def not_seen_on_lines(tr: WaveTrack, fits: dict, line_names, min_frames: int) -> str | None:
    """A short track is found again on at least two lines: a zone crossing the channel
    gives a band on each of them, noise and static spots lined up in the channel
    average do not."""
    if len(line_names) >= 2 and len(tr.segments) < 4 * min_frames and sum(n in fits for n in line_names) < 2:
        return Rejected.NOT_ON_LINES
    return None


def not_dark_across_channel(depth: np.ndarray) -> str | None:
    """A detached zone spans the whole channel width (the band is seen on every line, as
    in the paper's P1-P3): the shallowest line is at least 35 % as dark as the darkest.
    A marker or dirt particle darkens only some lines.

    Examples
    --------
    >>> not_dark_across_channel(np.array([0.30, 0.25, 0.28])) is None
    True
    >>> not_dark_across_channel(np.array([0.30, 0.02, 0.28]))
    'not dark across the whole channel (a particle, not a detached zone)'
    """
    return Rejected.NOT_ACROSS_CHANNEL if depth.max() <= 0 or depth.min() < 0.35 * depth.max() else None


def speed_not_significant(v_px_s: float, se_v_px_s: float) -> str | None:
    """The decided speed is more than 5 of its standard errors.

    Examples
    --------
    >>> speed_not_significant(-300.0, 50.0) is None, speed_not_significant(-300.0, 70.0)
    (True, 'speed not significant')
    """
    return None if abs(v_px_s) > 5 * se_v_px_s else Rejected.NOT_SIGNIFICANT


def never_seen_whole(width: float, n_whole: int) -> str | None:
    """The zone is seen whole (both edges in view) in at least 2 frames.

    Examples
    --------
    >>> never_seen_whole(float("nan"), 0)
    'never seen whole (no zone width)'
    """
    return Rejected.NEVER_WHOLE if not np.isfinite(width) or n_whole < 2 else None


def static_spots(tr: WaveTrack, src: DerivedRows, times_s: np.ndarray) -> str | None:
    """A short, fast track whose darkness was already there before it "arrived".

    Ahead of a moving zone the interface is still in contact: where a segment is
    dark, the same columns a few frames earlier — when the zone was more than its
    own width upstream — are not. Static dark spots (texture shifted by an earlier
    slip, particles, noise near the level) that the linker lined up across a few
    frames fail this. Judged only where the track moves by more than its width in
    those frames and the earlier frame exists.
    """
    dt = float(np.median(np.diff(times_s))) if len(times_s) > 1 else 1.0
    v = abs(tr.v_px_s) * dt                      # px per frame
    width = tr.width_px if np.isfinite(tr.width_px) else 4.0
    if not (v > 0):
        return None
    lag = int(np.ceil((width + 2.0) / v)) + 1   # frames for the zone to be clear of its own place
    n, w = src.shape
    static = judged = 0
    for sg in tr.segments:
        f0 = sg.frame - lag
        if f0 < 0 or not (np.isfinite(sg.lead_lo) and np.isfinite(sg.lead_hi)):
            continue
        a, b = int(np.floor(max(sg.lead_lo, 0))), int(np.ceil(min(sg.lead_hi, w - 1))) + 1
        if b - a < 1:
            continue
        own = float(np.mean(src.block(sg.frame, sg.frame + 1)[0, a:b]))
        before = float(np.mean(src.block(f0, f0 + 1)[0, a:b]))
        if not own > 0:
            continue
        judged += 1
        static += before >= 0.5 * own
    if judged >= 2 and static * 2 > judged:
        return Rejected.STATIC_SPOTS
    return None


def in_wake(tr: WaveTrack, strong: WaveTrack, times_s: np.ndarray, *, compare_mass: bool = True,
            dt: float | None = None, settings: WaveSettings = WaveSettings()) -> bool:
    """True when most of ``tr``'s segments lie behind ``strong``'s zone, in its wake
    (up to ``settings.wake_frames`` frames after it), and ``tr`` is weaker (unless
    ``compare_mass`` is False)."""
    f = strong.fits["centre"]
    v = f.v
    hw = 0.5 * (strong.width_px if np.isfinite(strong.width_px) else 4.0)
    st = strong.times
    t_first = st.min()
    if dt is None:
        dt = frame_dt(times_s)
    t_end = st.max() + settings.wake_frames * dt
    ts = tr.times
    xm = np.array([s.x_mass for s in tr.segments])
    near = (t_first <= ts) & (ts <= t_end)
    behind = (f.x(ts) - xm) * np.sign(v)          # > 0: behind the zone
    reach = abs(v) * np.minimum(ts - t_first, settings.wake_frames * dt) + 2 * hw
    inside = int(np.count_nonzero(near & (-hw <= behind) & (behind <= reach)))
    # a wake is much fainter than the zone that left it; the next wave of a dense train,
    # as dark as this one, follows at the same speed within the wake's reach: per
    # segment (not summed: the two may be seen in different numbers of frames)
    fainter = median_1d(np.array([q.mass for q in tr.segments])) < \
        settings.wake_mass_ratio * median_1d(np.array([q.mass for q in strong.segments]))
    # right on the heels of the wave (seen from at most 3 frames after it): the wake of a
    # fast smear can be darker per frame than the smear itself; then the total decides
    close = ts.min() - st.max() <= 3 * dt
    weaker = fainter or (close and sum(q.mass for q in tr.segments) < sum(q.mass for q in strong.segments))
    return inside >= 0.5 * len(tr.segments) and (weaker or not compare_mass)


def drop_wakes(accepted: list[WaveTrack], times_s: np.ndarray, info: dict, *,
               settings: WaveSettings = WaveSettings()) -> list[WaveTrack]:
    """A '+' wave leaves a wake of imperfect contact that fades; its patches can line up
    into a weak "band" behind it: drop a weaker track that lives in a stronger one's
    wake (counted as :attr:`Rejected.IN_WAKE`). Returns the others by first frame."""
    dt = frame_dt(times_s)
    accepted = sorted(accepted, key=lambda q: -sum(s.mass for s in q.segments))
    kept = []
    for tr in accepted:
        if any(in_wake(tr, k, times_s, dt=dt, settings=settings) for k in kept):
            count(info, Rejected.IN_WAKE)
        else:
            kept.append(tr)
    kept.sort(key=lambda q: q.segments[0].frame)
    return kept


def short_and_concurrent(a: WaveTrack, fast: WaveTrack) -> bool:
    """A short plain-diagram track while a fast blurred wave crosses the view: in that
    time the wake and the slipping particles change everywhere; it is an artefact."""
    return len(a.segments) < 6 and a.times.min() <= fast.times.max() and a.times.max() >= fast.times.min()


def superseded(a: WaveTrack, fast: list[WaveTrack], times_s: np.ndarray, *,
               settings: WaveSettings = WaveSettings()) -> str | None:
    """A plain-diagram wave that the frame-difference pass's waves ``fast`` replace: one
    of them is the same wave (whose fit was better: the caller keeps the plain one
    otherwise), or ``a`` lies in one's wake, or is short and seen while one crosses."""
    if any(same_wave(f, a) for f in fast) or \
            any(in_wake(a, f, times_s, compare_mass=False, settings=settings) for f in fast) or \
            any(short_and_concurrent(a, f) for f in fast):
        return Rejected.SUPERSEDED
    return None


def same_wave(a: WaveTrack, b: WaveTrack) -> bool:
    """Two tracks of one zone: close positions over their common frames."""
    fa, fb = a.fits["centre"], b.fits["centre"]
    t0 = max(a.times.min(), b.times.min())
    t1 = min(a.times.max(), b.times.max())
    if t1 < t0:
        return False
    tol = max(a.width_px if np.isfinite(a.width_px) else 4.0, b.width_px if np.isfinite(b.width_px) else 4.0)
    tt = np.linspace(t0, t1, 5)
    return bool(np.median(np.abs(fa.x(tt) - fb.x(tt))) < tol + 5)
