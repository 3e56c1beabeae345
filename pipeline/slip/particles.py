"""Unit slip from marker / dirt particles: dark blobs inside the contact, before vs after a wave.

Independent of the texture correlation of :mod:`pipeline.slip.unit_slip`: it uses only the
centroids of small dark blobs in the contact region. Every (before, after) pair
of blobs in a window votes for its displacement; the particles all moved by the
same unit slip, so the common displacement is the mode of the votes, refined
by the mean of the pairs that agree with it.
"""
from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
from scipy import ndimage

from ..masks import MaskModel, smooth
from .registration import prepare_texture_stack

__all__ = ["detect_particles", "particle_step", "particles_with_step", "marker_profile"]


def detect_particles(img: np.ndarray, mm: MaskModel, r0: int, x0: int, *,
                     min_area: int = 3, max_area: int = 600, level: float = 0.55) -> np.ndarray:
    """Centroids (x, y) in image coordinates of dark blobs inside the contact of a window.

    ``img`` is a flicker-corrected window taken at rows ``r0:`` and columns ``x0:``.
    A blob is a connected set of pixels darker than ``level`` (normalised scale,
    1 = contact) that does not touch the window border (the channel's edges are
    excluded by the caller's choice of rows), of ``min_area`` to ``max_area`` pixels;
    its centroid is weighted by its darkness below ``level``.

    Returns
    -------
    ndarray (n, 2)
        (x, y) of each blob (px, image coordinates).

    Examples
    --------
    >>> from pipeline.masks import Channel, MaskModel
    >>> C = np.full((40, 100), 1000.0, np.float32)
    >>> mm = MaskModel(C, C / 10, C.copy(), 0.5, Channel(5.0, 0.0, 35.0, 0.0, width=100, height=40),
    ...                np.ones((40, 100), bool))
    >>> yy, xx = np.mgrid[0:40, 0:100]
    >>> def blobs(dx):                      # dark markers of radius 3 px, moved by dx
    ...     img = C.copy()
    ...     for x0, y0 in ((20, 12), (50, 25), (70, 18)):
    ...         img[(xx - x0 - dx) ** 2 + (yy - y0) ** 2 <= 9] = 150.0
    ...     return img
    >>> detect_particles(blobs(0)[:, 10:60], mm, 0, 10).round(1).tolist()
    [[20.0, 12.0], [50.0, 25.0]]
    """
    h, w = img.shape
    B = mm.background_level[r0:r0 + h, x0:x0 + w]
    C = mm.contact_level[r0:r0 + h, x0:x0 + w]
    n = (smooth(img, 1.0, 1.0) - B) / np.maximum(C - B, 1e-6)
    dark = (n < level) & mm.valid_mask[r0:r0 + h, x0:x0 + w]
    lab, nlab = ndimage.label(dark)
    if nlab == 0:
        return np.zeros((0, 2))
    lab_f = lab.ravel()
    wgt = np.clip(level - n, 0, None).astype(np.float64).ravel()
    yy, xx = np.indices((h, w))
    # per-blob sums in one pass each (np.bincount, as ndimage.sum does inside)
    area = np.bincount(lab_f, minlength=nlab + 1)[1:]
    m = np.bincount(lab_f, wgt, minlength=nlab + 1)[1:]
    cy = np.bincount(lab_f, wgt * yy.ravel(), minlength=nlab + 1)[1:] / np.maximum(m, 1e-12)
    cx = np.bincount(lab_f, wgt * xx.ravel(), minlength=nlab + 1)[1:] / np.maximum(m, 1e-12)
    # a blob touching the window's border is cut: left out
    touches = np.zeros(nlab + 1, bool)
    touches[lab[0]] = touches[lab[-1]] = touches[lab[:, 0]] = touches[lab[:, -1]] = True
    keep = (area >= min_area) & (area <= max_area) & ~touches[1:]
    return np.column_stack([x0 + cx[keep], r0 + cy[keep]]).reshape(-1, 2)


