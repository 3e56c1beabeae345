"""The detached zone's width: its extent along x on the strip's centre line at mid-crossing.

The theory predicts that a wave's zone spans exactly its unit slip Δx along x
(|η| < α ⇔ |x − ct| < Δx/2), so the width is a test of the theory, reported with
its standard error.

In each of the frames nearest the wave's crossing of the view centre (the zone
whole in view), the darkness along the centre line — the normalised contact's
image in clean frames before (ahead of the zone) or after the wave (behind it),
minus this frame's, so that the marks of the contact leave it — is fitted by a
zone of width ``W`` and depth ``A`` on a sloping base, seen through the motion
blur of the exposure (a box of length ``b = |v| · exposure``) and a Gaussian
optical blur ``σ``:

    d(x) = base + A · (σ/b) [ψ(x₊₊) − ψ(x₊₋) − ψ(x₋₊) + ψ(x₋₋)],
    x±± = (x − x_c ± W/2 ± b/2)/σ,  ψ(z) = z Φ(z) + φ(z)

(the box ⊛ box ⊛ Gaussian in closed form). ``W`` and ``b`` enter symmetrically:
with a known exposure ``b`` is fixed (the smear is deconvolved: a zone seen in a
frame exposed for T is W + |v|·T wide); without it the better of two fits is
kept, ``b = 0`` (a short exposure) and ``b = |v| · frame interval`` (the whole
interval). The width is the median over the frames, its standard error from
their spread with a floor. A robust (soft-L1) fit keeps the wake and the texture
from pulling it. A zone smeared over more than :data:`MAX_BLUR_OVER_WIDTH` times
its width has no width (its plateau is ``A·W/b`` and its ramps ``W`` long under a
free ``σ``: width, depth and optical blur trade off), nor, with the exposure
unknown, one for which a smear above its width fits as well. Accuracy on three
renderers: docs/zone_width.md (``scripts/zone_width_check.py``).
"""
from __future__ import annotations

import numpy as np
from scipy.special import ndtr

from ._stats import mad

__all__ = ["zone_model", "fit_zone_profile", "zone_width"]

_SQ2PI = np.sqrt(2 * np.pi)
#: exposure unknown: the two blur hypotheses are told apart only when the worse one's
#: mean robust cost exceeds the better one's by this factor
AMBIGUOUS_COST_RATIO = 1.2
#: a zone smeared over more than this many times its width is not measured (NaN): box ⊛ box
#: is symmetric in W and b, a trapezoid whose ramps are min(W, b) long and whose top is
#: |W − b|; beyond b = W the width is read from the ramps alone, where the optical blur
#: competes with it; with the exposure known, up to 1.5 widths stay within 10 %
#: (docs/zone_width.md)
MAX_BLUR_OVER_WIDTH = 1.5
#: clean frames averaged for the contact's image before and after the wave
N_REFERENCE_FRAMES = 4
#: normalised contact level below which a pixel of the centre line shows no zone (a mark
#: of the contact as dark as a detached zone hides it)
MIN_REFERENCE_LEVEL = 0.5
#: standard error floor of a width (px): scripts/zone_width_check.py finds biases up to
#: this size on clean, well-resolved zones of the three renderers
WIDTH_FLOOR_PX = 0.2


def _psi(z):
    return z * ndtr(z) + np.exp(-0.5 * z * z) / _SQ2PI


def zone_model(x, xc: float, width: float, blur: float, sigma: float) -> np.ndarray:
    """Darkness of a unit-depth zone of ``width`` (px) at ``xc``, box-blurred over ``blur``
    and Gaussian-blurred by ``sigma``.

    Examples
    --------
    >>> x = np.arange(-30, 31, 0.5)
    >>> round(float(np.sum(zone_model(x, 0.0, 12.0, 20.0, 1.0)) * 0.5), 3)   # area = width
    12.0
    >>> round(float(zone_model(np.array([6.0]), 0.0, 12.0, 0.0, 1.0)[0]), 3)  # half depth at the edge
    0.5
    """
    x = np.asarray(x, float)
    s = max(float(sigma), 1e-3)
    b = float(blur)
    if b < 1e-3 * s:
        return ndtr((x - xc + width / 2) / s) - ndtr((x - xc - width / 2) / s)
    u = x - xc
    return (s / b) * (_psi((u + width / 2 + b / 2) / s) - _psi((u + width / 2 - b / 2) / s)
                      - _psi((u - width / 2 + b / 2) / s) + _psi((u - width / 2 - b / 2) / s))


