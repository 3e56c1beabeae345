"""detect_waves: every detachment wave of a recording in its space–time diagrams.

A wave is a dark zone moving along the strip. Its speed ranges over two decades
and more (0.07 to ~200 px per frame), so bands of fast waves are *not*
connected in space–time. The method therefore works per frame and then links:

1. per frame, the *segments* of the channel-wide darkness profile
   (:mod:`~pipeline.waves.segments`);
2. segments are linked across frames into tracks (:mod:`~pipeline.waves.linking`);
3. each track is fitted (:mod:`~pipeline.waves.track_fit`) and judged
   (:mod:`~pipeline.waves.acceptance`); its speed is decided in
   :mod:`~pipeline.waves.speed`.

Two passes are independent and may run side by side (``map_tasks``): the plain
pass on the baseline-corrected diagram and the pass on the frame-to-frame
difference (fast, motion-blurred waves). With two or more waves found, the plain
pass runs again on baselines between the passages; the passes' waves are then
reconciled. Scheduling is the caller's: :func:`pipeline.parallel.process_map`
gives a ``map_tasks`` on forked processes.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from . import acceptance as acc
from .diagrams import (BLOCK_ROWS, DerivedRows, ScaledRows, column_percentile, piecewise_baseline_correct,
                       sampled_noise, smooth_x)
from .linking import link_segments, merge_fragments, split_track
from .segments import find_segments_block
from .settings import WaveSettings
from .speed import combined_speed, fast_wave_speed
from .track_fit import fit_track, use_run_centroid
from .types import Segment, WaveTrack

__all__ = ["detect_waves"]


@dataclass(frozen=True)
class _Pass:
    """What every detection pass of one recording shares."""

    times_s: np.ndarray
    scales: tuple
    level: float | None
    min_frames: int
    min_travel_px: float
    max_jump_px: float
    settings: WaveSettings


def detect_waves(darkness: np.ndarray, times_s: np.ndarray, line_darkness=(), *,
                 min_frames: int = 3, min_travel_px: float = 8.0, level: float | None = None,
                 max_jump_px: float | None = None, scales_px=(2.0, 6.0, 16.0),
                 settings: WaveSettings | None = None, map_tasks=map,
                 diff_out: np.ndarray | None = None) -> tuple[list[WaveTrack], dict]:
    """Find the waves of a recording in its channel-wide darkness diagram.

    Parameters
    ----------
    darkness : ndarray (n_frames, width)
        Channel-wide darkness diagram (mean of 1 - normalised image); float16/32/64.
    times_s : ndarray (n_frames,)
        Exact frame times.
    line_darkness : sequence of (name, ndarray (n_frames, width))
        Diagrams along the lines P1–P3, fitted too (their spread enters the error).
    min_frames, min_travel_px : int, float
        A band must be seen in this many frames and travel this far (coherent motion).
    level : float, optional
        Detection level on the baseline-corrected darkness; default 6 noise sigmas
        (at least 0.02).
    max_jump_px : float, optional
        How far a one-point track looks for its next segment; default half the width.
    scales_px : sequence of float
        Smoothing scales along x (px) besides none; those above width / 8 are left out.
    settings : WaveSettings, optional
        The tuning knobs (default ``WaveSettings()``).
    map_tasks : callable
        ``map_tasks(fn, items)`` returns ``[fn(item) for item in items]`` (any order of
        work, results in order): the plain and the difference passes are independent
        and may run side by side, e.g. on forked processes
        (:func:`pipeline.parallel.process_map`); default: the builtin ``map``.
    diff_out : ndarray (n_frames, width) float32, optional
        Where the difference pass keeps its (median-filtered) frame-difference
        diagram, which the speed checks read afterwards: memory shared with the
        processes ``map_tasks`` runs the passes on (``pipeline.parallel.shared_empty``).
        Without it, the pass returns the diagram with its result.

    Returns
    -------
    tracks : list of WaveTrack
        Accepted waves, fitted (``v_px_s`` signed along +x, ``se_v_px_s``).
    info : dict
        Detection level, noise, number of candidate tracks and why they were rejected.

    Examples
    --------
    >>> n, w, dt = 120, 160, 2e-4
    >>> x = np.arange(w)
    >>> D = np.random.default_rng(0).normal(0, 0.01, (n, w))
    >>> for i in range(n):
    ...     D[i] += np.clip(np.minimum(x + 0.5 - (2 * i - 16), (2 * i - 4) - (x - 0.5)), 0, 1)
    >>> tracks, info = detect_waves(D, np.arange(n) * dt, [("P1", D), ("P2", D), ("P3", D)])
    >>> len(tracks), round(tracks[0].v_px_s * dt, 2)     # 2 px per frame
    (1, 2.0)
    """
    cfg = settings if settings is not None else WaveSettings()
    n_frames, w = darkness.shape
    times_s = np.asarray(times_s, float)
    opts = _Pass(times_s, tuple([0.0] + [s for s in scales_px if s < w / 8]), level, min_frames, min_travel_px,
                 0.5 * w if max_jump_px is None else max_jump_px, cfg)
    fast_pass = cfg.fast_pass and n_frames >= 4
    if fast_pass:
        task = functools.partial(_first_pass, darkness=darkness, line_darkness=line_darkness, opts=opts,
                                 diff_out=diff_out)
        (accepted, info), (acc_d, _, full) = list(map_tasks(task, ("plain", "difference")))
        # the speed checks read the kept difference diagram and the lines' difference rows
        diff_diagrams = [diff_out if full is None else full] + \
            [DerivedRows(arr, "diff", median_px=cfg.fast_median_px) for _, arr in line_darkness]
    else:
        accepted, info = _first_pass("plain", darkness=darkness, line_darkness=line_darkness, opts=opts)
    # the waves found by either pass (a fast wave is often in both)
    found = list(accepted) + [f for f in (acc_d if fast_pass else [])
                              if not any(acc.same_wave(f, a) for a in accepted)]
    if len(found) >= 2 and cfg.piecewise_baseline:
        accepted, info = _second_pass(darkness, line_darkness, found, accepted, info, opts)
    if fast_pass:
        accepted = _with_fast_waves(accepted, acc_d, diff_diagrams, info, opts)
    return accepted, info


def _first_pass(kind: str, *, darkness, line_darkness, opts: _Pass, diff_out=None):
    """The plain pass (``kind`` "plain": tracks, info) or the frame-difference pass
    ("difference": tracks, info, and its diagram unless it was kept in ``diff_out``).

    In the frame-to-frame difference only what became dark since the previous frame
    remains — the moving zone, without its slowly fading wake (which can be darker
    than a motion-blurred zone) and without static texture; a running median along x
    removes what is narrow (particles that jumped by the slip, wake patches) and keeps
    the wide, shallow smear of a fast zone.
    """
    cfg = opts.settings
    if kind == "plain":
        D = DerivedRows(darkness, "base", column_percentile(darkness, cfg.baseline_q))
        lines = [(name, DerivedRows(arr, "base", column_percentile(arr, cfg.baseline_q)))
                 for name, arr in line_darkness]
        return _detect_pass(D, lines, opts)
    Dd = DerivedRows(darkness, "diff", median_px=cfg.fast_median_px)
    Dd.materialize(np.empty(darkness.shape, np.float32) if diff_out is None else diff_out)
    lines_d = [(name, DerivedRows(arr, "diff", median_px=cfg.fast_median_px)) for name, arr in line_darkness]
    accepted, info = _detect_pass(Dd, lines_d, opts, centroid=True)
    return accepted, info, (Dd.full if diff_out is None else None)


def _second_pass(darkness, line_darkness, found, accepted, info, opts: _Pass):
    """The plain pass again, on each column's contact state between the passages of the
    waves found, reconciled with the first.

    A mark (particle, dirt line) the waves carry into the view stands still between two
    passages and jumps by the slip at each: with one baseline per column it is a static
    dark spot, and a zone passing next to it merges with it (the track breaks, or joins
    the mark). With one wave a mark jumps once, at the passage itself: the first pass's
    baselines hold (this pass runs with two or more waves).
    """
    q = opts.settings.baseline_q
    laws = [_law(tr) for tr in found]
    D2 = DerivedRows(piecewise_baseline_correct(darkness, opts.times_s, laws, q=q), "array")
    lines2 = [(name, DerivedRows(piecewise_baseline_correct(arr, opts.times_s, laws, q=q), "array"))
              for name, arr in line_darkness]
    acc2, info2 = _detect_pass(D2, lines2, opts)
    info2["pass1_n"] = len(accepted)
    # the second pass's counts (candidates, rejections); the first pass's other entries
    return _reconcile_passes(accepted, acc2), {**info, **info2}


def _with_fast_waves(accepted, acc_d, diagrams, info, opts: _Pass):
    """The plain waves and the difference pass's fast ones, reconciled; fast speeds checked.

    A slow difference-pass track is left to the plain diagram (the difference only has
    edges) when the plain diagram found it: its segments can also be swallowed by static
    spots (texture shifted by a large slip) and the track rejected there. Of a wave both
    passes found, the plain-diagram fit is kept when its relative error is no larger;
    plain tracks in a fast wave's wake, or short ones while it crosses, are superseded.
    """
    cfg, times_s = opts.settings, opts.times_s
    dt = float(np.median(np.diff(times_s)))
    fast = []
    for tr in acc_d:
        wd = tr.width_px if np.isfinite(tr.width_px) else 4.0
        if abs(tr.v_px_s) * dt < max(0.5 * wd, 4.0) and any(acc.same_wave(tr, a) for a in accepted):
            continue
        tr.source = "difference"
        fast.append(tr)
    if fast:
        keep = []
        for a in accepted:
            twin = [f for f in fast if acc.same_wave(f, a)]
            if twin and np.sign(twin[0].v_px_s) == np.sign(a.v_px_s) and \
                    a.se_v_px_s / abs(a.v_px_s) <= twin[0].se_v_px_s / abs(twin[0].v_px_s):
                fast.remove(twin[0])          # the plain-diagram fit is as good: keep it
                keep.append(a)
            elif acc.superseded(a, fast, times_s, settings=cfg):
                acc.count(info, acc.Rejected.SUPERSEDED)
            else:
                keep.append(a)
        accepted = keep + fast
    info["fast_pass_waves"] = len(fast)
    if cfg.fast_xcorr_check:
        for tr in fast:
            tr.set_speed(fast_wave_speed(tr, diagrams, times_s, windowed=cfg.fast_windowed))
    accepted = acc.drop_wakes(accepted, times_s, info, settings=cfg)
    if cfg.xcorr_combine_px is not None:
        for tr in accepted:
            if tr.source == "diagram" and abs(tr.v_px_s) * dt >= cfg.xcorr_combine_px:
                tr.set_speed(combined_speed(tr, diagrams, times_s))
    return accepted


def _reconcile_passes(first: list, second: list) -> list:
    """The plain pass on the piecewise baselines (``second``), except where it broke a wave
    that the first pass saw whole: a first-pass track matching two or more second-pass
    tracks (two zones crossing each other) replaces them; of a one-to-one match the
    second pass's is kept (the first may hold a mark's segments). A first-pass track
    the second pass does not see at all was a mark (dark before and after a passage),
    not a wave."""
    out, used = [], set()
    for p in first:
        match = [j for j, q in enumerate(second) if j not in used and acc.same_wave(p, q)]
        if len(match) >= 2:
            out.append(p)
        elif match:
            out.append(second[match[0]])
        used.update(match)
    out.extend(q for j, q in enumerate(second) if j not in used)
    return out


def _law(tr: WaveTrack):
    """A wave's passage for :func:`piecewise_baseline_correct`: (x0, v, t_ref, half width, t_lo, t_hi)."""
    f = tr.fits["centre"]
    hw = 0.5 * (tr.width_px if np.isfinite(tr.width_px) else 4.0) + 3.0
    # the passage cuts every column along the whole line, not only where the wave was
    # seen: a track broken by a mark covers only part of the view, and a cut where the
    # wave never went only splits a stick interval in two (harmless)
    return (f.x0, f.v, f.t_ref, hw, -np.inf, np.inf)