def particle_step(windows: list, mm: MaskModel, max_slip_px: float, slope: float, *,
                  sign: int = +1) -> tuple[float, float, pd.DataFrame]:
    """Step of the particle trajectories across a wave (px along +x), its stderr and the tracks.

    Parameters
    ----------
    windows : list of SlipWindow
        From :func:`pipeline.slip.measure_slip` (``before``/``after`` mean images,
        ``xa``, ``rows``, frames).
    max_slip_px : float
        Largest displacement searched.
    slope : float
        Strip tilt d(row)/dx: particles move along the strip.
    sign : {+1, -1}
        Direction of V0 along x: the interface slips along V0 for both branches.

    Returns
    -------
    step_px, stderr_px : float
        NaN when no particle pair agrees.
    tracks : DataFrame
        ``track_id, frame, x_px, y_px`` (the before and after position of each matched particle).

    Examples
    --------
    >>> from pipeline.masks import Channel, MaskModel
    >>> C = np.full((40, 100), 1000.0, np.float32)
    >>> mm = MaskModel(C, C / 10, C.copy(), 0.5, Channel(5.0, 0.0, 35.0, 0.0, width=100, height=40),
    ...                np.ones((40, 100), bool))
    >>> yy, xx = np.mgrid[0:40, 0:100]
    >>> def blobs(dx):                      # dark markers of radius 3 px, moved by dx
    ...     img = C.copy()
    ...     for x0, y0 in ((20, 12), (50, 25), (70, 18)):
    ...         img[(xx - x0 - dx) ** 2 + (yy - y0) ** 2 <= 9] = 150.0
    ...     return img
    >>> from pipeline.slip import SlipWindow
    >>> win = SlipWindow(0, 100, (0, 40), [1], [9], blobs(0), blobs(7))
    >>> step, se, tracks = particle_step([win], mm, 30.0, 0.0)
    >>> round(step, 1), tracks["track_id"].nunique()
    (7.0, 3)
    """
    votes = _pair_votes(windows, mm, max_slip_px, slope, sign)
    empty = pd.DataFrame(columns=["track_id", "frame", "x_px", "y_px"])
    if not votes:
        return np.nan, np.nan, empty
    v = np.array(votes, dtype=float)
    # mode of the dx votes (0.5 px bins, lightly smoothed)
    bins = np.arange(0.0, max_slip_px + 0.5, 0.5) * (1 if sign > 0 else -1)
    bins = np.sort(bins)
    hist, edges = np.histogram(v[:, 0], bins=bins)
    hist = ndimage.gaussian_filter1d(hist.astype(float), 1.0)
    mode = 0.5 * (edges[int(np.argmax(hist))] + edges[int(np.argmax(hist)) + 1])
    near = np.abs(v[:, 0] - mode) < 1.5
    # the common step must stand out of the random pairings: >= 2 particles agreeing,
    # and clearly more than a random 3-px band of the searched range would hold
    n_near = int(near.sum())
    expected = len(v) * 3.0 / max(max_slip_px, 3.0)
    if n_near < 2 or n_near < 3.0 * expected:
        return np.nan, np.nan, empty
    ks = _one_vote_per_particle(v, near, mode)
    if ks.size < 2:
        return np.nan, np.nan, empty
    d = v[ks, 0]
    step = float(np.mean(d))
    se = float(np.std(d, ddof=1) / np.sqrt(d.size)) if d.size >= 2 else 0.5
    rows = []
    for tid, k in enumerate(ks):
        win = windows[int(v[k, 2])]
        rows.append((tid, int(np.median(win.frames_before)), v[k, 5], v[k, 6]))
        rows.append((tid, int(np.median(win.frames_after)), v[k, 7], v[k, 8]))
    return step, float(np.hypot(se, 0.05)), pd.DataFrame(rows, columns=["track_id", "frame", "x_px", "y_px"])


