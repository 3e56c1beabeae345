"""Scene model of the forward renderer: contact strip, material, waves, radiance.

Geometry (as in the experiment of Ansari & Viswanathan): a cylindrical glass
lens presses on a PDMS block along a line; the camera looks through the glass
at the interface. In the image the adhesive contact is a *light* strip along x
on a *dark* background (non-contact). The PDMS surface carries a fine,
band-limited polymer texture and sparse black marker and dirt particles; both
are painted into a *material image* indexed by the rest (reference) position of
the material, so they move with it. Dust on the glass does not move.

Appearance of the two branches (paper, Fig. dWaveFrames): '+' (Schallamach)
waves are V-shaped (chevron, apex leading at mid-strip) detached zones with
wrinkles (dark/light stripes along the motion) and an imperfect wake of
patchy partial contact that re-adheres over some tens of frames; '−'
(separation) waves are smooth lens-shaped dark zones with complete
re-adhesion.

The waves' motion and slip are :mod:`.kinematics`; the texture :mod:`.texture`.
Everything here is in pixels and seconds internally; the public configuration
(:class:`~pipeline.synth.SynthConfig`) is in SI units.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.special import erf

from .config import SynthConfig
from .kinematics import Wave, blurred_box, resolve_waves
from .texture import band_limited_noise, paint_particles, smooth_noise

__all__ = ["Scene"]


# --------------------------------------------------------------------------- scene
class Scene:
    """Deterministic scene built once from a config; renders radiance per frame.

    Use :meth:`radiance` for the noiseless scene (fraction of full scale,
    before vignetting/flicker) at a given time; :mod:`pipeline.synth.camera`
    turns it into DN.
    """

    def __init__(self, cfg: SynthConfig):
        self.cfg = cfg.validate()
        c = cfg
        self.h, self.w = int(c.height), int(c.width)
        self.px = float(c.pixel_size_m)
        self.sdir = c.direction_sign
        self.x_mid = (self.w - 1) / 2.0
        rng_tex, rng_part, rng_wave, rng_misc = [np.random.default_rng([int(c.seed), k]) for k in (1, 2, 3, 4)]
        self._build_strip(rng_misc)
        self.waves = resolve_waves(c, rng_wave, px=self.px, x_mid=self.x_mid, sdir=self.sdir)
        self._build_material(rng_tex, rng_part)
        self._build_static(rng_misc)

    # ---- geometry -------------------------------------------------------
    def _build_strip(self, rng):
        c = self.cfg
        h, w = self.h, self.w
        self.strip_centre0 = (h - 1) / 2.0 if c.strip_centre_px is None else float(c.strip_centre_px)
        self.strip_width = 0.5 * h if c.strip_width_px is None else float(c.strip_width_px)
        x = np.arange(w, dtype=float)
        xr = (x - self.x_mid) / max(self.x_mid, 1.0)
        tilt = math.tan(math.radians(c.strip_tilt_deg))
        self.strip_yc = self.strip_centre0 + tilt * (x - self.x_mid) + c.strip_bow_px * xr ** 2
        ph = rng.uniform(0, 2 * math.pi, 2)
        wav = (np.cos(2 * math.pi * x / (w * 0.9) + ph[0]) + 0.5 * np.cos(2 * math.pi * x / (w * 0.37) + ph[1])) / 1.5
        # width measured across the strip (perpendicular); rows span it / cos(tilt)
        self.strip_hw = 0.5 * self.strip_width * (1 + c.strip_width_variation * wav) / math.cos(math.radians(c.strip_tilt_deg))
        y = np.arange(h, dtype=float)[:, None]
        self.d_row = y - self.strip_yc[None, :]  # signed row distance from the centre line
        self.q = self.d_row / self.strip_hw[None, :]  # -1..1 inside the strip
        k = c.strip_edge_px * math.sqrt(2)
        self.strip = 0.5 * (erf((self.d_row + self.strip_hw) / k) - erf((self.d_row - self.strip_hw) / k))
        dist = np.clip(np.abs(self.d_row) - self.strip_hw[None, :], 0, None)
        self._halo = 1.0 + c.halo * np.exp(-dist / max(2.0, 0.25 * self.strip_width))
        self.x_grid = np.broadcast_to(x[None, :], (h, w))
        self.xi_grid = self.sdir * (self.x_grid - self.x_mid)  # along V0, px from view centre

    def chevron_lag(self) -> np.ndarray:
        """Row-dependent lag (px, along V0) of a '+' zone behind its mid-strip apex."""
        if getattr(self, "_chev", None) is None:
            aq = np.clip(np.abs(self.q), 0, 1.3)
            q0 = 0.2  # rounding of the apex
            shape = (np.sqrt(aq ** 2 + q0 ** 2) - q0) / (math.sqrt(1 + q0 ** 2) - q0)
            self._chev = math.tan(math.radians(self.cfg.chevron_deg)) * self.strip_hw[None, :] * shape
            self._chev_max = float(self._chev.max())
        return self._chev

    # ---- material -------------------------------------------------------
    def _build_material(self, rng_tex, rng_part):
        c = self.cfg
        total_slip = sum(wv.dx_px for wv in self.waves)
        if c.steady_sliding:
            total_slip += c.v0_m_s * c.frame_interval_s * (c.n_frames + self.cfg.dropped_indices().size) / self.px
        self.mat_pad = int(math.ceil(total_slip + 8))
        mw = self.w + 2 * self.mat_pad
        shape = (self.h, mw)
        fine = band_limited_noise(rng_tex, shape, c.texture_scale_px)
        coarse = smooth_noise(rng_tex, shape, 6.0 * c.texture_scale_px)
        tex = (0.85 * fine + 0.5 * coarse) / math.hypot(0.85, 0.5)
        self.tex = (c.texture_contrast * tex).astype(np.float32)
        part = np.zeros(shape)
        area = self.h * mw / 1e4
        strip_pdf = lambda yv: 0.25 + 0.75 * (np.abs(yv - self.strip_centre0) < 0.55 * self.strip_width)  # noqa: E731
        self.markers = paint_particles(part, rng_part, int(round(c.marker_density * area)),
                                        c.marker_radius_px, (0.7, 0.9), strip_pdf, irregular=False)
        self.dirt = paint_particles(part, rng_part, int(round(c.dirt_density * area)), (0.8, 2.2),
                                     (0.4, 0.75), strip_pdf, irregular=True)
        for p in self.markers + self.dirt:  # rest positions in image coordinates
            p["x_px"] -= self.mat_pad
        self.particles = part.astype(np.float32)
        # wake patches (attached to the material behind a '+' wave; the material is then stuck)
        patch = smooth_noise(rng_tex, shape, 3.0)
        thr = np.quantile(patch, 1 - c.wake_patchiness)
        self.wake_patch = np.clip((patch - thr) / 0.6, 0, 1).astype(np.float32)
        # wrinkle phase per wave (comoving)
        self.wrinkle_phase = rng_tex.uniform(0, 2 * math.pi, max(1, len(self.waves)))

    def _build_static(self, rng):
        c = self.cfg
        dust = np.zeros((self.h, self.w))
        paint_particles(dust, rng, int(round(c.glass_dust_density * self.h * self.w / 1e4)), (1.0, 4.0),
                         (0.08, 0.2), None, irregular=True)
        self.glass_dust = dust.astype(np.float32)
        self._dust_factor = 1.0 - self.glass_dust.astype(np.float64)
        self._map_y = np.broadcast_to(np.arange(self.h, dtype=np.float32)[:, None], (self.h, self.w)).copy()
        self.chevron_lag()
        self._jitter_f = rng.uniform(40.0, 250.0, 6)  # building/stage vibration, Hz
        self._jitter_ph = rng.uniform(0, 2 * math.pi, 6)

    # ---- per-frame fields -------------------------------------------------
    def _columns(self, xi_lo: float, xi_hi: float) -> tuple[int, int]:
        """Image column window [c0, c1) covering the V0-frame interval [xi_lo, xi_hi]."""
        xa = self.x_mid + self.sdir * xi_lo
        xb = self.x_mid + self.sdir * xi_hi
        c0 = int(max(0, math.floor(min(xa, xb)) - 1))
        c1 = int(min(self.w, math.ceil(max(xa, xb)) + 2))
        return c0, c1

    def _wave_fields(self, wv: Wave, t_mid: float, exposure: float) -> dict:
        """Slip, detached opacity, wake and wrinkles of one wave at mid-exposure time `t_mid`.

        Returns a dict with ``const`` (slip, the same everywhere in the view) or
        ``U`` (full grid), and when the zone is in view ``win`` (its column
        window), ``A`` and ``wrinkle`` (on the window); ``wake`` (full grid) for
        a '+' wave whose wake is still fading in the view.
        """
        c = self.cfg
        plus = wv.branch == "+"
        xi_u = float(wv.xi_centre(t_mid))
        xi_z = float(wv.xi_zone(t_mid))
        lag_max = self._chev_max if plus else 0.0
        blur = abs(wv.speed_px_s) * exposure
        reach = wv.zone_px / 2 + blur / 2 + 5 * 0.9 + 2
        view = self.x_mid + 1
        lo, hi = xi_z - reach - lag_max, xi_z + reach  # zone extent along V0 (all rows)
        near_zone = hi > -view and lo < view
        xb = wv.xi_birth
        near_birth = math.isfinite(xb) and (xb + reach > -view) and (xb - reach - lag_max < view)
        out: dict = {}
        lag = self.chevron_lag() if plus else 0.0
        if near_zone or near_birth:
            out["U"] = wv.slip_at(self.xi_grid, t_mid, lag)
        else:
            out["const"] = float(wv.slip_at(0.0, t_mid))
        fade = float(wv.fade(t_mid))
        if near_zone and fade > 0:
            c0, c1 = self._columns(lo, hi)
            out["win"] = (c0, c1)
            s = self.xi_grid[:, c0:c1] - (xi_z - (lag[:, c0:c1] if plus else 0.0))
            if plus:
                half = wv.zone_px / 2
            else:  # lens shape: widest at mid-strip, tapering towards the strip edges
                half = wv.zone_px / 2 * np.sqrt(np.clip(1 - (self.q[:, c0:c1] / 1.1) ** 2, 0.03, 1))
            # a zone clamped at its start or end does not move: no motion blur there
            moving = wv.t_birth < t_mid < wv.t_death
            A = fade * blurred_box(s, half, 0.9, blur if moving else 0.0)
            out["A"] = A
            if plus and c.wrinkle_contrast > 0:
                # stripes along the motion, slightly wavy, strongest in the rear part of the buckle
                ph = self.wrinkle_phase[wv.wave_id % len(self.wrinkle_phase)]
                stripes = 0.5 + 0.5 * np.cos(2 * math.pi * self.d_row[:, c0:c1] / c.wrinkle_period_px + ph
                                             + 0.8 * np.sin(2 * math.pi * s / max(wv.zone_px, 4.0)))
                env = np.clip(0.6 - s / max(wv.zone_px, 1.0), 0, 1)
                out["wrinkle"] = A * env * stripes ** 2
                out["wrinkle_env"] = A * env
        if plus and c.wake_strength > 0 and t_mid > wv.t_birth:
            tw = c.wake_decay_frames * c.frame_interval_s
            # trailing edge (unclamped law) beyond the whole view for long enough: wake gone
            t_since = (xi_u - lag_max - wv.zone_px / 2 - view) / abs(wv.speed_px_s)
            arrived = xi_u + wv.zone_px / 2 > -view
            if arrived and t_since < 4 * tw:  # exp(-4) x wake_strength: below any noise
                s_u = self.xi_grid - (xi_u - lag)
                tau = (-(s_u + wv.zone_px / 2)) / abs(wv.speed_px_s)  # time since the trailing edge passed
                onset = np.clip(tau / (0.15 * tw) + 1.0, 0, 1)
                wake = np.where(tau > -0.15 * tw, onset * np.exp(-np.clip(tau, 0, None) / tw), 0.0)
                if math.isfinite(wv.xi_birth) or math.isfinite(wv.xi_death):
                    # only where the zone actually swept (between nucleation and end)
                    wake = wake * np.clip(out["U"] if "U" in out else wv.slip_at(self.xi_grid, t_mid, lag), 0, 1)
                out["wake"] = wake
        return out

    def radiance(self, t_mid: float, exposure: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Noiseless scene at mid-exposure time `t_mid`.

        Returns ``(radiance, detached)``: radiance as a fraction of the
        full-scale signal (before vignetting and flicker), and the detached
        opacity (0..1, exposure-averaged, strip included).
        """
        import cv2

        c = self.cfg
        exposure = c.exposure if exposure is None else exposure
        h, w = self.h, self.w
        u = np.zeros((h, w))  # slip along V0, px
        A_tot = np.zeros((h, w))
        wake_tot = None
        wrinkle = np.zeros((h, w))
        wrinkle_env = np.zeros((h, w))
        if c.steady_sliding:
            u += c.v0_m_s * t_mid / self.px
        for wv in self.waves:
            f = self._wave_fields(wv, t_mid, exposure)
            if "const" in f:
                u += wv.dx_px * f["const"]
            else:
                u += wv.dx_px * f["U"]
            if "win" in f:
                c0, c1 = f["win"]
                A_tot[:, c0:c1] = 1 - (1 - A_tot[:, c0:c1]) * (1 - f["A"])
                if "wrinkle" in f:
                    wrinkle[:, c0:c1] = np.maximum(wrinkle[:, c0:c1], f["wrinkle"])
                    wrinkle_env[:, c0:c1] = np.maximum(wrinkle_env[:, c0:c1], f["wrinkle_env"])
            if f.get("wake") is not None:
                wake_tot = f["wake"] if wake_tot is None else np.maximum(wake_tot, f["wake"])
        # material seen at pixel x has rest position x - u (image coordinates)
        map_x = (self.x_grid - self.sdir * u + self.mat_pad).astype(np.float32)
        map_y = self._map_y
        tex = cv2.remap(self.tex, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        part = cv2.remap(self.particles, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        B, C, D = c.background_level, c.contact_level, c.detached_level
        contact = C * (1 + tex) * (1 - part)
        if wake_tot is not None:
            # wake: patchy partial contact (darker patches) that fades as the polymer re-adheres
            wpatch = cv2.remap(self.wake_patch, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
            wake_dark = c.wake_strength * wake_tot * (0.35 + 0.65 * wpatch)
            contact = contact * (1 - wake_dark * (1 - D / C))
        detached = D * (1 + 0.4 * tex) * (1 - 0.45 * part) + c.wrinkle_contrast * (C - D) * (wrinkle - 0.2 * wrinkle_env)
        # non-contact: the gap to the lens opens away from the contact line, so the
        # background is a little brighter right next to the strip (halo)
        background = B * (1 + 0.5 * tex) * (1 - 0.5 * part) * self._halo
        S = self.strip
        inside = contact + A_tot * (detached - contact)
        rad = background + S * (inside - background)
        rad *= self._dust_factor
        det = S * A_tot
        if c.psf_sigma_px > 0:  # optics: the objective's point-spread function
            rad = cv2.GaussianBlur(rad, (0, 0), c.psf_sigma_px, borderType=cv2.BORDER_REFLECT)
        if c.jitter_px > 0:  # the camera vibrates a little relative to the whole scene
            jx, jy = self.jitter(t_mid)
            m = np.array([[1, 0, jx], [0, 1, jy]], dtype=np.float64)
            rad = cv2.warpAffine(rad, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
            det = cv2.warpAffine(det, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        return rad, det

    def jitter(self, t: float) -> tuple[float, float]:
        """Image shift (px, x and y) from camera vibration at time t (zero unless ``jitter_px`` > 0)."""
        a = self.cfg.jitter_px
        if a <= 0:
            return 0.0, 0.0
        f, ph = self._jitter_f, self._jitter_ph
        jx = a * float(np.sum(np.sin(2 * math.pi * f[:3] * t + ph[:3]))) / math.sqrt(1.5)
        jy = 0.5 * a * float(np.sum(np.sin(2 * math.pi * f[3:] * t + ph[3:]))) / math.sqrt(1.5)
        return jx, jy

    # ---- truth helpers ----------------------------------------------------
    def zone_x_px(self, wv: Wave, t: np.ndarray) -> np.ndarray:
        """Image column of the zone centre at mid-strip (apex for '+') at times t."""
        return self.x_mid + self.sdir * wv.xi_centre(t)
