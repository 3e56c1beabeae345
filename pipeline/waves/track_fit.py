"""Fitting a candidate track: trimmed ends, zone width, straight lines on the channel
and on the lines P1–P3, the line depths, then its speed and the rules it must pass.

The centre, leading and trailing edges are fitted against the exact frame times by
a robust (soft-L1) straight line, on the channel and on each line; the speed is
decided in :mod:`pipeline.waves.speed` and the rejection rules are those of
:mod:`pipeline.waves.acceptance`.
"""
from __future__ import annotations

import numpy as np

from . import acceptance as acc
from .._stats import median_1d
from .linefit import fit_line
from .linking import segment_width
from .segments import walk_half_peak
from .settings import WaveSettings
from .speed import fitted_speed
from .types import LineFit, WaveTrack

__all__ = ["fit_track", "trim_faint_ends", "trim_static_ends", "use_run_centroid", "edges_near_rows"]


def fit_track(tr: WaveTrack, w: int, lines, *, min_frames: int, min_travel_px: float,
              need_lines: bool = True, settings: WaveSettings = WaveSettings()) -> str | None:
    """Fit a candidate track and judge it: the reason it is not a wave, or None.

    Parameters
    ----------
    tr : WaveTrack
        A linked candidate. Its faint and still ends are trimmed; on success its
        ``fits``, widths, ``line_depth`` and speed are set.
    w : int
        Width of the diagram (px).
    lines : list of (name, ScaledRows)
        The line diagrams P1–P3 (baseline-corrected or frame differences).
    min_frames, min_travel_px : int, float
        A wave is seen in this many frames and travels this far.
    need_lines : bool
        A short track must be found again on two lines (not asked of the difference
        pass: the smear of a very fast zone is too shallow on a single line, and that
        pass has its own speed check).
    settings : WaveSettings

    Returns
    -------
    str or None
        One of the :class:`~pipeline.waves.acceptance.Rejected` reasons.
    """
    trim_faint_ends(tr, fraction=settings.trim_mass_fraction)
    trim_static_ends(tr, min_run=settings.static_end_frames)
    why = acc.too_few_frames(tr, min_frames) or \
        acc.short_track_with_gaps(tr, min_frames, settings.short_track_coverage)
    if why:
        return why
    t = tr.times
    lo = np.array([s.lead_lo for s in tr.segments])
    hi = np.array([s.lead_hi for s in tr.segments])
    both = np.isfinite(lo) & np.isfinite(hi)
    widths = hi - lo
    width = float(median_1d(widths[both])) if both.any() else np.nan     # finite there: = np.nanmedian
    tr.width_px = width
    tr.width_int_px = float(median_1d(np.array([s.mass for s in tr.segments])))
    fits = _centre_and_edges(tr, t, lo, hi, both, width, min_travel_px)
    if isinstance(fits, str):
        return fits
    f_c = fits["centre"]
    why = acc.motion_check(f_c, t, width, min_travel_px)
    if why:
        return why
    hw = 0.5 * (width if np.isfinite(width) else 4.0)
    margin = max(4.0, 0.5 * hw + 2)
    # the columns the track's windows reach, and a margin for the half-peak walks:
    # the line rows are smoothed only there (the same values as whole rows)
    xp_all = f_c.x(t)
    n_cols = lines[0][1].D.shape[1] if lines else w
    wa, wb = _windows(xp_all, hw, margin, n_cols)
    ext = int(max(16.0, 2.0 * hw)) + 2
    band = (max(0, int(wa.min()) - ext), min(n_cols, int(wb.max()) + ext))
    frames = [s.frame for s in tr.segments]
    fits.update(_line_fits(lines, frames, t, xp_all, hw, margin, band, n_cols))
    if need_lines:
        why = acc.not_seen_on_lines(tr, fits, [name for name, _ in lines], min_frames)
        if why:
            return why
    if len(lines) >= 2:
        tr.line_depth = _line_depths(lines, frames, band, wa, wb)
        why = acc.not_dark_across_channel(tr.line_depth)
        if why:
            return why
    tr.fits = fits
    if tr.use_run:
        oc = np.array([getattr(s, "orig_centre", np.nan) for s in tr.segments])
        f_h = fit_line(t, oc) if np.isfinite(oc).sum() >= 3 else None
        if f_h is not None:
            fits["halfpeak"] = f_h      # enters the spread (error), not the estimate
    tr.set_speed(fitted_speed(fits, speed_from=settings.speed_from))
    return acc.speed_not_significant(tr.v_px_s, tr.se_v_px_s) or acc.never_seen_whole(width, int(both.sum()))