def _one_vote_per_particle(v: np.ndarray, near: np.ndarray, mode: float) -> np.ndarray:
    """Indices of the votes ``near`` the mode kept: per before-particle the match closest
    to the mode, and one per particle where overlapping windows see it twice."""
    best = {}
    for k in np.nonzero(near)[0]:
        key = (int(v[k, 2]), int(v[k, 3]))
        if key not in best or abs(v[k, 0] - mode) < abs(v[best[key], 0] - mode):
            best[key] = k
    uniq = {}
    for k in best.values():
        key = (round(v[k, 5] / 2.0), round(v[k, 6] / 2.0))
        uniq.setdefault(key, k)
    return np.array(sorted(uniq.values()), int)


def _pair_votes(windows: list, mm: MaskModel, max_slip_px: float, slope: float, sign: int) -> list[tuple]:
    """Every (before, after) pair of blobs in a window displaced forwards (along V0, by
    1 px to ``max_slip_px``) along the strip: (dx, dy, window, i_before, j_after,
    x_before, y_before, x_after, y_after)."""
    votes = []
    for wi, win in enumerate(windows):
        r0 = win.rows[0]
        pb = detect_particles(win.before, mm, r0, win.xa)
        pa = detect_particles(win.after, mm, r0, win.xa)
        if len(pb) == 0 or len(pa) == 0:
            continue
        d = pa[None, :, :] - pb[:, None, :]           # (nb, na, 2)
        dx, dy = d[..., 0], d[..., 1]
        # the interface slips along V0 for both branches (paper): only forward steps
        ok = (sign * dx > 1.0) & (sign * dx < max_slip_px) & (np.abs(dy - slope * dx) < 2.5)
        for i, j in zip(*np.nonzero(ok)):
            votes.append((dx[i, j], dy[i, j], wi, i, j, pb[i, 0], pb[i, 1], pa[j, 0], pa[j, 1]))
    return votes


def marker_profile(cache, mm: MaskModel, tracks: pd.DataFrame, window, times: np.ndarray,
                   pixel_size_m: float, *, max_frames: int = 60, radius: int = 6,
                   min_score: float = 0.45, geom=None) -> pd.DataFrame:
    """u_x(t) of marker particles *through* the passage, from template matching.

    The texture is hidden while the detached zone covers a point, but a black
    marker stays visible (dark on dark): its before-image patch is matched, frame
    by frame, along the segment between its before and after positions.
    Returns rows (t_s, x_m, ux_m, frame, in_zone=True) for frames whose match
    correlates at least ``min_score``; ux is along +x.

    ``geom`` (a :class:`pipeline.slip.WaveGeometry`), when given, skips the markers
    the wave's zone does not reach during the window's frames: such a marker is at
    rest (or already displaced) in all of them and would be dropped by the
    rest-then-displaced check anyway (kept when the step is too small to tell).

    Examples
    --------
    >>> import pandas as pd
    >>> list(marker_profile(None, None, pd.DataFrame(), None, np.arange(3.0), 1e-6).columns)
    ['t_s', 'x_m', 'ux_m', 'frame', 'in_zone']
    """
    cols = ["t_s", "x_m", "ux_m", "frame", "in_zone"]
    if tracks is None or len(tracks) == 0:
        return pd.DataFrame(columns=cols)
    f0 = int(window.frames_before[-1])
    f1 = int(window.frames_after[0])
    frames = np.unique(np.round(np.linspace(f0, f1, min(max_frames, f1 - f0 + 1))).astype(int))
    markers = _markers_to_follow(tracks, cache, mm.channel.width, radius, geom, times[frames])
    if not markers:
        return pd.DataFrame(columns=cols)
    # templates from the mean before-image, areas from every frame: each prepared in
    # stacks (same result as one by one), each marker matched in all its frames at once
    # (the mean patches of all markers in one pass over the before-frames, as one by one)
    tpls = prepare_texture_stack(np.stack(cache.means([(window.frames_before, (cy - radius, cy + radius + 1),
                                                        (cx - radius, cx + radius + 1))
                                                       for (_, _, _, cx, cy, *_) in markers])), None, taper=False)
    areas = _marker_areas(cache, markers, frames)
    out = []
    for k, (xb, yb, xa, cx, cy, lo_x, hi_x, lo_y, hi_y) in enumerate(markers):
        best, ix, fx = _match_in_frames(areas[k], tpls[k], 2 * radius + 1)
        x_f = lo_x + ix + fx + radius
        step = xa - xb
        # the material only moves between rest and the unit slip
        ok = (best >= min_score) & (min(0.0, step) - 1.5 <= x_f - xb) & (x_f - xb <= max(0.0, step) + 1.5)
        if ok.sum() < 4:
            continue
        u = (x_f - xb)[ok]
        # keep a marker only if it starts at rest and ends displaced by its own step
        if abs(np.median(u[:2])) < 1.5 and abs(np.median(u[-3:]) - (xa - xb)) < 1.5:
            for f, uu in zip(frames[ok], u):
                out.append((times[f], xb * pixel_size_m, uu * pixel_size_m, int(f), True))
    return pd.DataFrame(out, columns=cols)