def _model_jac(x, xc, width, blur, sigma):
    """:func:`zone_model` and its derivatives in (xc, width, sigma), broadcasting over rows
    (dψ/dz = Φ and ψ − zΦ = φ). A blur below 0.02 px is taken as 0.02 px (no difference)."""
    s = np.maximum(sigma, 1e-3)
    b = np.maximum(blur, 0.02)
    u = x - xc
    zs = [(u + width / 2 + b / 2) / s, (u + width / 2 - b / 2) / s,
          (u - width / 2 + b / 2) / s, (u - width / 2 - b / 2) / s]
    sg = (1.0, -1.0, -1.0, 1.0)
    cdf = [ndtr(z) for z in zs]
    pdf = [np.exp(-0.5 * z * z) / _SQ2PI for z in zs]
    m = (s / b) * sum(g * (z * c + p) for g, z, c, p in zip(sg, zs, cdf, pdf))
    d_xc = -sum(g * c for g, c in zip(sg, cdf)) / b
    d_w = 0.5 * (cdf[0] - cdf[1] + cdf[2] - cdf[3]) / b
    d_s = sum(g * p for g, p in zip(sg, pdf)) / b
    return m, d_xc, d_w, d_s


def fit_zone_profile(x: np.ndarray, d: np.ndarray, xc0: float, width0: float, *, blur: float | None,
                     blur_max: float = 0.0) -> dict | None:
    """Fit :func:`zone_model` (plus depth and base) to one darkness profile ``d(x)``.

    ``blur`` (px) fixed when the exposure is known. Otherwise two hypotheses are
    fitted, no motion blur and the blur of an exposure lasting the whole frame
    interval (``blur_max``), and the better fit is kept: the model being symmetric
    in width and blur, a free blur could not tell the zone from its smear.
    The depth is at most 1 (a fully detached pixel is as dark as the background).
    Returns dict(width, xc, depth, base, sigma, blur, area, cost) or None when the
    fit fails or finds no zone; ``area`` is the darkness integrated over the base
    across the smeared zone (px: about the width times the depth).

    Examples
    --------
    >>> x = np.arange(0, 80.0)
    >>> d = 0.02 + 0.6 * zone_model(x, 41.3, 14.0, 17.0, 1.2)
    >>> r = fit_zone_profile(x, d, 40.0, 20.0, blur=17.0)
    >>> round(r["width"], 2), round(r["xc"], 2)
    (14.0, 41.3)
    >>> r = fit_zone_profile(x, d, 40.0, 20.0, blur=None, blur_max=17.0)   # exposure unknown
    >>> round(r["width"], 2), r["blur"]
    (14.0, 17.0)
    >>> d = 0.02 + 0.6 * zone_model(x, 41.3, 14.0, 0.0, 1.2)               # instantaneous frame
    >>> r = fit_zone_profile(x, d, 40.0, 20.0, blur=None, blur_max=17.0)
    >>> round(r["width"], 2), r["blur"]
    (14.0, 0.0)
    """
    hyps = [float(blur)] if blur is not None else sorted({0.0, float(max(blur_max, 0.0))})
    x = np.asarray(x, float)
    d = np.asarray(d, float)
    fits = [r for r in fit_profiles(np.tile(x, (len(hyps), 1)), np.tile(d, (len(hyps), 1)),
                                    np.full(len(hyps), float(xc0)), float(width0), np.array(hyps))
            if r is not None]
    return min(fits, key=lambda r: r["cost"]) if fits else None


