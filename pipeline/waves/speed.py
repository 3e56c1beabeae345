"""Where a wave's speed and its standard error are decided.

Every speed a :class:`~pipeline.waves.types.WaveTrack` carries is computed here and
returned as a :class:`Speed` (nothing here changes a track; the detection records
the value with ``WaveTrack.set_speed``):

* :func:`fitted_speed` — every track: the median of the centre slopes (channel and
  lines P1–P3) and of the leading edge counted twice (``WaveSettings.speed_from``);
  the error combines the fits' statistics, their spread and a 0.1 % floor;
* :func:`fast_wave_speed` — waves of the frame-difference pass: the windowed
  centroid speed *replaces* the fitted one, and the scatter of the three
  estimates (windowed, fitted, frame shift) enters the error;
* :func:`combined_speed` — fast plain-diagram waves (``WaveSettings.xcorr_combine_px``):
  the fitted and the frame-shift speeds combined by inverse variance (Birge ratio).

The speeds are in px/s, signed along +x; measure.py converts them to m/s.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linefit import fit_line
from .types import LineFit, WaveTrack

__all__ = ["Speed", "fitted_speed", "fast_wave_speed", "combined_speed", "pair_xcorr_speed",
           "windowed_centroid_fit"]

_NAN = float("nan")


@dataclass(frozen=True)
class Speed:
    """A wave's speed (px/s, signed along +x) and its standard error, with the
    independent estimates that went into it (NaN where not made)."""

    v_px_s: float
    se_v_px_s: float
    v_xcorr_px_s: float = _NAN
    se_xcorr_px_s: float = _NAN
    v_windowed_px_s: float = _NAN


def fitted_speed(fits: dict, *, speed_from: str = "lead+centres") -> Speed:
    """The speed of a track from its line fits, with an honest standard error.

    Parameters
    ----------
    fits : dict of name -> LineFit
        ``"centre"`` (required), the edges ``"edge_lo"``/``"edge_hi"``, the centres
        on the lines (names starting with ``"P"``) and ``"halfpeak"`` (the half-peak
        centre of a re-centred fast-pass track), in the order they were made.
    speed_from : str
        ``"lead+centres"``: median of the centre slopes and of the leading edge
        counted twice (the detachment front is sharp for both branches; the trailing
        side carries the wrinkles and the fading wake of '+' waves); ``"lead"``: the
        leading edge; ``"centres"``: the centre slopes (median: robust to one of them
        being pulled by a wake, a chevron arm or a particle).

    Returns
    -------
    Speed
        The error is the median statistical error of the centre fits (⊕ the
        half-peak/centroid difference), ⊕ the spread of every slope (variance /
        number), ⊕ a 0.1 % floor for calibration and quantisation.

    Examples
    --------
    >>> f = LineFit(v=100.0, x0=0.0, t_ref=0.0, se_v=1.0, n=10, resid_scale=0.2, rho1=0.0)
    >>> s = fitted_speed({"centre": f, "P1": f})
    >>> s.v_px_s, round(s.se_v_px_s, 4)
    (100.0, 1.005)
    """
    f_c = fits["centre"]
    centres = [f_c.v] + [f.v for k, f in fits.items() if k.startswith("P")]
    sgn = np.sign(np.median(centres))
    lead = fits.get("edge_hi" if sgn > 0 else "edge_lo")
    if speed_from == "lead" and lead is not None and lead.n >= 3:
        v = float(lead.v)
    elif speed_from == "lead+centres" and lead is not None and lead.n >= 3:
        v = float(np.median(centres + [lead.v, lead.v]))
    else:
        v = float(np.median(centres))
    se_stat = float(np.median([f_c.se_v] + [f.se_v for k, f in fits.items() if k.startswith("P")]))
    allv = np.array([f.v for f in fits.values()])
    if "halfpeak" in fits:
        # few frames of a blurred zone: the two centre definitions differ by more than
        # their statistics say; take their whole difference as an error term
        se_stat = float(np.hypot(se_stat, fits["halfpeak"].v - f_c.v))
    spread2 = float(np.var(allv, ddof=1)) / allv.size if allv.size > 1 else 0.0
    floor = 1e-3 * abs(v)
    return Speed(v, float(np.sqrt(se_stat ** 2 + spread2 + floor ** 2)))


def fast_wave_speed(tr: WaveTrack, diagrams, times_s: np.ndarray, *, windowed: bool = True) -> Speed:
    """The speed of a fast (motion-blurred) wave of the frame-difference pass.

    Few frames of a shallow smear make both the edge/centre fits and the frame-shift
    estimate (:func:`pair_xcorr_speed`) uncertain by more than their own statistics
    say: their disagreement enters the error. With ``windowed``, the speed is
    replaced by the smear's centroid in a window of the blur length that follows
    the fitted law (:func:`windowed_centroid_fit`, median over the diagrams): every
    frame in view counts, and the wake and the previous smear, outside the window,
    do not pull it; the scatter of the three estimates, which share the frames,
    enters the error as a whole.

    Parameters
    ----------
    tr : WaveTrack
        Fitted (its ``fits["centre"]``, ``v_px_s`` and ``se_v_px_s``).
    diagrams : sequence of 2-D arrays or row sources
        The frame-difference diagrams (channel, then lines), indexable by frame.
    times_s : ndarray
        Exact frame times.
    windowed : bool
        Replace the speed by the windowed centroid speed (``WaveSettings.fast_windowed``).

    Returns
    -------
    Speed
    """
    v_x, se_x = _shift_speed(tr, diagrams, times_s)
    v_fit, se_fit = tr.v_px_s, tr.se_v_px_s
    se = float(np.hypot(se_fit, v_x - v_fit)) if np.isfinite(v_x) else se_fit
    unchanged = Speed(v_fit, se, v_x, se_x, tr.v_windowed_px_s)
    if not windowed:
        return unchanged
    vs, ses = [], []
    for P in diagrams:
        fl = windowed_centroid_fit(P, times_s, tr.fits["centre"], v_fit)
        if fl is not None and np.sign(fl.v) == np.sign(v_fit):
            vs.append(fl.v)
            ses.append(fl.se_v)
    if len(vs) < 2:
        return unchanged
    v_w = float(np.median(vs))
    se_w = float(np.hypot(np.median(ses), np.std(vs, ddof=1) / np.sqrt(len(vs))))
    est = [v_w, v_fit] + ([v_x] if np.isfinite(v_x) else [])
    return Speed(v_w, float(np.sqrt(se_w ** 2 + np.var(est, ddof=1) + (1e-3 * v_w) ** 2)), v_x, se_x, v_w)


def combined_speed(tr: WaveTrack, diagrams, times_s: np.ndarray) -> Speed:
    """The speed of a moderately fast plain-diagram wave (blur of several px per frame,
    dashed bands): the edge/centre fits and the frame-to-frame shift are two estimates;
    combined by inverse variance, the error scaled up (Birge ratio) when they disagree
    beyond their errors, at least 0.1 %. The fitted speed stays when the shift gives
    none or the opposite sign.

    Parameters
    ----------
    tr : WaveTrack
        Fitted (its ``fits["centre"]``, ``v_px_s`` and ``se_v_px_s``).
    diagrams : sequence of 2-D arrays or row sources
        The frame-difference diagrams (channel, then lines).
    times_s : ndarray
        Exact frame times.

    Returns
    -------
    Speed
    """
    v2, s2 = _shift_speed(tr, diagrams, times_s)
    v1, s1 = tr.v_px_s, tr.se_v_px_s
    if not (np.isfinite(v2) and s2 > 0 and s1 > 0) or np.sign(v2) != np.sign(v1):
        return Speed(v1, s1, v2, s2, tr.v_windowed_px_s)
    w1, w2 = 1.0 / s1 ** 2, 1.0 / s2 ** 2
    v = (w1 * v1 + w2 * v2) / (w1 + w2)
    se = 1.0 / np.sqrt(w1 + w2)
    chi2 = (v1 - v2) ** 2 / (s1 ** 2 + s2 ** 2)
    return Speed(float(v), float(max(se * max(1.0, np.sqrt(chi2)), 1e-3 * abs(v))), v2, s2, tr.v_windowed_px_s)


def _shift_speed(tr: WaveTrack, diagrams, times_s: np.ndarray) -> tuple[float, float]:
    """:func:`pair_xcorr_speed` over the frame pairs in which the fitted centre is in view."""
    f = tr.fits["centre"]
    w = diagrams[0].shape[1]
    xs = f.x(times_s)
    frames = [j for j in range(times_s.size - 1) if 0 <= xs[j] <= w - 1 or 0 <= xs[j + 1] <= w - 1]
    v, se, _ = pair_xcorr_speed(diagrams, times_s, frames, tr.v_px_s)
    return v, se


def pair_xcorr_speed(diagrams, times_s: np.ndarray, frames, v_guess_px_s: float, *,
                     rel: float = 0.25, min_corr: float = 0.5) -> tuple[float, float, int]:
    """Speed from the shift between consecutive frames' (difference) profiles.

    A wave moving at constant speed carries everything tied to it — the
    motion-blurred zone and the wake, whose darkness depends only on the time since
    the zone passed — as a pattern ``F(x - v t)``; the shift between frames ``j`` and
    ``j + 1`` is then ``v (t[j+1] - t[j])`` whatever the blur (exposure) and the zone
    shape. Per consecutive pair, the normalised cross-correlation of the rows of
    every diagram is searched within ``rel`` of the guessed shift (sub-pixel by a
    parabola); the pair's speed is the median over the diagrams whose peak
    correlation exceeds ``min_corr``.

    Parameters
    ----------
    diagrams : sequence of 2-D arrays or row sources
        Indexable by frame (``P[j]``: one row).
    times_s : ndarray
        Exact frame times.
    frames : iterable of int
        The first frame of each pair to measure.
    v_guess_px_s : float
        The speed the shifts are searched around.
    rel, min_corr : float
        Search range (fraction of the guessed shift) and smallest peak correlation.

    Returns
    -------
    speed, stderr : float
        The pairs' mean and its standard error from their scatter; NaN with fewer
        than 3 pairs.
    n_pairs : int

    Examples
    --------
    >>> x = np.arange(400.0)
    >>> rows = np.array([np.exp(-0.5 * ((x - 100 - 30 * j) / 8) ** 2) for j in range(6)])
    >>> v, se, n = pair_xcorr_speed([rows], np.arange(6) * 1e-3, range(5), 28e3)
    >>> round(v), n
    (30000, 5)
    """
    times_s = np.asarray(times_s, float)
    per_pair = []
    for j in frames:
        if j < 0 or j + 1 >= times_s.size:
            continue
        dtj = times_s[j + 1] - times_s[j]
        s0 = v_guess_px_s * dtj
        lo, hi = sorted((int(np.floor(s0 * (1 - rel))), int(np.ceil(s0 * (1 + rel)))))
        vals = []
        for P in diagrams:
            a, b = np.asarray(P[j], float), np.asarray(P[j + 1], float)
            n = a.size
            ss = np.arange(lo, hi + 1)
            cc = np.full(ss.size, -np.inf)
            for k, sh in enumerate(ss):
                x, y = (a[:n - sh], b[sh:]) if sh >= 0 else (a[-sh:], b[:n + sh])
                if x.size < 20:
                    continue
                x = x - x.mean()
                y = y - y.mean()
                den = np.sqrt(np.sum(x * x) * np.sum(y * y))
                if den > 0:
                    cc[k] = np.sum(x * y) / den
            k = int(np.argmax(cc))
            if k == 0 or k == ss.size - 1 or not cc[k] > min_corr:
                continue      # no interior peak: no shift measured in this diagram
            y0, y1, y2 = cc[k - 1], cc[k], cc[k + 1]
            den = y0 - 2 * y1 + y2
            off = 0.5 * (y0 - y2) / den if den < 0 else 0.0
            vals.append((ss[k] + off) / dtj)
        if vals:
            per_pair.append(float(np.median(vals)))
    if len(per_pair) < 3:
        return float("nan"), float("nan"), len(per_pair)
    vs = np.array(per_pair)
    return float(vs.mean()), float(vs.std(ddof=1) / np.sqrt(vs.size)), int(vs.size)


def windowed_centroid_fit(P: np.ndarray, times_s: np.ndarray, law: LineFit, v_px_s: float, *,
                          n_iter: int = 4, pad_px: float = 10.0) -> LineFit | None:
    """Speed of a motion-blurred zone from the centroid of each frame's (difference)
    profile in a window of the blur length that follows the law.

    The window (``|v| dt`` + 2 ``pad_px`` long) is re-centred on the centroid (a few
    mean-shift steps) and the law refitted, ``n_iter`` times. Frames whose window
    leaves the view are not used.

    Parameters
    ----------
    P : 2-D array or row source (n_frames, width)
        The frame-difference diagram (``P[j, a:b]``).
    times_s : ndarray
        Exact frame times.
    law : LineFit
        The fitted centre the windows start from.
    v_px_s : float
        The speed they start from.
    n_iter : int
        Refits.
    pad_px : float
        Window margin either side of the blur length.

    Returns
    -------
    LineFit or None
        The last fit of the window centroids (None if fewer than 3 frames qualify).
    """
    times_s = np.asarray(times_s, float)
    n = P.shape[1]
    dt = float(np.median(np.diff(times_s)))
    vv, x0, t_ref = float(v_px_s), float(law.x(law.t_ref)), law.t_ref
    fl = None
    for _ in range(n_iter):
        half = 0.5 * abs(vv) * dt + pad_px
        ts, xs = [], []
        for j in range(1, times_s.size):
            c = x0 + vv * (times_s[j] - t_ref)
            if c - half < 0 or c + half > n - 1:
                continue
            for _ in range(5):
                a, b = int(np.floor(c - half)), int(np.ceil(c + half)) + 1
                seg = np.clip(np.asarray(P[j, a:b], float), 0, None)
                if seg.sum() <= 0:
                    break
                c = float(np.sum(seg * np.arange(a, b)) / seg.sum())
                c = min(max(c, half), n - 1 - half)
            ts.append(times_s[j])
            xs.append(c)
        f_new = fit_line(np.array(ts), np.array(xs)) if len(ts) >= 3 else None
        if f_new is None:
            break
        fl = f_new
        vv, x0 = fl.v, float(fl.x(t_ref))
    return fl