def _markers_to_follow(tracks: pd.DataFrame, cache, w: int, radius: int, geom, t_frames: np.ndarray) -> list:
    """Per track whose before-patch and search area fit in the cache's rows and the image
    (and, with ``geom``, that the zone reaches): (xb, yb, xa, cx, cy, lo_x, hi_x, lo_y, hi_y),
    the before position, the after x, the patch centre and the search area (rows
    relative to the cache)."""
    h = cache.r1 - cache.r0
    if geom is not None:
        xc = geom.x(t_frames)
        # generous: twice the zone with its guard, plus the zone's travel between two sampled frames
        reach = 2.0 * (geom.half_width + max(4.0, 0.5 * geom.half_width)) + abs(geom.v) * float(
            np.max(np.diff(t_frames), initial=0.0))
    markers = []
    # the tracks' first and last positions, track by track (as groupby would give them)
    tid = tracks["track_id"].to_numpy()
    xy = tracks[["x_px", "y_px"]].to_numpy(float)
    order = np.argsort(tid, kind="stable")
    cuts = np.flatnonzero(np.diff(tid[order])) + 1
    for grp in np.split(order, cuts):
        if len(grp) < 2:
            continue
        (xb, yb), (xa, ya) = xy[grp[0]], xy[grp[-1]]
        yb_r, ya_r = yb - cache.r0, ya - cache.r0
        cx, cy = int(round(xb)), int(round(yb_r))
        if not (radius <= cx < w - radius and radius <= cy < h - radius):
            continue
        lo_x = int(np.floor(min(xb, xa))) - radius - 3
        hi_x = int(np.ceil(max(xb, xa))) + radius + 4
        lo_y = int(np.floor(min(yb_r, ya_r))) - radius - 3
        hi_y = int(np.ceil(max(yb_r, ya_r))) + radius + 4
        if lo_x < 0 or lo_y < 0 or hi_x > w or hi_y > h:
            continue
        if geom is not None and abs(xa - xb) > 4.0:
            # the zone never comes near the marker's segment in these frames
            if not np.any((xc + reach >= lo_x) & (xc - reach <= hi_x)):
                continue
        markers.append((xb, yb, xa, cx, cy, lo_x, hi_x, lo_y, hi_y))
    return markers


def _marker_areas(cache, markers: list, frames: np.ndarray) -> dict:
    """Marker k -> (n_frames, ah, aw) band-passed search areas, the areas of equal shape
    cropped and band-passed a few markers at a time (same result as one by one)."""
    n = frames.size
    by_shape: dict[tuple, list[int]] = {}
    for k, mk in enumerate(markers):
        by_shape.setdefault((mk[8] - mk[7], mk[6] - mk[5]), []).append(k)
    areas: dict[int, np.ndarray] = {}
    for ks_all in by_shape.values():
        for j in range(0, len(ks_all), 16):          # bounded temporaries
            ks = ks_all[j:j + 16]
            stack = np.concatenate([cache.crop(frames, (markers[k][7], markers[k][8]),
                                               (markers[k][5], markers[k][6])) for k in ks])
            prep = prepare_texture_stack(stack, None, taper=False)
            for i, k in enumerate(ks):
                areas[k] = prep[i * n:(i + 1) * n]
    return areas