def fit_profiles(X: np.ndarray, D: np.ndarray, xc0: np.ndarray, width0: float, blur: np.ndarray) -> list:
    """:func:`fit_zone_profile` of several profiles at once, each row with its own fixed
    blur (NaN in ``D`` ignored): a list of dicts (or None per row)."""
    X = np.asarray(X, float)
    D = np.asarray(D, float)
    n = X.shape[0]
    valid = np.isfinite(D)
    Dz = np.where(valid, D, 0.0)
    B = np.asarray(blur, float)[:, None]
    span = np.array([np.ptp(X[i][valid[i]]) if valid[i].sum() >= 8 else 0.0 for i in range(n)])
    w0 = np.clip(width0, 2.0, np.maximum(0.8 * span, 2.0))
    base0 = np.array([np.percentile(D[i][valid[i]], 20) if valid[i].any() else 0.0 for i in range(n)])
    a0 = np.array([np.percentile(D[i][valid[i]], 95) if valid[i].any() else 0.0 for i in range(n)]) - base0
    xmin = np.where(valid, X, np.inf).min(axis=1)
    xmax = np.where(valid, X, -np.inf).max(axis=1)
    lo = np.column_stack([xmin, np.full(n, 0.5), np.zeros(n), np.full(n, -1.0), np.full(n, 0.3), np.full(n, -0.05)])
    # optical blur: a few px at most (a wider edge is the motion blur's, or a ramp of the zone)
    hi = np.column_stack([xmax, np.maximum(span, 1.0), np.full(n, 1.05), np.ones(n),
                          np.full(n, max(2.5, 0.1 * float(np.max(w0)))), np.full(n, 0.05)])
    p0 = np.column_stack([xc0, w0, np.clip(a0, 1e-3, 1.0), base0, np.ones(n), np.zeros(n)])
    p0 = np.clip(p0, lo + 1e-6, np.maximum(hi - 1e-6, lo + 2e-6))
    # a robust scale from each profile's own pixel noise (differences of neighbours)
    noise = np.array([mad(np.diff(D[i][valid[i]]), centre=0) / np.sqrt(2) + 1e-4
                      if valid[i].sum() >= 2 else 1.0 for i in range(n)])

    xm = np.where(valid, X, 0.0).sum(axis=1, keepdims=True) / np.maximum(valid.sum(axis=1, keepdims=True), 1)

    def model(p):
        # a sloping base: the contact's brightness drifts across the window (vignetting,
        # flicker, the normalisation's residue), and a flat one would bend the zone's edges
        m, d_xc, d_w, d_s = _model_jac(X, p[:, 0:1], p[:, 1:2], B, p[:, 4:5])
        r = np.where(valid, p[:, 3:4] + p[:, 5:6] * (X - xm) + p[:, 2:3] * m - Dz, 0.0)
        J = np.stack([p[:, 2:3] * d_xc, p[:, 2:3] * d_w, m, np.ones_like(m), p[:, 2:3] * d_s,
                      X - xm], axis=-1) * valid[..., None]
        return r, J

    p, cost = _robust_lm_batch(model, p0, lo, hi, 2 * noise)
    out = []
    for i in range(n):
        xc, w, a, base, sig, slope = (float(v) for v in p[i])
        if valid[i].sum() < 8 or not np.isfinite(cost[i]) or not a > 3 * noise[i]:
            out.append(None)
            continue
        b = float(B[i, 0])
        # the darkness over the base across the smeared zone: the width times the depth
        # whatever the blur (less the optical blur's tails)
        sel = valid[i] & (np.abs(X[i] - xc) <= 0.5 * (w + b))
        area = float(np.sum(D[i][sel] - base - slope * (X[i][sel] - xm[i, 0]))) if sel.any() else float("nan")
        out.append({"width": w, "xc": xc, "depth": a, "base": base, "sigma": sig, "blur": b,
                    "area": area, "cost": float(cost[i])})
    return out