def _detect_pass(src: DerivedRows, line_src, opts: _Pass, *, centroid: bool = False):
    """One detection pass: segments at several scales, linking, fits and acceptance.

    ``src`` and the lines give the diagram's rows by blocks; the smoothed versions are
    made block by block, never whole (memory). ``centroid``: the difference pass (its
    tracks are re-centred on the whole runs' centroids and need not be seen on the lines).
    """
    cfg, times_s, scales = opts.settings, opts.times_s, opts.scales
    n_frames, w = src.shape
    sigma = sampled_noise(src, 0.0, max_pairs=cfg.noise_max_pairs)
    level = max(6.0 * sigma, 0.02) if opts.level is None else opts.level
    # multi-scale: a blurred fast zone is wide and shallow, smoothing along x keeps
    # its darkness and lowers the noise
    levels = [level if sc == 0 else max(6.0 * sampled_noise(src, sc, max_pairs=cfg.noise_max_pairs), 0.01)
              for sc in scales]
    segs: list[list[Segment]] = []
    for a in range(0, n_frames, BLOCK_ROWS):
        b = min(n_frames, a + BLOCK_ROWS)
        blk = src.block(a, b)
        P = [blk if sc == 0 else smooth_x(blk, sc) for sc in scales]
        segs.extend(find_segments_block(P, levels, range(a, b), times_s[a:b]))
        del blk, P
    tracks = merge_fragments(link_segments(segs, opts.max_jump_px))
    info = {"level": float(level), "levels": [float(x) for x in levels], "noise": float(sigma),
            "n_candidates": len(tracks), "rejected": {}}
    lines = [(name, ScaledRows(Dl, scales, max_pairs=cfg.noise_max_pairs)) for name, Dl in line_src]
    accepted = []
    todo = [(tr, 0) for tr in tracks]
    while todo:
        tr, depth = todo.pop()
        if centroid:
            use_run_centroid(tr)
        why = fit_track(tr, w, lines, min_frames=opts.min_frames, min_travel_px=opts.min_travel_px,
                        need_lines=not centroid, settings=cfg)
        if why is None and len(tr.segments) < 4 * opts.min_frames:
            why = acc.static_spots(tr, src, times_s)
        if why == acc.Rejected.INCONSISTENT_VELOCITY and depth < 2 and len(tr.segments) >= 2 * opts.min_frames:
            # a static dark spot (a particle that slipped) can capture a passing zone:
            # split the track where two straight pieces fit best and judge each piece
            parts = split_track(tr)
            if parts:
                todo.extend((p, depth + 1) for p in parts)
                continue
        if why:
            acc.count(info, why)
        else:
            accepted.append(tr)
    return acc.drop_wakes(accepted, times_s, info, settings=cfg), info
