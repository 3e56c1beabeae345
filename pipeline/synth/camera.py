"""Optics and sensor of the forward model: from scene radiance to 12-bit DN.

Chain, per frame: radiance (fraction of the full-scale signal) × vignetting
(radial fall-off, optical centre slightly off the image centre) × global LED
flicker (slow, a few %) → mean signal in DN above the black level → shot noise
(Poisson in electrons, ``gain_e_per_dn`` electrons per DN) → read noise
(Gaussian, DN) + fixed-pattern column offsets + hot pixels → rounding,
clipping to ``[0, 2**bit_depth − 1]`` → optional MSB alignment (``<< 16 −
bit_depth``) → optional PCO binary timestamp in the first 14 pixels of row 0.

Motion blur is not done here: the scene is already the exposure average (see
:mod:`pipeline.synth.scene`).

SNR. ``SNR = (contact − detached) / σ`` with both levels in DN at the image
centre and σ the temporal noise std at their mean level,
``σ² = m/g + σ_read²``. :class:`Camera` solves for the gain (``noise_mode=
"gain"``) or the light level (``"light"``) when ``cfg.snr`` is set.
"""
from __future__ import annotations

import math
from datetime import datetime, timedelta

import numpy as np

from .config import SynthConfig
from .writers import encode_pco_timestamp

__all__ = ["Camera"]