def _robust_lm_batch(model, p0, lo, hi, f_scale, n_iter: int = 40):
    """Levenberg–Marquardt on the soft-L1 loss (iteratively reweighted) for each row of
    ``p0`` at once, each step clipped to ``[lo, hi]``; returns (p, cost per row)."""
    f = np.asarray(f_scale, float)[:, None]

    def cost_of(r):
        return np.sum(2 * f ** 2 * (np.sqrt(1 + (r / f) ** 2) - 1), axis=1)

    p = p0.copy()
    r, J = model(p)
    cost = cost_of(r)
    lam = np.full(p.shape[0], 1e-3)
    eye = np.eye(p.shape[1])
    for _ in range(n_iter):
        wt = 1.0 / np.sqrt(1 + (r / f) ** 2)
        JW = J * wt[..., None]
        H = np.einsum("nmi,nmj->nij", JW, J)
        g = np.einsum("nmi,nm->ni", JW, r)
        A = H + lam[:, None, None] * (H * eye + 1e-12 * eye)
        try:
            step = np.linalg.solve(A, -g[..., None])[..., 0]
        except np.linalg.LinAlgError:
            break
        q = np.clip(p + step, lo, hi)
        rq, Jq = model(q)
        cq = cost_of(rq)
        better = np.isfinite(cq) & (cq < cost)
        p[better], r[better], J[better], cost[better] = q[better], rq[better], Jq[better], cq[better]
        lam = np.where(better, np.maximum(lam / 3, 1e-9), lam * 4)
        if np.all(lam > 1e8):
            break
    return p, cost


def zone_width(cache, mm, geom, times: np.ndarray, *, exposure_s: float | None, covered: np.ndarray | None = None,
               n_frames: int = 9):
    """Width of a wave's detached zone on the strip's centre line at its mid-crossing (px along x).

    Parameters
    ----------
    cache : pipeline.slip.FrameCache
    mm : pipeline.masks.MaskModel
    geom : pipeline.slip.WaveGeometry
        The wave's centre law and (channel-wide) half width.
    times : ndarray
        Frame times (s).
    exposure_s : float or None
        The exposure (motion blur = |v| · exposure); None when unknown.
    covered : ndarray of bool, optional
        (frames, columns) covered by some wave's zone, guard or wake
        (:func:`pipeline.slip.coverage`): the frames that are clean over a window
        give its contact image before and after the wave. Without it, this wave's
        own law decides.
    n_frames : int
        Frames nearest the mid-crossing that are fitted.

    Returns
    -------
    width_px, stderr_px : float
        Median width over the frames and its standard error (their spread, with
        the floor :data:`WIDTH_FLOOR_PX`); NaN when the zone is never whole in
        view, or smeared by the exposure over more than :data:`MAX_BLUR_OVER_WIDTH`
        times its width.

    Examples
    --------
    >>> from pipeline.measure import ArrayRecording, measure_recording
    >>> from pipeline.synth import SynthConfig, WaveSpec, render
    >>> cfg = SynthConfig(width=192, height=64, n_frames=60, seed=3,
    ...                   waves=[WaveSpec("-", -0.04, 30e-6, t_start_s=6e-4, zone_width_m=50e-6)])
    >>> frames, truth = render(cfg)
    >>> rec = ArrayRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s)
    >>> rec.metadata.exposure_s = cfg.exposure          # as a camera file states it
    >>> row = measure_recording(rec, progress=False, workers=1).waves.iloc[0]
    >>> bool(abs(row["zone_width_um"] - 50.0) < 2 * row["zone_width_stderr_um"] < 3.0)
    True
    """
    nan2 = (float("nan"), float("nan"))
    dt = float(np.median(np.diff(times))) if times.size > 1 else 1.0
    v = abs(geom.v)
    blur = None if exposure_s is None or not np.isfinite(exposure_s) else v * float(exposure_s)
    b_max = v * dt if blur is None else blur
    hyps = [blur] if blur is not None else sorted({0.0, float(b_max)})
    e_half = 0.5 * (exposure_s if blur is not None else 0.0)
    if covered is None:
        covered = _own_coverage(geom, times, mm.channel.width, 0.5 * b_max)
    # the channel-wide width (the first guess) can be far from the centre line's (a lens-
    # shaped zone): when the fitted zone fills its window, fit again in a wider one
    w0 = 2 * geom.half_width
    fits = None
    for _ in range(3):
        out = _fit_frames(cache, mm, geom, times, covered, w0, hyps, b_max, e_half, n_frames)
        if out is None:
            break                  # a wider window is never whole in view: keep what we have
        fits, reach = out
        ws = [r["width"] for hb in hyps for r in fits[hb]]
        # a window inside the zone: the fit puts a narrow box on a raised base
        raised = np.median([r["base"] > 0.3 * r["depth"] for hb in hyps for r in fits[hb]]) > 0.5 if ws else False
        if not ws or (0.5 * (max(np.median(ws), 1.0) + b_max) + 6 <= 0.75 * reach and not raised):
            break
        w0 = max(2 * w0, 1.5 * float(np.median(ws)))
    if fits is None:
        return nan2
    return _width_of_fits(fits, hyps)


