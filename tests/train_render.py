"""A third renderer, for long trains of detachment waves — shares no code with
``pipeline.synth`` nor with ``tests/foreign_render.py``.

Written from the kinematics alone. The material of the contact strip carries a
texture (white noise low-passed in Fourier space) and dark marker/dirt
particles. Its displacement along V0 at image column ``x`` and time ``t`` is a
sum over waves: each wave, born at ``x_birth`` and running at speed ``c`` (along
+x for the '+' branch, -x for '-'), slips the material it has swept by ``Δx``,
along V0 on both branches, with a linear ramp across its detached zone of width
``w`` along x. Between waves nothing moves (stick phases), so a marker the waves
bring into the view then stands still. The image samples the texture at the
material coordinate ``X = x − u(x, t)``; the detached zone is a dark lens of half
width ``w/2 · (1 − a q²)`` (``q`` the row offset from the strip's centre line in
half widths) with soft edges; inside it the contact texture fades out.

Frames are instantaneous (no motion blur). Waves repeat at ``n = V0/Δx`` (with
optional jitter of their times), may nucleate inside the view, and are cut by
the start and the end of the recording. ``direction=-1`` renders everything
along +x and mirrors the frames: V0 then points to −x.
"""
from __future__ import annotations

import numpy as np


def _texture(rng, h: int, n: int, corr_px: float) -> np.ndarray:
    """Gaussian-correlated noise (h, n), unit std, by filtering in Fourier space."""
    a = rng.normal(size=(h, n))
    ky = np.fft.fftfreq(h)[:, None]
    kx = np.fft.rfftfreq(n)[None, :]
    filt = np.exp(-2 * (np.pi * corr_px) ** 2 * (kx ** 2 + ky ** 2))
    t = np.fft.irfft2(np.fft.rfft2(a) * filt, s=(h, n))
    return t / t.std()


def _ramp(s: np.ndarray, w: float) -> np.ndarray:
    """Slip fraction at signed distance ``s`` ahead of the zone centre (1 behind, 0 ahead)."""
    return np.clip(0.5 - s / w, 0.0, 1.0)