def _centre_and_edges(tr: WaveTrack, t, lo, hi, both, width, min_travel_px) -> dict | str:
    """The channel fits ``centre``, ``edge_lo``, ``edge_hi`` (those that exist), or the
    reason the track fails.

    The centre is the mid-edges where the zone is seen whole; a zone never fully in
    view (wider than the view?) takes the mean of the edge fits, else one edge, else
    the darkness centroids.
    """
    xc = np.where(both, 0.5 * (lo + hi), np.nan)
    f_c = fit_line(t[both], xc[both]) if both.sum() >= 3 else None
    if f_c is not None:
        # most candidates (static texture, particles) fail on the centre fit alone:
        # judge it before fitting the edges (same verdict, two fits fewer)
        why = acc.motion_check(f_c, t, width, min_travel_px)
        if why:
            return why
    f_lo = fit_line(t, lo)
    f_hi = fit_line(t, hi)
    if f_c is None and f_lo is not None and f_hi is not None:
        f_c = LineFit(0.5 * (f_lo.v + f_hi.v), 0.5 * (f_lo.x0 + f_hi.x0), f_lo.t_ref,
                      0.5 * np.hypot(f_lo.se_v, f_hi.se_v), min(f_lo.n, f_hi.n),
                      max(f_lo.resid_scale, f_hi.resid_scale), 0.0)
    if f_c is None:
        f_c = f_lo or f_hi
    if f_c is None:
        xm = np.array([s.x_mass for s in tr.segments])
        f_c = fit_line(t, xm)
        if f_c is None:
            return acc.Rejected.NO_EDGES
    fits = {"centre": f_c}
    if f_lo is not None:
        fits["edge_lo"] = f_lo
    if f_hi is not None:
        fits["edge_hi"] = f_hi
    return fits


def _line_fits(lines, frames, t, xp_all, hw, margin, band, n_cols) -> dict:
    """The centre fit on each line: its half-peak edges near the channel track, on the
    finest smoothing scale that is small against the (blurred) zone."""
    fits = {}
    for name, versions in lines:
        k_ok = [k for k, sc in enumerate(versions.scales) if sc <= 0.25 * max(2 * hw, 1.0)] or [0]
        lv = versions.level(k_ok[-1])
        res = edges_near_rows(versions.rows(k_ok[-1], frames, band), xp_all, hw, margin, lv,
                              c0=band[0], n_full=n_cols)
        if res is None:      # a zone wider than the band: whole rows
            res = edges_near_rows(versions.rows(k_ok[-1], frames), xp_all, hw, margin, lv)
        llo, lhi = res
        ok = np.isfinite(llo) & np.isfinite(lhi)
        if ok.sum() >= 3:
            fl = fit_line(t[ok], 0.5 * (llo[ok] + lhi[ok]))
            if fl is not None:
                fits[name] = fl
    return fits


def _line_depths(lines, frames, band, wa, wb) -> np.ndarray:
    """Per line, the median over frames of its darkest value in the track's windows
    (smoothing scale 2, or the coarsest there is)."""
    depth = []
    for name, versions in lines:
        R = versions.rows(min(2, len(versions.scales) - 1), frames, band)
        vals, _ = _window_max(R, wa - band[0], wb - band[0])
        vals = vals[wb > wa]
        depth.append(float(median_1d(vals)) if vals.size else 0.0)
    return np.array(depth)


def trim_faint_ends(tr: WaveTrack, *, fraction: float = WaveSettings.trim_mass_fraction) -> None:
    """Drop the segments at either end of a track that carry almost none of its darkness.

    A zone that heals in view (or a static mark where it stopped: the slip ends
    there) leaves faint segments that the linker can keep attaching for many frames;
    they would bend the fitted speed. A zone's integrated darkness changes smoothly
    as it grows or heals, never by a factor of ten from one frame to the next, so
    only the faint ends (below ``fraction`` of the track's median) go, on tracks of
    6 segments or more.
    """
    n = len(tr.segments)
    if n < 6:
        return
    mass = np.array([s.mass for s in tr.segments], float)
    strong = mass >= fraction * float(np.median(mass))
    if strong.all() or not strong.any():
        return
    i0 = int(np.argmax(strong))
    i1 = n - int(np.argmax(strong[::-1]))
    if i0 > 0 or i1 < n:
        tr.segments = tr.segments[i0:i1]


def trim_static_ends(tr: WaveTrack, *, min_run: int = WaveSettings.static_end_frames) -> None:
    """Drop a still run of segments at either end of a moving track: a mark.

    A mark (particle, dirt line) that an earlier wave carried into the view stands
    still there until the next wave reaches it; as that wave enters next to it, the
    linker can take the mark's segments of the stick phase for the wave's first
    frames (or, at the far edge, its last ones). A zone moves in every frame it is
    seen: an end run of at least ``min_run`` segments whose centres stay within
    a few px of each other, while the rest of the track travels many times that, is
    not part of it.
    """
    n = len(tr.segments)
    if n < 2 * min_run:
        return
    xs = np.array([s.x_mass for s in tr.segments], float)
    w = _middle_nan_last(np.array([segment_width(s) for s in tr.segments]))
    tol = max(2.0, 0.25 * (w if np.isfinite(w) else 4.0))
    if np.ptp(xs) < 6 * tol:
        return

    def still_run(x):
        k = 1
        while k < x.size and abs(x[k] - x[0]) <= tol:
            k += 1
        return k

    head = still_run(xs)
    tail = still_run(xs[::-1])
    i0 = head if head >= min_run else 0
    i1 = n - tail if tail >= min_run else n
    if i1 - i0 >= min_run and (i0 > 0 or i1 < n):
        tr.segments = tr.segments[i0:i1]