def _width_of_fits(fits: dict, hyps: list) -> tuple[float, float]:
    """The width and its error from the frames' fits per blur hypothesis."""
    # exposure unknown: the hypothesis (no blur / whole-interval blur) that fits the
    # wave's frames best together (one frame's texture can favour either)
    good = [hb for hb in hyps if fits[hb]]
    if not good:
        return float("nan"), float("nan")
    cost = {hb: sum(r["cost"] for r in fits[hb]) / len(fits[hb]) for hb in good}
    best = max(good, key=lambda hb: (len(fits[hb]), -cost[hb]))
    med, se = _median_se(np.array([r["width"] for r in fits[best]]))
    other = [hb for hb in good if hb != best]
    ambiguous = bool(other) and cost[other[0]] < AMBIGUOUS_COST_RATIO * cost[best]
    if ambiguous:
        # both fit about as well (a zone much narrower than its smear looks like a wide
        # soft zone): the difference of their widths is part of the error
        m2, _ = _median_se(np.array([r["width"] for r in fits[other[0]]]))
        se = float(np.hypot(se, 0.5 * (m2 - med)))
    if _too_smeared(fits[best], best, MAX_BLUR_OVER_WIDTH) or \
            (ambiguous and _too_smeared(fits[other[0]], other[0], 1.0)):
        # smeared over much more than its own width, the zone's edges are the smear's:
        # depth, optical blur and width trade off. Exposure unknown, an alternative that
        # fits as well with a smear above its width: which side of the trapezoid is the
        # zone and which the smear the data cannot tell (W and b swap). Not measured
        # (absent rather than wrong)
        return float("nan"), float("nan")
    # the frames' spread misses what every frame shares (the band's average over a
    # curved zone, the real edges against the model's): a floor measured on the renderers
    return med, float(np.hypot(se, WIDTH_FLOOR_PX))


def _too_smeared(fits: list, blur: float, limit: float) -> bool:
    """Whether the blur exceeds ``limit`` times the frames' median width."""
    return blur > limit * float(np.median([r["width"] for r in fits]))


def _own_coverage(geom, times: np.ndarray, width: int, half_blur: float) -> np.ndarray:
    """(frames, columns) covered by this wave's zone (its law, smear and a guard)."""
    xc = geom.x(times)[:, None]
    half = geom.half_width + half_blur + 4.0
    return np.abs(np.arange(width)[None, :] - xc) <= half


def _fit_frames(cache, mm, geom, times, covered, w0: float, hyps: list, b_max: float, e_half: float,
                n_frames: int):
    """The frames' fits (per blur hypothesis) in windows sized for a zone ~w0 wide, and
    the windows' reach; None when no window is whole in view."""
    ch = mm.channel
    w = ch.width
    reach = 0.5 * (w0 + b_max) + max(8.0, 0.6 * w0) + 3
    f0, f1 = max(geom.frame_first, 0), min(geom.frame_last, times.size - 1)
    frames = np.arange(f0, f1 + 1)
    if frames.size == 0:
        return None
    xc = geom.x(times[frames] + e_half)
    whole = (xc - reach >= 0) & (xc + reach <= w - 1)
    if not whole.any():
        return None
    frames, xc = frames[whole], xc[whole]
    t_mid = float(geom.t_at(0.5 * (w - 1))) if geom.v != 0 else float(np.mean(times[frames]))
    order = np.argsort(np.abs(times[frames] - t_mid))[:n_frames]
    # the centre line and a band of +-6 % of the channel width around it
    half_band = max(1.0, 0.06 * ch.width_px)
    rows_x, rows_d, rows_xc = [], [], []
    for k in order:
        f, x_c = int(frames[k]), float(xc[k])
        prof = _centre_line_profile(cache, mm, f, x_c, reach, half_band, covered=covered, ahead=np.sign(geom.v))
        if prof is None:
            continue
        rows_x.append(prof[0].astype(float))
        rows_d.append(prof[1])
        rows_xc.append(x_c)
    if not rows_x:
        return None
    m = max(len(r) for r in rows_x)
    X = np.array([np.pad(r, (0, m - len(r)), mode="edge") for r in rows_x])
    D = np.array([np.pad(r, (0, m - len(r)), constant_values=np.nan) for r in rows_d])
    k = len(rows_x)
    res = fit_profiles(np.tile(X, (len(hyps), 1)), np.tile(D, (len(hyps), 1)), np.tile(rows_xc, len(hyps)),
                       w0, np.repeat(hyps, k))
    fits = {hb: [res[j * k + i] for i in range(k)
                 if res[j * k + i] is not None and abs(res[j * k + i]["xc"] - rows_xc[i]) < 0.5 * w0 + 4]
            for j, hb in enumerate(hyps)}
    return fits, reach


