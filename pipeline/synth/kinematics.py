"""Kinematics of the forward renderer's waves: where each zone is, and how far the material has slipped.

Between waves the interface sticks. A wave is a detached (dark)
zone of width ``W`` (default the unit slip ``Δx``) whose centre moves at the
signed speed ``c`` along V0. The displacement of the material seen at image
position ``x`` is the theory's interface slip field

    u_x(x, t) = Δx · U(η),   η = k (x − x_c(t)),   k = (2π/Δx) |V0/c|,

where ``U = u_x/Δx`` is :meth:`theory.solve(...).ux_over_dx_eta` (0 ahead of
the wave, 1 behind it, for both branches; tabulated by :func:`.slip_law.slip_profile`). The field is evaluated at the image (Eulerian) position, i.e. a
pixel shows the material whose rest position is ``x − u_x(x, t)``; this is what
a space–time diagram at a fixed pixel records, and it keeps the map one-to-one
outside the detached zone. Waves repeat at ``n = V0/Δx`` so one cycle slips
the interface by Δx.

Kinematic note. With the detached zone exactly Δx wide, the '−' branch
cannot be one-to-one: material ahead (rest) and behind (slipped by Δx) meet
at the zone's two edges, so the zone holds no material of its own. The image
still shows the theory's ``u_x(x, t)`` at every fixed pixel; inside the dark
'−' zone the texture is a faint fold of the material at its edges. The '+'
branch is one-to-one (the buckle holds 2Δx of material in Δx).

Everything here is in pixels and seconds (positions ``ξ`` along V0 from the view centre).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import erf

from ..errors import ParameterError
from .config import DEFAULT_SPEED_M_S, SynthConfig, WaveSpec
from .slip_law import slip_profile

__all__ = ["SCAR_WIDENING", "Wave", "resolve_waves", "blurred_box"]

#: a wave that nucleates or stops inside the view leaves the slip step of its
#: profile in the stuck interface; it relaxes to this many zone widths
SCAR_WIDENING = 3.0


def blurred_box(s: np.ndarray, half: np.ndarray | float, sigma: float, length: float) -> np.ndarray:
    """Soft box ``½[erf((s+h)/σ√2) − erf((s−h)/σ√2)]`` averaged over a window `length`.

    Exact time average over the exposure of a zone translating rigidly by
    `length` pixels during it (motion blur), via the antiderivative of erf.

    Examples
    --------
    >>> s = np.linspace(-30, 30, 6001)
    >>> [round(float(np.sum(blurred_box(s, 5.0, 0.9, L)) * 0.01), 6) for L in (0.0, 8.0)]  # area 2·half, kept
    [10.0, 10.0]
    """
    k = sigma * math.sqrt(2.0)
    if length < 1e-3:
        return 0.5 * (erf((s + half) / k) - erf((s - half) / k))

    def G(u):
        return u * erf(u) + np.exp(-u * u) / math.sqrt(math.pi)

    L2 = length / 2
    val = (G((s + half + L2) / k) - G((s + half - L2) / k) - G((s - half + L2) / k) + G((s - half - L2) / k))
    return np.clip(val * k / (2 * length), 0.0, 1.0)




@dataclass
class Wave:
    """A resolved wave, in pixels and seconds (V0 frame: ξ along V0, from the view centre)."""

    wave_id: int
    branch: str
    c_m_s: float
    dx_m: float
    zone_width_m: float
    t_cross_s: float
    tau_r_over_g: float
    speed_px_s: float  # signed along V0, px/s
    dx_px: float
    zone_px: float
    profile_r: np.ndarray = field(repr=False)
    profile_u: np.ndarray = field(repr=False)
    profile_source: str = ""
    xi_birth: float = -math.inf  # along V0, px from the view centre (±inf: outside)
    xi_death: float = math.inf
    fade_s: float = 0.0

    def xi_centre(self, t):
        """Unclamped law: zone centre along V0 (px from the view centre) at time t (mid-strip row)."""
        return self.speed_px_s * (np.asarray(t, dtype=float) - self.t_cross_s)

    def xi_zone(self, t):
        """Zone centre clamped between nucleation and end points."""
        lo, hi = min(self.xi_birth, self.xi_death), max(self.xi_birth, self.xi_death)
        return np.clip(self.xi_centre(t), lo, hi)

    @property
    def t_birth(self) -> float:
        return self.t_cross_s + self.xi_birth / self.speed_px_s if math.isfinite(self.xi_birth) else -math.inf

    @property
    def t_death(self) -> float:
        return self.t_cross_s + self.xi_death / self.speed_px_s if math.isfinite(self.xi_death) else math.inf

    def fade(self, t):
        """Zone visibility 0..1: fades in after nucleation and out before the end."""
        t = np.asarray(t, dtype=float)
        f = np.ones_like(t)
        if self.fade_s > 0:
            if math.isfinite(self.t_birth):
                f = f * np.clip((t - self.t_birth) / self.fade_s, 0, 1)
            if math.isfinite(self.t_death):
                f = f * np.clip((self.t_death - t) / self.fade_s, 0, 1)
        return f

    def slip_at(self, xi, t, lag=0.0):
        """Slip u_x/Δx of the material seen at V0-frame position `xi` (px) at time t.

        ``U(xi − xi_zone(t)) − U(xi − xi_birth)``: 1 where the zone has passed
        since nucleation, 0 elsewhere, the theory's profile across the zone and
        (frozen) across the nucleation point.
        """
        xi = np.asarray(xi, dtype=float)
        t = float(t)
        if t <= self.t_birth:  # not nucleated yet
            return np.zeros_like(xi)
        if t > self.t_death:  # stopped: the frozen profile relaxes elastically to SCAR_WIDENING x wider
            k = 1 + (SCAR_WIDENING - 1) * min(1.0, (t - self.t_death) / max(self.fade_s, 1e-12))
            u = self.slip((xi - (self.xi_death - lag)) / k)
        else:
            u = self.slip(xi - (self.xi_zone(t) - lag))
        if math.isfinite(self.xi_birth) and t > self.t_birth:
            k = 1 + (SCAR_WIDENING - 1) * min(1.0, (t - self.t_birth) / max(self.fade_s, 1e-12))
            u = u - self.slip((xi - (self.xi_birth - lag)) / k)
        return u

    def slip(self, s: np.ndarray) -> np.ndarray:
        """U = u_x/Δx at signed distance `s` (px, along V0) from the zone centre."""
        r = 2.0 * s / self.zone_px
        # np.interp clamps to the end values, which are the outside values (0 ahead, 1 behind)
        return np.interp(r, self.profile_r, self.profile_u)



def resolve_waves(cfg: SynthConfig, rng: np.random.Generator, *, px: float, x_mid: float,
                  sdir: int) -> list[Wave]:
    """The waves of a configuration, resolved to pixels and seconds with their slip profiles.

    Explicit ``cfg.waves`` are taken as given; otherwise ``cfg.n_waves`` waves are
    generated at the configured period (speeds and times jittered by ``rng``).
    ``px`` is the pixel size (m), ``x_mid`` the centre column, ``sdir`` the sign
    of V0 along +x.

    Examples
    --------
    >>> from pipeline.synth import SynthConfig
    >>> cfg = SynthConfig(width=64, height=32, n_waves=2, wave_branch="both")
    >>> [w.branch for w in resolve_waves(cfg, np.random.default_rng(0), px=cfg.pixel_size_m, x_mid=31.5, sdir=1)]
    ['+', '-']
    """
    c = cfg
    specs: list[WaveSpec] = []
    duration = c.frame_interval_s * (c.n_frames + cfg.dropped_indices().size)
    if c.waves:
        specs = [w.resolved() for w in c.waves]
    elif c.n_waves and not c.steady_sliding:
        period = c.wave_period_s if c.wave_period_s is not None else c.wave_dx_m / c.v0_m_s
        t = None
        for i in range(int(c.n_waves)):
            br = c.wave_branch if c.wave_branch != "both" else ("+" if i % 2 == 0 else "-")
            mag = c.wave_c_m_s if c.wave_c_m_s is not None else DEFAULT_SPEED_M_S[br]
            mag = abs(mag) * (1 + c.wave_jitter * rng.uniform(-1, 1))
            spd = mag if br == "+" else -mag
            if t is None:
                if c.first_wave_t_cross_s is not None:
                    t = float(c.first_wave_t_cross_s)
                else:  # first wave: enters at the first frame
                    t = (x_mid + 0.5 * c.wave_dx_m / px) * px / mag + 2 * c.frame_interval_s
            else:
                t += period * (1 + c.wave_jitter * rng.uniform(-1, 1))
            specs.append(WaveSpec(br, spd, c.wave_dx_m, t_cross_s=t))
    waves = []
    for i, s in enumerate(specs):
        W = s.zone_width_m if s.zone_width_m is not None else s.dx_m
        spd_px = s.c_m_s / px
        xi_b = -math.inf if s.branch == "+" else math.inf
        xi_d = -xi_b
        if s.x_start_px is not None:
            xi_b = sdir * (float(s.x_start_px) - x_mid)
        if s.x_end_px is not None:
            xi_d = sdir * (float(s.x_end_px) - x_mid)
        if s.t_cross_s is not None:
            tc = float(s.t_cross_s)
        elif s.t_start_s is not None and math.isfinite(xi_b):  # nucleates at x_start at t_start
            tc = float(s.t_start_s) - xi_b / spd_px
        elif s.t_start_s is not None:  # leading edge enters the view at t_start
            tc = float(s.t_start_s) + (x_mid + 0.5 + 0.5 * W / px) / abs(spd_px)
        else:
            tc = 0.5 * duration
        v0c = c.v0_m_s / s.c_m_s
        if abs(v0c) >= 0.5:
            raise ParameterError("c_m_s", f"wave {i}: |c| = {abs(s.c_m_s)} m/s must exceed 2 V0")
        tau = c.tau_r_over_g if s.tau_r_over_g is None else float(s.tau_r_over_g)
        r, U, src = slip_profile(s.branch, v0c, tau, nu=c.nu, sigma_r_over_g=c.sigma_r_over_g)
        fade = max(2 * c.frame_interval_s, (W / px) / abs(spd_px))
        waves.append(Wave(i, s.branch, s.c_m_s, s.dx_m, W, tc, tau, spd_px, s.dx_m / px,
                          W / px, r, U, src, xi_b, xi_d, fade))
    return waves