def render_train(*, n_frames: int = 2000, width: int = 448, height: int = 96, branch: str = "+",
                 c_px_frame: float = 12.0, dx_px: float = 12.0, zone_px: float | None = None,
                 period_frames: float = 110.0, jitter: float = 0.0, first_frame: float = 10.0,
                 n_inside: int = 0, direction: int = +1, depth: float = 0.6, texture: float = 0.08,
                 n_markers: int = 30, marker_depth: float = 0.5, n_bars: int = 0, curvature: float = 0.3,
                 edge_px: float = 1.0, noise: float = 1.0, vignetting: float = 0.0,
                 steady_v_px_frame: float = 0.0, px_m: float = 2.8e-6, dt_s: float = 2e-4,
                 seed: int = 0):
    """Frames (n_frames, height, width) uint16 and the truth of a train of waves.

    Parameters
    ----------
    branch : {'+', '-'}
        '+' zones run along V0, '-' against it.
    c_px_frame, dx_px, zone_px : float
        Speed magnitude (px/frame), unit slip (px), zone width along x on the
        centre line (px; default ``dx_px``, the theory's value).
    period_frames : float
        Time between waves (frames): the train's frequency is ``1/period``, V0 =
        ``dx/period``. ``jitter``: relative random spread of each wave's time.
    first_frame : float
        Frame at which the first wave's zone centre is at its entry edge; negative
        values put a wave already inside the view at frame 0 (cut off by the start).
    n_inside : int
        How many waves (chosen at random) nucleate inside the view.
    n_markers, marker_depth, n_bars : int, float, int
        Round dark particles (half of them upstream of the view), their darkness, and
        dark lines across the whole strip upstream of the view (carried in by the waves).
    direction : {+1, -1}
        V0 along +x or −x (mirrored frames).
    steady_v_px_frame : float
        Uniform sliding of the whole strip (px/frame) on top of the waves.

    Returns
    -------
    frames : ndarray uint16
    truth : dict
        ``waves`` (list, in time order) with per wave: ``branch``, ``c_px_frame``,
        ``c_m_s`` (signed along V0), ``dx_px``, ``dx_m``, ``zone_px``, ``zone_m``,
        ``frame_first``/``frame_last`` (visible), ``complete`` (False when the first or
        the last frame shows part of the zone; ``cut_px``: how much of it, px), ``t_cross_centre_s``,
        ``x_birth_px`` (image column, None when born outside the view); and
        ``v0_m_s``, ``frequency_hz``, ``px_m``, ``dt_s``, ``direction``.
    """
    rng = np.random.default_rng(seed)
    w = float(dx_px if zone_px is None else zone_px)
    sgn = +1 if branch == "+" else -1
    t_all = np.arange(n_frames, dtype=float)
    # wave schedule: time (frames) at which each zone centre is at its entry edge
    starts = []
    t = first_frame
    while t < n_frames:
        starts.append(t + jitter * period_frames * rng.uniform(-0.5, 0.5))
        t += period_frames
    inside = set(rng.choice(len(starts), size=min(n_inside, len(starts)), replace=False).tolist()) \
        if n_inside else set()
    x_entry = -w if sgn > 0 else width - 1 + w
    waves = []
    for k, t0 in enumerate(starts):
        xb = None
        if k in inside:
            xb = float(rng.uniform(0.25, 0.75) * (width - 1))
        waves.append({"t0": t0, "x_birth": xb})
    total = len(waves) * dx_px + abs(steady_v_px_frame) * n_frames
    pad = int(total + 3 * w) + 16
    n_mat = width + 2 * pad
    tex = texture * _texture(rng, height, n_mat, 1.3)
    # markers: dark round particles in the material, many just upstream of the view
    mk = np.zeros((height, n_mat))
    yy, xx = np.mgrid[0:height, 0:n_mat]
    top, bot = 0.3 * height, 0.7 * height
    for _ in range(n_markers):
        xm = rng.uniform(pad - total - 5, pad + width) if rng.uniform() < 0.5 else rng.uniform(pad - total, pad)
        ym = rng.uniform(top + 4, bot - 4)
        r = rng.uniform(1.2, 2.5)
        sel = (np.abs(xx - xm) < 4 * r) & (np.abs(yy - ym) < 4 * r)
        mk[sel] = np.maximum(mk[sel], np.exp(-((xx[sel] - xm) ** 2 + (yy[sel] - ym) ** 2) / (2 * r * r)))
    # dirt lines across the whole strip (fibres, scratches of the material), upstream:
    # the waves carry them into the view, where they stand still between waves
    for _ in range(n_bars):
        xm = rng.uniform(pad - total, pad)
        r = rng.uniform(1.5, 3.0)
        mk = np.maximum(mk, np.exp(-((xx - xm) ** 2) / (2 * r * r)))
    material = (1 + tex) * (1 - marker_depth * mk)
    y = np.arange(height, dtype=float)[:, None]
    x = np.arange(width, dtype=float)
    half = 0.5 * (bot - top)
    q = (y - 0.5 * (top + bot)) / half
    strip = 1.0 / (1 + np.exp(-(y - top) / 1.2)) - 1.0 / (1 + np.exp(-(y - bot) / 1.2))
    half_w = 0.5 * w * np.clip(1 - curvature * q ** 2, 0.2, 1)        # (height, 1)
    vig = 1 - vignetting * ((x - 0.5 * (width - 1)) / (0.5 * width)) ** 2
    dark, light = 250.0, 2600.0
    frames = np.empty((n_frames, height, width), np.uint16)
    for j in range(n_frames):
        u = np.full(width, steady_v_px_frame * j)
        zone = np.zeros((height, width))
        for wv in waves:
            xc = _centre(wv, j, sgn, c_px_frame, x_entry)
            if xc is None:
                continue
            s = sgn * (x - xc)                      # distance ahead of the centre
            frac = _ramp(s, w)
            if wv["x_birth"] is not None:
                frac = frac - _ramp(sgn * (x - wv["x_birth"]), w)
            u += dx_px * np.clip(frac, 0.0, 1.0)
            if -2 * w - 8 < xc < width + 2 * w + 8:
                zone = np.maximum(zone, _zone(x, xc, half_w, edge_px, wv["x_birth"], sgn))
        X = x - u + pad
        i0 = np.clip(np.floor(X).astype(int), 0, n_mat - 2)
        f = X - i0
        m = material[:, i0] * (1 - f) + material[:, i0 + 1] * f
        img = dark + (light - dark) * vig * strip * ((1 - zone) * m + zone * (1 - depth))
        img += noise * rng.normal(size=img.shape) * np.sqrt(img + 30.0)
        frames[j] = np.clip(np.round(img), 0, 4095)
    truth = _truth(waves, n_frames, width, sgn, c_px_frame, dx_px, w, period_frames, x_entry, px_m, dt_s,
                   direction)
    if direction < 0:
        frames = frames[:, :, ::-1].copy()
        for tw in truth["waves"]:
            if tw["x_birth_px"] is not None:
                tw["x_birth_px"] = width - 1 - tw["x_birth_px"]
    return frames, truth