def _centre_line_profile(cache, mm, f: int, x_c: float, reach: float, half_band: float, *,
                         covered: np.ndarray, ahead: float):
    """Darkness of frame ``f`` along the strip's centre line (a band of ±``half_band``
    rows around it) over the columns within ``reach`` of ``x_c``: (columns, darkness),
    or None when the band leaves the cached rows.

    The darkness is ``ref − n``: ``n`` this frame's normalised image, ``ref`` the
    contact's, ahead of the zone (``ahead`` = the sign of its motion along x) as it
    was in the last frames before, behind it as it is in the first frames after,
    where no zone covers the window (``covered``); 1 (the contact level) on a side
    without such frames. The contact's own marks — dark particles the material
    carries, its texture, dust — then leave the profile, though in one frame they
    look like the zone; where the contact is darker than
    :data:`MIN_REFERENCE_LEVEL`, the darkness is NaN."""
    ch = mm.channel
    w = ch.width
    c0, c1 = int(max(0, np.floor(x_c - reach))), int(min(w, np.ceil(x_c + reach) + 1))
    cols = np.arange(c0, c1)
    rows = ch.line_rows(0.5, cols.astype(float))
    r_lo = int(np.floor(rows.min() - half_band)) - cache.r0
    r_hi = int(np.ceil(rows.max() + half_band)) + 1 - cache.r0
    if r_lo < 0 or r_hi > cache.r1 - cache.r0:
        return None
    rr = np.arange(r_lo, r_hi)[:, None] + cache.r0
    band = np.abs(rr - rows[None, :]) <= half_band
    valid = mm.valid_mask[cache.r0 + r_lo:cache.r0 + r_hi, c0:c1] & band
    cnt = valid.sum(axis=0)

    def level(img):
        # whole rows: the normalisation's background and span are per pixel of the view
        n = mm.normalize(img, cache.r0 + r_lo, smoothed=False, gain=1.0)[:, c0:c1]
        return np.where(cnt > 0, np.sum(np.where(valid, n, 0.0), axis=0) / np.maximum(cnt, 1), np.nan)

    clean = np.flatnonzero(~covered[:, c0:c1].any(axis=1))
    before, after = clean[clean < f][-N_REFERENCE_FRAMES:], clean[clean > f][:N_REFERENCE_FRAMES]
    ref_b = level(cache.mean(before, (r_lo, r_hi))) if before.size else 1.0
    ref_a = level(cache.mean(after, (r_lo, r_hi))) if after.size else 1.0
    ref = np.where(ahead * (cols - x_c) > 0, ref_b, ref_a)
    # the frame is the contact's image darkened by the zone where it is detached; where
    # the contact itself is dark (a mark), the zone is not seen. (The ratio 1 − n/ref,
    # exact for a texture that multiplies, amplifies the reference's noise where the
    # contact is dim: docs/zone_width.md.)
    with np.errstate(invalid="ignore"):
        d = ref - level(cache.crop([f], (r_lo, r_hi))[0])
    return cols, np.where(ref >= MIN_REFERENCE_LEVEL, d, np.nan)


def _median_se(ws: np.ndarray) -> tuple[float, float]:
    """Median of the frames' widths and its standard error (1.2533 σ/√n for a median)."""
    med = float(np.median(ws))
    if ws.size >= 3:
        return med, 1.2533 * float(np.std(ws, ddof=1)) / np.sqrt(ws.size)
    return med, (float(np.ptp(ws)) if ws.size == 2 else 0.1 * med)
