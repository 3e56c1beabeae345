"""Configuration of the forward renderer: :class:`SynthConfig` (the recording) and :class:`WaveSpec` (one wave).

Both are in SI units and validate themselves (:class:`~pipeline.errors.ParameterError`
naming the field); :func:`check_positive` is the check the other synth modules
share for their own numeric options.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Sequence

import numpy as np

from ..errors import ParameterError

__all__ = ["WaveSpec", "SynthConfig", "check_positive", "DEFAULT_SPEED_M_S"]

DEFAULT_SPEED_M_S = {"+": 0.1, "-": 0.03}



@dataclass
class WaveSpec:
    """One detachment wave.

    Parameters
    ----------
    branch : {'+', '-'} or None
        '+' (Schallamach, moves with V0) or '-' (separation, against V0).
        Inferred from the sign of `c_m_s` when None.
    c_m_s : float or None
        Signed wave speed along V0, m/s (c > 0 for '+'). Default: the branch's
        :data:`DEFAULT_SPEED_M_S` with the branch's sign.
    dx_m : float
        Unit slip Δx, m (material displacement, along V0, after the passage).
    t_cross_s : float or None
        Time at which the zone centre (mid-strip) crosses the centre column of
        the view. Exactly one of `t_cross_s` and `t_start_s` may be given;
        with neither, the wave crosses the view centre at mid-recording.
    t_start_s : float or None
        Time at which the zone's leading edge enters the view.
    zone_width_m : float or None
        Width W of the detached zone along x (default: `dx_m`, the paper's
        identification 2α ↔ Δx).
    tau_r_over_g : float or None
        Remote shear stress over shear modulus for the slip profile (default:
        the config's value); also the stress at which the shear-force trace
        (:func:`pipeline.synth.force_trace`) finds the interface when this
        wave enters the contact.
    x_start_px, x_end_px : float or None
        Image columns (at mid-strip) where the wave nucleates and where it
        stops, if inside the view (None: it comes from / goes beyond the view).
        The zone fades in/out over about one zone-width transit time; the
        material between start and end slips by Δx, outside it does not, and
        the transitions are the theory's profile frozen at those points (a
        strained "scar" in the stuck interface). With `x_start_px`,
        `t_start_s` is the nucleation time.

    Notes
    -----
    Time laws: the zone centre moves as ``xi(t) = c (t − t_cross)`` along V0
    from the centre column, clamped between the start and the end points.
    """

    branch: str | None = None
    c_m_s: float | None = None
    dx_m: float = 20e-6
    t_cross_s: float | None = None
    t_start_s: float | None = None
    zone_width_m: float | None = None
    tau_r_over_g: float | None = None
    x_start_px: float | None = None
    x_end_px: float | None = None

    def resolved(self) -> "WaveSpec":
        """Copy with `branch` and `c_m_s` both filled in and checked."""
        branch, c = self.branch, self.c_m_s
        if branch not in (None, "+", "-"):
            raise ParameterError("branch", f"wave branch must be '+' or '-', got {branch!r}")
        if c is not None:
            c = float(c)
            if not math.isfinite(c) or c == 0.0:
                raise ParameterError("c_m_s", f"wave speed must be finite and non-zero, got {c!r}")
            sign = "+" if c > 0 else "-"
            if branch is not None and branch != sign:
                raise ParameterError(
                    "c_m_s", f"speed {c!r} m/s has the sign of the '{sign}' branch, not '{branch}'"
                )
            branch = sign
        else:
            if branch is None:
                raise ParameterError("branch", "give a wave its branch or its signed speed c_m_s")
            c = DEFAULT_SPEED_M_S[branch] * (1 if branch == "+" else -1)
        dx = float(self.dx_m)
        if not math.isfinite(dx) or dx <= 0:
            raise ParameterError("dx_m", f"unit slip must be positive, got {self.dx_m!r}")
        w = self.zone_width_m
        if w is not None and (not math.isfinite(float(w)) or float(w) <= 0):
            raise ParameterError("zone_width_m", f"zone width must be positive, got {w!r}")
        if self.t_cross_s is not None and self.t_start_s is not None:
            raise ParameterError("t_cross_s", "give t_cross_s or t_start_s, not both")
        for name in ("x_start_px", "x_end_px"):
            v = getattr(self, name)
            if v is not None and not math.isfinite(float(v)):
                raise ParameterError(name, f"must be a finite column, got {v!r}")
        if self.x_start_px is not None and self.x_end_px is not None:
            if (float(self.x_end_px) - float(self.x_start_px)) * c < 0:
                raise ParameterError("x_end_px", "a wave must end downstream (in its direction of motion) of its start")
        return WaveSpec(branch, c, dx, self.t_cross_s, self.t_start_s,
                        None if w is None else float(w), self.tau_r_over_g, self.x_start_px, self.x_end_px)


def check_positive(name: str, v, allow_zero: bool = False, allow_none: bool = False) -> float | None:
    """``float(v)`` if it is a finite positive (or, with ``allow_zero``, non-negative)
    number, else :class:`~pipeline.errors.ParameterError` naming ``name``.

    Examples
    --------
    >>> check_positive("snr", "12"), check_positive("flicker", 0, allow_zero=True)
    (12.0, 0.0)
    """
    if v is None and allow_none:
        return None
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ParameterError(name, f"must be a number, got {v!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ParameterError(name, f"must be {'non-negative' if allow_zero else 'positive'}, got {v!r}")
    return v


@dataclass
class SynthConfig:
    """Everything the forward model needs (SI units).

    The defaults describe a PCO dimax looking at a PDMS/glass line contact:
    2.8 µm pixels, 0.2 ms frames, 12-bit data. Waves are given explicitly in
    `waves` or generated with `n_waves` (period `wave_period_s`, default the
    paper's ``1/n = Δx/V0``).

    Signal-to-noise ratio: ``SNR = (contact level − detached level) / σ``,
    both levels in DN at the image centre without flicker, σ the temporal
    noise standard deviation (shot + read) at the mean of the two levels.
    With ``snr=None`` the camera's own gain and read noise are used
    (SNR ≈ 100+); with a number the gain (``noise_mode="gain"``: levels fixed,
    fewer electrons per DN) or the light level (``noise_mode="light"``:
    dimmer image, camera noise fixed) is set to reach it.
    """

    # sensor / timing
    width: int = 384
    height: int = 96
    n_frames: int = 200
    pixel_size_m: float = 2.8e-6
    frame_interval_s: float = 2e-4
    exposure_s: float | None = None  # None: equal to the frame interval
    # sliding
    v0_m_s: float = 0.5e-3
    sliding_direction: str = "+x"
    steady_sliding: bool = False  # everything translates at V0, no waves
    # contact strip (rows)
    strip_centre_px: float | None = None  # row at the centre column; None: mid-height
    strip_width_px: float | None = None  # None: half the height
    strip_tilt_deg: float = 0.0
    strip_bow_px: float = 0.0  # edges curved: centre row offset at the view ends
    strip_edge_px: float = 1.8  # soft edge (Gaussian sigma, px)
    strip_width_variation: float = 0.03  # relative waviness of the width
    halo: float = 0.35  # relative brightening of the non-contact background next to the strip
    # waves
    waves: list[WaveSpec] | None = None
    n_waves: int = 0
    wave_branch: str = "+"  # for generated waves: '+', '-', or 'both' (alternating)
    wave_c_m_s: float | None = None  # magnitude; sign from branch
    wave_dx_m: float = 20e-6
    wave_period_s: float | None = None  # None: dx / V0
    first_wave_t_cross_s: float | None = None  # None: first wave enters at the start
    wave_jitter: float = 0.03  # relative jitter of generated periods and speeds
    nu: float = 0.5
    tau_r_over_g: float = 0.5
    sigma_r_over_g: float = 0.1
    chevron_deg: float = 32.0  # '+' zone arms sweep back by this angle (V shape, rounded apex)
    wrinkle_period_px: float = 6.0
    wrinkle_contrast: float = 0.45  # fraction of the contact-detached contrast
    wake_strength: float = 0.35  # darkening of wake patches just behind a '+' zone
    wake_decay_frames: float = 25.0
    wake_patchiness: float = 0.45  # fraction of the wake area that is patchy
    # material and particles
    texture_contrast: float = 0.05  # relative std of the polymer texture in contact
    texture_scale_px: float = 3.5  # typical feature size of the polymer texture
    marker_density: float = 1.2  # black markers per 10 000 px of material
    dirt_density: float = 3.0  # small dirt particles per 10 000 px
    glass_dust_density: float = 1.0  # static dust on the glass per 10 000 px
    marker_radius_px: tuple[float, float] = (2.0, 7.0)
    # scene levels, fraction of the full-scale signal above the black level
    background_level: float = 0.16
    contact_level: float = 0.58
    detached_level: float = 0.20
    # camera
    black_level_dn: float = 100.0
    gain_e_per_dn: float = 9.0  # electrons per DN (dimax-like: 36 ke- full well / 12 bit)
    read_noise_dn: float = 2.3
    snr: float | None = None
    noise_mode: str = "gain"  # or "light"
    read_noise_fraction: float = 0.25  # share of the variance from read noise when snr is set
    vignetting: float = 0.25  # relative fall-off at the image corners
    illumination_gradient: float = 0.06  # relative linear ramp of the LED backlight across the view
    flicker: float = 0.03  # relative amplitude of the slow global flicker
    flicker_hz: float = 6.0
    hot_pixel_fraction: float = 2e-4
    column_noise_dn: float = 0.8  # fixed-pattern column offsets (std)
    psf_sigma_px: float = 0.7  # optical blur (Gaussian PSF sigma, px)
    jitter_px: float = 0.0  # rms camera vibration along x (half of it along y), px
    bit_depth: int = 12
    msb_aligned: bool = False
    timestamps: bool = False
    start_datetime: str = "2026-03-14T09:26:53.000000"
    counter_start: int = 1
    dropped_frames: int | Sequence[int] = 0  # count, or ideal indices that go missing
    seed: int = 0
    description: str = ""

    # ----------------------------------------------------------------- checks
    def validate(self) -> "SynthConfig":
        """Raise :class:`~pipeline.errors.ParameterError` on an invalid value; return self."""
        pos = check_positive
        for name in ("width", "height", "n_frames"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ParameterError(name, f"must be a positive integer, got {v!r}")
        if self.width < 16 or self.height < 16:
            raise ParameterError("width", "frames must be at least 16 x 16 pixels")
        pos("pixel_size_m", self.pixel_size_m)
        pos("frame_interval_s", self.frame_interval_s)
        if self.exposure_s is not None:
            e = pos("exposure_s", self.exposure_s)
            if e > self.frame_interval_s * (1 + 1e-9):
                raise ParameterError("exposure_s", "exposure cannot exceed the frame interval")
        pos("v0_m_s", self.v0_m_s)
        if self.sliding_direction not in ("+x", "-x"):
            raise ParameterError("sliding_direction", f"must be '+x' or '-x', got {self.sliding_direction!r}")
        if not 0.0 <= self.nu <= 0.5:
            raise ParameterError("nu", f"Poisson ratio must lie in [0, 0.5], got {self.nu!r}")
        if abs(self.strip_tilt_deg) > 20:
            raise ParameterError("strip_tilt_deg", "tilt beyond 20 degrees is not a line contact along x")
        if self.wave_branch not in ("+", "-", "both"):
            raise ParameterError("wave_branch", f"must be '+', '-' or 'both', got {self.wave_branch!r}")
        if self.n_waves < 0:
            raise ParameterError("n_waves", "must be >= 0")
        if self.bit_depth not in range(8, 17):
            raise ParameterError("bit_depth", f"must be 8..16 for uint16 data, got {self.bit_depth!r}")
        if self.snr is not None:
            s = pos("snr", self.snr)
            if s < 0.5:
                raise ParameterError("snr", "SNR below 0.5 is not a recording")
        if self.noise_mode not in ("gain", "light"):
            raise ParameterError("noise_mode", "must be 'gain' or 'light'")
        if not self.contact_level > self.detached_level >= 0:
            raise ParameterError("contact_level", "contact must be brighter than the detached zone")
        if self.contact_level + self.black_level_dn / (2 ** self.bit_depth) > 0.95:
            raise ParameterError("contact_level", "contact level leaves no headroom below saturation")
        for name in ("gain_e_per_dn", "wave_dx_m", "strip_edge_px", "texture_scale_px"):
            pos(name, getattr(self, name))
        for name in ("read_noise_dn", "vignetting", "flicker", "hot_pixel_fraction", "texture_contrast",
                     "psf_sigma_px", "jitter_px", "illumination_gradient",
                     "marker_density", "dirt_density", "glass_dust_density", "wake_strength",
                     "black_level_dn", "column_noise_dn"):
            pos(name, getattr(self, name), allow_zero=True)
        if self.vignetting >= 0.9:
            raise ParameterError("vignetting", "must be < 0.9")
        if self.steady_sliding and (self.waves or self.n_waves):
            raise ParameterError("steady_sliding", "steady sliding has no waves; drop waves/n_waves")
        return self

    @property
    def exposure(self) -> float:
        return self.frame_interval_s if self.exposure_s is None else float(self.exposure_s)

    @property
    def direction_sign(self) -> int:
        return 1 if self.sliding_direction == "+x" else -1

    def dropped_indices(self) -> np.ndarray:
        """Ideal frame indices that are missing from the output (sorted)."""
        d = self.dropped_frames
        if isinstance(d, (int, np.integer)):
            if d < 0:
                raise ParameterError("dropped_frames", "must be >= 0")
            if d == 0:
                return np.zeros(0, dtype=np.int64)
            rng = np.random.default_rng([int(self.seed), 99])
            n_ideal = self.n_frames + int(d)
            # never drop the first or last ideal frame: a gap is then visible in the counter
            idx = rng.choice(np.arange(1, n_ideal - 1), size=int(d), replace=False)
            return np.sort(idx.astype(np.int64))
        idx = np.unique(np.asarray(list(d), dtype=np.int64))
        if idx.size and (idx.min() < 0 or idx.max() >= self.n_frames + idx.size):
            raise ParameterError("dropped_frames", "dropped ideal indices out of range")
        return idx

    def ideal_indices(self) -> np.ndarray:
        """Ideal (camera) index of each output frame."""
        drop = self.dropped_indices()
        keep = np.setdiff1d(np.arange(self.n_frames + drop.size), drop)
        return keep

    @classmethod
    def from_dict(cls, d: dict) -> "SynthConfig":
        """Rebuild a config from :meth:`to_dict` output (e.g. ``truth.json["config"]``).

        Examples
        --------
        >>> cfg = SynthConfig(n_waves=1, seed=4)
        >>> SynthConfig.from_dict(cfg.to_dict()) == cfg
        True
        """
        d = dict(d)
        known = {f for f in cls.__dataclass_fields__}
        unknown = set(d) - known
        if unknown:
            raise ParameterError(sorted(unknown)[0], "not a SynthConfig field")
        if d.get("waves") is not None:
            d["waves"] = [w if isinstance(w, WaveSpec) else WaveSpec(**w) for w in d["waves"]]
        if "marker_radius_px" in d:
            d["marker_radius_px"] = tuple(d["marker_radius_px"])
        return cls(**d)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["waves"] = None if self.waves is None else [asdict(w) for w in self.waves]
        if not isinstance(self.dropped_frames, (int, np.integer)):
            d["dropped_frames"] = [int(i) for i in self.dropped_frames]
        d["marker_radius_px"] = list(self.marker_radius_px)
        return d