def _match_in_frames(A: np.ndarray, tpl: np.ndarray, side: int):
    """Per frame of the (n, ah, aw) areas: the best normalised correlation with the
    template, its column in the area and a parabolic sub-pixel offset along x (one
    template matching over the areas stacked one above the other)."""
    n, ah = A.shape[0], A.shape[1]
    res = cv2.matchTemplate(np.ascontiguousarray(A.reshape(n * ah, -1)), np.ascontiguousarray(tpl),
                            cv2.TM_CCOEFF_NORMED)
    ny = ah - side + 1
    res = res[(np.arange(n)[:, None] * ah + np.arange(ny)[None, :]).ravel()].reshape(n, ny, -1)
    flat = res.reshape(n, -1)
    j = flat.argmax(axis=1)
    iy, ix = np.unravel_index(j, res.shape[1:])
    r_ = np.arange(n)
    best = res[r_, iy, ix]
    nx = res.shape[2]
    inner = (ix > 0) & (ix < nx - 1)
    a = res[r_, iy, np.clip(ix - 1, 0, nx - 1)]
    c = res[r_, iy, np.clip(ix + 1, 0, nx - 1)]
    d = a - 2 * best + c
    with np.errstate(invalid="ignore", divide="ignore"):
        fx = np.where(inner & (d < 0), 0.5 * (a - c) / np.where(d < 0, d, -1.0), 0.0)
    return best, ix, fx


def particles_with_step(windows: list, mm: MaskModel, step_px: float, slope: float, *,
                        tol_px: float = 1.5) -> pd.DataFrame:
    """Before/after pairs of dark blobs displaced by a known step (e.g. the texture's Δx).

    Not an independent slip measurement (that is :func:`particle_step`): it finds
    the markers to follow through the passage in :func:`marker_profile`. A pair
    counts when the after-blob lies within ``tol_px`` of the before-blob moved by
    ``step_px`` along the strip (slope ``slope``).

    Returns
    -------
    DataFrame
        ``track_id, frame, x_px, y_px``: the before and after position of each pair.

    Examples
    --------
    >>> from pipeline.masks import Channel, MaskModel
    >>> C = np.full((40, 100), 1000.0, np.float32)
    >>> mm = MaskModel(C, C / 10, C.copy(), 0.5, Channel(5.0, 0.0, 35.0, 0.0, width=100, height=40),
    ...                np.ones((40, 100), bool))
    >>> yy, xx = np.mgrid[0:40, 0:100]
    >>> def blobs(dx):                      # dark markers of radius 3 px, moved by dx
    ...     img = C.copy()
    ...     for x0, y0 in ((20, 12), (50, 25), (70, 18)):
    ...         img[(xx - x0 - dx) ** 2 + (yy - y0) ** 2 <= 9] = 150.0
    ...     return img
    >>> from pipeline.slip import SlipWindow
    >>> win = SlipWindow(0, 100, (0, 40), [1], [9], blobs(0), blobs(7))
    >>> particles_with_step([win], mm, 7.0, 0.0)["x_px"].round(1).tolist()
    [20.0, 27.0, 70.0, 77.0, 50.0, 57.0]
    """
    rows, tid, seen = [], 0, set()
    for win in windows:
        r0 = win.rows[0]
        pb = detect_particles(win.before, mm, r0, win.xa)
        pa = detect_particles(win.after, mm, r0, win.xa)
        for xb, yb in pb:
            key = (round(xb / 2.0), round(yb / 2.0))
            if key in seen or len(pa) == 0:
                continue
            d = pa - np.array([xb, yb])
            err = np.hypot(d[:, 0] - step_px, d[:, 1] - slope * step_px)
            j = int(np.argmin(err))
            if err[j] < tol_px:
                seen.add(key)
                rows.append((tid, int(np.median(win.frames_before)), xb, yb))
                rows.append((tid, int(np.median(win.frames_after)), pa[j, 0], pa[j, 1]))
                tid += 1
    return pd.DataFrame(rows, columns=["track_id", "frame", "x_px", "y_px"])