def _centre(wv: dict, j: float, sgn: int, c: float, x_entry: float):
    """Zone centre (column) of a wave at frame j, or None before it exists."""
    if wv["x_birth"] is None:
        if j < wv["t0"]:
            return None
        return x_entry + sgn * c * (j - wv["t0"])
    if j < wv["t0"]:
        return None
    return wv["x_birth"] + sgn * c * (j - wv["t0"])


def _zone(x, xc, half_w, edge, x_birth, sgn):
    """Darkness fraction (height, width) of a lens-shaped zone centred at column xc."""
    d = np.abs(x[None, :] - xc) - half_w
    z = 1.0 / (1 + np.exp(np.clip(d / (0.5 * edge), -50, 50)))
    if x_birth is not None:
        # a newborn zone grows from its nucleation point: nothing behind it
        z = z * (sgn * (x[None, :] - x_birth) > -half_w)
    return z


def _truth(waves, n_frames, width, sgn, c, dx, w, period, x_entry, px_m, dt_s, direction):
    out = []
    for wv in waves:
        x0 = x_entry if wv["x_birth"] is None else wv["x_birth"]

        def centre(j):
            return x0 + sgn * c * (j - wv["t0"])

        def overlap(j):
            """How far (px) the zone reaches into the view at frame j (<= 0: none of it)."""
            if j < wv["t0"]:
                return 0.0
            xc = centre(j)
            lo, hi = xc - w / 2, xc + w / 2
            if wv["x_birth"] is not None:       # a newborn zone has nothing behind its birth point
                lo, hi = (max(lo, x0 - w / 2), hi) if sgn > 0 else (lo, min(hi, x0 + w / 2))
            return min(hi, width - 1.0) - max(lo, 0.0)

        js = np.arange(n_frames)
        seen = np.array([overlap(j) > 0 for j in js])
        if not seen.any():
            continue
        f_first, f_last = int(js[seen][0]), int(js[seen][-1])
        t_mid = wv["t0"] + (0.5 * (width - 1) - x0) * sgn / c
        cut_start, cut_end = max(overlap(0), 0.0), max(overlap(n_frames - 1), 0.0)
        out.append({"wave_id": len(out), "branch": "+" if sgn > 0 else "-", "c_px_frame": c,
                    "c_m_s": sgn * c * px_m / dt_s, "dx_px": dx, "dx_m": dx * px_m, "zone_px": w,
                    "zone_m": w * px_m, "frame_first": f_first, "frame_last": f_last,
                    "n_frames_visible": f_last - f_first + 1, "complete": bool(cut_start == 0 and cut_end == 0),
                    "cut_px": max(cut_start, cut_end),
                    "t_cross_centre_s": t_mid * dt_s, "x_birth_px": wv["x_birth"]})
    return {"waves": out, "v0_m_s": dx * px_m / (period * dt_s),
            "frequency_hz": 1.0 / (period * dt_s), "px_m": px_m, "dt_s": dt_s, "direction": direction,
            "n_frames": n_frames, "shape": (n_frames, None, width)}
