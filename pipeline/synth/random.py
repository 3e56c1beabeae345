"""Random but physically plausible recording configurations (for robustness tests)."""
from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from .config import SynthConfig, WaveSpec

__all__ = ["random_config"]


def random_config(seed: int, width: int = 384, height: int = 96, max_frames: int = 400,
                  branch: str | None = None, **overrides) -> SynthConfig:
    """A random but physically plausible recording configuration (for robustness tests).

    Parameters are drawn in the experiment's ranges: V0 0.05–2 mm/s, Δx
    8–40 µm, |c| 0.03–0.3 m/s ('+') or 0.01–0.08 m/s ('−'), frame interval
    0.1–1 ms with exposure 20–100 % of it, SNR 3–60, strip tilt ±3°, curved
    edges, either sliding direction. Waves repeat at n = V0/Δx (1–4 in the
    recording), each visible in at least 8 frames.

    Parameters
    ----------
    seed : int
        Seeds both the draw and the rendering.
    width, height, max_frames : int
        Frame size and an upper bound on the number of frames.
    branch : {'+', '-', 'both', 'none', 'steady'} or None
        Force the kind of recording (None: drawn).
    **overrides
        Any :class:`SynthConfig` field, applied last.

    Examples
    --------
    >>> from pipeline.synth import random_config
    >>> cfg = random_config(3, branch="+")
    >>> cfg.validate() is cfg, all(w.branch == "+" for w in cfg.waves)
    (True, True)
    """
    rng = np.random.default_rng([int(seed), 777])
    if branch is None:
        branch = str(rng.choice(["+", "-", "both", "none", "steady"], p=[0.35, 0.3, 0.2, 0.1, 0.05]))
    if branch not in ("+", "-", "both", "none", "steady"):
        raise ParameterError("branch", f"must be '+', '-', 'both', 'none' or 'steady', got {branch!r}")
    px = 2.8e-6
    view = width * px
    dt, dx, speeds, used, n_w, n_frames, period, v0 = _draw_timing(rng, branch, view, px, max_frames)
    waves = []
    if used:
        t = None
        for i in range(n_w):
            b = used[i % len(used)]
            c = speeds[b] * (1 + 0.03 * rng.uniform(-1, 1)) * (1 if b == "+" else -1)
            if t is None:
                t = 0.5 * view / abs(c) + 2 * dt + rng.uniform(0, 4) * dt
            else:
                t += period * (1 + 0.03 * rng.uniform(-1, 1))
            waves.append(WaveSpec(b, c, dx, t_cross_s=t))
    kw = dict(
        width=width, height=height, n_frames=n_frames, pixel_size_m=px, frame_interval_s=dt,
        exposure_s=dt * float(rng.uniform(0.2, 1.0)), v0_m_s=v0,
        sliding_direction=str(rng.choice(["+x", "-x"], p=[0.75, 0.25])),
        steady_sliding=branch == "steady", waves=waves,
        strip_centre_px=(height - 1) / 2 + rng.uniform(-0.1, 0.1) * height,
        strip_width_px=height * float(rng.uniform(0.3, 0.6)), strip_tilt_deg=float(rng.uniform(-3, 3)),
        strip_bow_px=float(rng.uniform(-3, 3)), strip_edge_px=float(rng.uniform(1.0, 3.0)),
        nu=float(rng.choice([0.5, 0.46, 0.4])), tau_r_over_g=float(rng.uniform(0.2, 1.0)),
        texture_contrast=float(rng.uniform(0.02, 0.08)), marker_density=float(rng.uniform(0.3, 2.5)),
        dirt_density=float(rng.uniform(1, 6)), snr=_loguni(rng, 3.0, 60.0),
        vignetting=float(rng.uniform(0.05, 0.35)), flicker=float(rng.uniform(0.0, 0.05)),
        hot_pixel_fraction=float(rng.uniform(0, 5e-4)), timestamps=bool(rng.uniform() < 0.5),
        msb_aligned=bool(rng.uniform() < 0.2), seed=int(seed),
        description=f"random_config(seed={seed}, branch={branch!r})",
    )
    kw["dropped_frames"] = int(rng.integers(0, 3)) if kw["timestamps"] else 0
    kw.update(overrides)
    return SynthConfig(**kw).validate()


def _loguni(rng: np.random.Generator, a: float, b: float) -> float:
    return float(math.exp(rng.uniform(math.log(a), math.log(b))))


def _draw_timing(rng: np.random.Generator, branch: str, view: float, px: float, max_frames: int):
    """Frame interval, unit slip, speeds, branches, wave count, frames, period and V0 of a random recording.

    Drawn until every wave is visible in >= 8 frames, moves >= 1 px per frame and
    the period fits the recording with V0 in 0.05–2 mm/s and ``V0/c < 0.2``.
    """
    for _attempt in range(200):
        dt = float(rng.choice([1e-4, 2e-4, 5e-4, 1e-3]))
        dx = _loguni(rng, 8e-6, 40e-6)
        speeds = {"+": _loguni(rng, 0.03, 0.3), "-": _loguni(rng, 0.01, 0.08)}
        used = {"+": ["+"], "-": ["-"], "both": ["+", "-"]}.get(branch, [])
        # each wave visible in >= 8 frames and moving at least ~1 px per frame
        if any(view / speeds[b] < 8 * dt or speeds[b] * dt < px for b in used):
            continue
        n_w = int(rng.integers(1, 5)) if used else 0
        crossing = max([view / speeds[b] for b in used], default=0.0)
        n_frames = int(min(max_frames, max(40, rng.integers(60, max_frames + 1))))
        duration = n_frames * dt
        if used:
            period = (duration - crossing - 4 * dt) / max(n_w - 1, 1) if n_w > 1 else duration
            if period <= 0:
                continue
            v0 = dx / period if n_w > 1 else _loguni(rng, 0.05e-3, 2e-3)
            if not 0.05e-3 <= v0 <= 2e-3 or any(v0 / speeds[b] >= 0.2 for b in used):
                continue
        else:
            v0 = _loguni(rng, 0.05e-3, 2e-3)
            period = dx / v0
        return dt, dx, speeds, used, n_w, n_frames, period, v0
    raise ParameterError("seed", "could not draw a configuration")  # pragma: no cover - the ranges always admit one