class Camera:
    """The sensor model for one recording (deterministic given ``cfg.seed``)."""

    def __init__(self, cfg: SynthConfig):
        self.cfg = cfg
        h, w = cfg.height, cfg.width
        rng = np.random.default_rng([int(cfg.seed), 11])
        self.full = (1 << cfg.bit_depth) - 1
        self.black = float(cfg.black_level_dn)
        self.signal_fs = self.full - self.black
        # vignetting (1 at the optical centre)
        cy, cx = (h - 1) / 2 + rng.uniform(-0.08, 0.08) * h, (w - 1) / 2 + rng.uniform(-0.08, 0.08) * w
        yy, xx = np.mgrid[0:h, 0:w]
        r2 = ((xx - cx) ** 2 + (yy - cy) ** 2) / (((w - 1) / 2) ** 2 + ((h - 1) / 2) ** 2)
        self.vignetting = (1 - cfg.vignetting * r2).clip(0.05, None).astype(np.float64)
        # the LED backlight is not uniform: a gentle linear ramp in a random direction (1 at the centre)
        ang = rng.uniform(0, 2 * math.pi)
        ramp = ((xx - (w - 1) / 2) * math.cos(ang) + (yy - (h - 1) / 2) * math.sin(ang)) / max(w, h)
        self.vignetting *= 1 + cfg.illumination_gradient * ramp
        self.optical_centre = (float(cx), float(cy))
        # fixed pattern: column offsets and hot pixels
        self.column_offset = rng.normal(0, cfg.column_noise_dn, w)
        n_hot = int(round(cfg.hot_pixel_fraction * h * w))
        flat = rng.choice(h * w, size=n_hot, replace=False) if n_hot else np.zeros(0, int)
        # row 0, columns 0..13 hold the timestamp: no hot pixel there (it would be overwritten anyway)
        self.hot_index = flat
        self.hot_dn = np.exp(rng.uniform(math.log(150), math.log(4000), n_hot))
        self.flicker_phase = rng.uniform(0, 2 * math.pi, 2)
        # noise parameters from the SNR target
        C, D = cfg.contact_level, cfg.detached_level
        d0 = (C - D) * self.signal_fs
        m0 = 0.5 * (C + D) * self.signal_fs
        self.light_scale = 1.0
        g, sr = float(cfg.gain_e_per_dn), float(cfg.read_noise_dn)
        if cfg.snr is not None:
            snr = float(cfg.snr)
            if cfg.noise_mode == "gain":
                var = (d0 / snr) ** 2
                sr = math.sqrt(cfg.read_noise_fraction * var)
                g = m0 / ((1 - cfg.read_noise_fraction) * var)
            else:  # dim the light, camera noise fixed: k^2 d0^2/snr^2 = k m0/g + sr^2
                A = d0 ** 2 / snr ** 2
                B = m0 / g
                self.light_scale = (B + math.sqrt(B * B + 4 * A * sr * sr)) / (2 * A)
        self.gain_e_per_dn = g
        self.read_noise_dn = sr
        k = self.light_scale
        self.contact_dn = self.black + k * C * self.signal_fs
        self.detached_dn = self.black + k * D * self.signal_fs
        self.background_dn = self.black + k * cfg.background_level * self.signal_fs
        self.noise_std_dn = math.sqrt(k * m0 / g + sr * sr)
        self.snr = (self.contact_dn - self.detached_dn) / self.noise_std_dn
        self.t0 = datetime.fromisoformat(cfg.start_datetime)

    def flicker(self, t: float) -> float:
        """Relative global illumination at time t (1 ± a few %)."""
        a = self.cfg.flicker
        f = self.cfg.flicker_hz
        p1, p2 = self.flicker_phase
        return 1.0 + a * (0.75 * math.sin(2 * math.pi * f * t + p1) + 0.25 * math.sin(2 * math.pi * 0.37 * f * t + p2))

    def expose(self, radiance: np.ndarray, t_start: float, ideal_index: int) -> np.ndarray:
        """Turn an exposure-averaged radiance into one uint16 frame."""
        cfg = self.cfg
        rng = np.random.default_rng([int(cfg.seed), 5, int(ideal_index)])
        mean_dn = (self.light_scale * self.signal_fs) * radiance * self.vignetting * self.flicker(
            t_start + 0.5 * cfg.exposure)
        electrons = np.clip(mean_dn, 0, None) * self.gain_e_per_dn
        # Poisson where few electrons; its Gaussian limit (indistinguishable there) elsewhere, for speed
        e = electrons + np.sqrt(electrons) * rng.standard_normal(electrons.shape)
        low = electrons < 50
        if np.any(low):
            e[low] = rng.poisson(electrons[low])
        dn = self.black + e / self.gain_e_per_dn + self.read_noise_dn * rng.standard_normal(e.shape)
        dn += self.column_offset[None, :]
        if self.hot_index.size:
            dn.reshape(-1)[self.hot_index] += self.hot_dn
        out = np.clip(np.rint(dn), 0, self.full).astype(np.uint16)
        if cfg.timestamps:
            out[0, :14] = encode_pco_timestamp(self.counter(ideal_index), self.frame_datetime(ideal_index))
        if cfg.msb_aligned:
            out <<= np.uint16(16 - cfg.bit_depth)
        return out

    def counter(self, ideal_index: int) -> int:
        return int(self.cfg.counter_start) + int(ideal_index)

    def frame_datetime(self, ideal_index: int) -> datetime:
        """Wall-clock time of a frame's exposure start (µs resolution, as the PCO stamp)."""
        us = int(round(ideal_index * self.cfg.frame_interval_s * 1e6))
        return self.t0 + timedelta(microseconds=us)

    def summary(self) -> dict:
        return {
            "black_level_dn": self.black,
            "contact_level_dn": self.contact_dn,
            "detached_level_dn": self.detached_dn,
            "background_level_dn": self.background_dn,
            "gain_e_per_dn": self.gain_e_per_dn,
            "read_noise_dn": self.read_noise_dn,
            "noise_std_dn": self.noise_std_dn,
            "snr": self.snr,
            "snr_definition": "(contact - detached mean DN at the image centre) / temporal noise std "
                              "(shot + read) at their mean level",
            "light_scale": self.light_scale,
            "vignetting": self.cfg.vignetting,
            "illumination_gradient": self.cfg.illumination_gradient,
            "optical_centre_px": list(self.optical_centre),
            "flicker": self.cfg.flicker,
            "flicker_hz": self.cfg.flicker_hz,
            "hot_pixels": [[int(i // self.cfg.width), int(i % self.cfg.width)] for i in self.hot_index],
            "bit_depth": self.cfg.bit_depth,
            "msb_aligned": self.cfg.msb_aligned,
        }