def _middle_nan_last(a: np.ndarray) -> float:
    """The median of the sorted values with NaN sorted last (``np.sort``): the NaN width
    of a segment cut by the border counts as wider than any, so a track seen whole in
    most frames keeps a finite typical width (``np.median`` would give NaN)."""
    s = np.sort(a)
    n = s.size
    h = n // 2
    return float(s[h]) if n % 2 else 0.5 * (float(s[h - 1]) + float(s[h]))


def use_run_centroid(tr: WaveTrack) -> None:
    """Re-centre a fast-pass track's edges on the centroid of each whole run.

    For wide, shallow (motion-blurred) runs the half-peak edges follow noise and
    particles, while the centroid of the whole run is comoving. The half-peak
    centres are kept (``orig_centre``); their slope enters the error as a spread.
    """
    tr.use_run = True
    for s in tr.segments:
        s.orig_centre = (0.5 * (s.lead_lo + s.lead_hi) if np.isfinite(s.lead_lo) and np.isfinite(s.lead_hi)
                         else np.nan)
        if s.run_touches or not np.isfinite(s.x_run):
            continue
        if np.isfinite(s.lead_lo) and np.isfinite(s.lead_hi):
            half = 0.5 * (s.lead_hi - s.lead_lo)
            s.lead_lo, s.lead_hi = s.x_run - half, s.x_run + half


def _windows(xp: np.ndarray, half_width: float, margin: float, n: int):
    """The windows [a, b) around the predicted positions ``xp`` where a line's zone is looked for."""
    a = np.maximum(0, np.floor(xp - half_width - margin)).astype(np.int64)
    b = np.minimum(n, np.ceil(xp + half_width + margin) + 1).astype(np.int64)
    return a, b


def _window_max(R: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Per row j of ``R``: the maximum of R[j, a_j:b_j] and its first position (-inf / a_j
    for an empty window)."""
    L = int(max(1, (b - a).max(initial=1)))
    idx = a[:, None] + np.arange(L)[None, :]
    inside = idx < b[:, None]
    vals = np.where(inside, R[np.arange(R.shape[0])[:, None], np.minimum(idx, R.shape[1] - 1)], -np.inf)
    k = np.argmax(vals, axis=1)
    rows = np.arange(R.shape[0])
    return vals[rows, k].astype(np.float64), a + k


def edges_near_rows(R: np.ndarray, xp: np.ndarray, half_width: float, margin: float,
                    level: float, *, c0: int = 0, n_full: int | None = None):
    """Half-peak edges of the dark zone near ``xp[j]`` in each row j of ``R``.

    In the window ``xp ± (half_width + margin)`` the peak must reach twice
    ``level``; the edges are its half-peak crossings (NaN where not found or at the
    row's border).

    Parameters
    ----------
    R : ndarray (n_rows, n_cols)
        Rows of a line diagram; may hold only the columns ``c0 : c0 + n_cols`` of
        rows ``n_full`` wide (a band around the track).
    xp : ndarray (n_rows,)
        Predicted zone centre per row, in full-row coordinates.
    half_width, margin, level : float

    Returns
    -------
    (lo, hi) or None
        None when a half-peak walk reached a band edge that is not a border of the
        row (the band was too narrow: the caller uses whole rows).

    Examples
    --------
    >>> R = np.zeros((1, 30)); R[0, 10:16] = 1.0
    >>> lo, hi = edges_near_rows(R, np.array([12.5]), 3.0, 2.0, 0.1)
    >>> float(lo[0]), float(hi[0])
    (9.5, 15.5)
    """
    nb = R.shape[1]
    n = nb if n_full is None else n_full
    a, b = _windows(np.asarray(xp, float), half_width, margin, n)
    lo = np.full(R.shape[0], np.nan)
    hi = np.full(R.shape[0], np.nan)
    if not R.shape[0]:
        return lo, hi
    peak, ip = _window_max(R, a - c0, b - c0)
    ok = (b - a >= 2) & ~(peak < 2 * level)
    if ok.any():
        j = np.flatnonzero(ok)
        flat = np.ascontiguousarray(R).reshape(-1)
        half = 0.5 * peak[j]
        lo[j] = walk_half_peak(flat, j * nb, ip[j], -1, half, nb) + c0
        hi[j] = walk_half_peak(flat, j * nb, ip[j], +1, half, nb) + c0
        if (c0 > 0 and np.isnan(lo[j]).any()) or (c0 + nb < n and np.isnan(hi[j]).any()):
            return None
    return lo, hi
