"""Scene model of the forward renderer: contact strip, material, waves, slip.

Geometry (as in the experiment of Ansari & Viswanathan): a cylindrical glass
lens presses on a PDMS block along a line; the camera looks through the glass
at the interface. In the image the adhesive contact is a *light* strip along x
on a *dark* background (non-contact). The PDMS surface carries a fine,
band-limited polymer texture and sparse black marker and dirt particles; both
are painted into a *material image* indexed by the rest (reference) position of
the material, so they move with it. Dust on the glass does not move.

Kinematics. Between waves the interface sticks. A wave is a detached (dark)
zone of width ``W`` (default the unit slip ``Δx``) whose centre moves at the
signed speed ``c`` along V0. The displacement of the material seen at image
position ``x`` is the theory's interface slip field

    u_x(x, t) = Δx · U(η),   η = k (x − x_c(t)),   k = (2π/Δx) |V0/c|,

where ``U = u_x/Δx`` is :meth:`theory.solve(...).ux_over_dx_eta` (0 ahead of
the wave, 1 behind it, for both branches; the ν = 0.5 closed forms of the
paper, Eqs. incomp_disp_x_P/M, are used while the theory package does not
provide it). The field is evaluated at the image (Eulerian) position, i.e. a
pixel shows the material whose rest position is ``x − u_x(x, t)``; this is what
a space–time diagram at a fixed pixel records, and it keeps the map one-to-one
outside the detached zone. Waves repeat at ``n = V0/Δx`` so one cycle slips
the interface by Δx.

Appearance of the two branches (paper, Fig. dWaveFrames): '+' (Schallamach)
waves are V-shaped (chevron, apex leading at mid-strip) detached zones with
wrinkles (dark/light stripes along the motion) and an imperfect wake of
patchy partial contact that re-adheres over some tens of frames; '−'
(separation) waves are smooth lens-shaped dark zones with complete
re-adhesion.

Kinematic note. With the detached zone exactly Δx wide, the '−' branch
cannot be one-to-one: material ahead (rest) and behind (slipped by Δx) meet
at the zone's two edges, so the zone holds no material of its own. The image
still shows the theory's ``u_x(x, t)`` at every fixed pixel; inside the dark
'−' zone the texture is a faint fold of the material at its edges. The '+'
branch is one-to-one (the buckle holds 2Δx of material in Δx).

Everything here is in pixels and seconds internally; the public configuration
(:class:`SynthConfig`) is in SI units.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy.special import erf
from theory import solve

from ..errors import ParameterError

__all__ = [
    "WaveSpec",
    "SynthConfig",
    "Wave",
    "Scene",
    "slip_profile",
    "closed_form_ux_over_dx",
    "DEFAULT_SPEED_M_S",
]

#: a wave that nucleates or stops inside the view leaves the slip step of its
#: profile in the stuck interface; it relaxes to this many zone widths
SCAR_WIDENING = 3.0

#: default wave speed magnitudes by branch, m/s (paper: c+ ~ 0.1 m/s, c- < c+)
DEFAULT_SPEED_M_S = {"+": 0.1, "-": 0.03}


# --------------------------------------------------------------------------- config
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
    number, else :class:`~pipeline.errors.ParameterError` naming ``name``."""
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


# --------------------------------------------------------------------------- slip profile
def closed_form_ux_over_dx(eta: np.ndarray, v0_over_c: float, tau_r_over_g: float) -> np.ndarray:
    """ν = 0.5 closed form of u_x/Δx across one wave (paper Eqs. incomp_disp_x_P/M).

    ``c`` is read as ``|c|`` in the formulas so both branches rise from 0
    (ahead of the wave) to 1 (behind it): for '+' ahead is η > α, for '−'
    ahead is η < −α.

    Parameters
    ----------
    eta : array
        Co-moving angle ``η = k (x − c t)`` in (−π, π].
    v0_over_c : float
        Signed V0/c (its sign is the branch).
    tau_r_over_g : float
        Remote shear stress over shear modulus.
    """
    eta = np.asarray(eta, dtype=float)
    r = abs(v0_over_c)
    alpha = math.pi * r
    a = math.tan(alpha / 2)
    p = np.tan(np.clip(eta, -math.pi + 1e-12, math.pi - 1e-12) / 2) / a
    inside = np.abs(p) < 1
    pi_ = np.clip(p, -1 + 1e-15, 1 - 1e-15)
    s = np.sqrt(1 - pi_ ** 2)
    at = np.arctan(pi_ * math.sqrt(1 + a * a) / s)
    th = np.arctanh(a * s / math.sqrt(1 + a * a))
    coef = (1 / r) * tau_r_over_g / 2  # c tau_r / (2 G V0) with |c|
    if v0_over_c > 0:
        u = -(at + coef * th) / math.pi + 0.5
        outside = np.where(p >= 1, 0.0, 1.0)
    else:
        u = (at - coef * th) / math.pi + 0.5
        outside = np.where(p <= -1, 0.0, 1.0)
    return np.where(inside, u, outside)


def slip_profile(branch: str, v0_over_c: float, tau_r_over_g: float, nu: float = 0.5,
                 sigma_r_over_g: float = 0.1, n: int = 801) -> tuple[np.ndarray, np.ndarray, str]:
    """Tabulate ``U = u_x/Δx`` across the detached zone.

    Returns ``(r, U, source)`` with ``r = η/α`` in [−1, 1] (``r = 2 s / W``
    for a position ``s`` from the zone centre along V0), ``U`` monotone
    (made so by a running extremum if the solution is slightly off), and
    the source, ``"theory"`` (:func:`theory.solve`, the exact solution for this ν).
    """
    r = np.linspace(-1.0, 1.0, n)
    alpha = math.pi * abs(v0_over_c)
    eta = r * alpha
    sol = solve(nu=nu, v0_over_c=v0_over_c, tau_r_over_g=tau_r_over_g, sigma_r_over_g=sigma_r_over_g)
    U = np.asarray(sol.ux_over_dx_eta(eta), dtype=float)
    if not np.all(np.isfinite(U)):  # a theory bug must not turn into a quietly different slip
        raise ValueError(f"theory.solve gave a non-finite u_x profile for nu={nu}, v0_over_c={v0_over_c}")
    source = "theory"
    # end values exactly as the boundary conditions say
    if branch == "+":
        U[0], U[-1] = 1.0, 0.0
        U = np.minimum.accumulate(np.clip(U, 0, 1))
    else:
        U[0], U[-1] = 0.0, 1.0
        U = np.maximum.accumulate(np.clip(U, 0, 1))
    return r, U, source


# --------------------------------------------------------------------------- noise fields
def band_limited_noise(rng: np.random.Generator, shape: tuple[int, int], scale_px: float,
                       octave: float = 1.0) -> np.ndarray:
    """Zero-mean, unit-std random field with features of about `scale_px`.

    A Gaussian annulus in the Fourier domain centred on 1/scale (one octave
    wide by default) — a stand-in for the polymer's surface texture.
    """
    h, w = shape
    white = rng.standard_normal(shape)
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    f = np.sqrt(fx ** 2 + fy ** 2)
    f0 = 1.0 / (2.0 * scale_px)
    bw = f0 * octave / 2.355 * 2
    filt = np.exp(-0.5 * ((f - f0) / bw) ** 2)
    out = np.fft.irfft2(np.fft.rfft2(white) * filt, s=shape)
    out -= out.mean()
    sd = out.std()
    return out / sd if sd > 0 else out


def smooth_noise(rng: np.random.Generator, shape: tuple[int, int], scale_px: float) -> np.ndarray:
    """Unit-std low-pass random field (Gaussian spectrum of width 1/scale)."""
    h, w = shape
    white = rng.standard_normal(shape)
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    filt = np.exp(-0.5 * (fx ** 2 + fy ** 2) * (2 * math.pi * scale_px) ** 2)
    out = np.fft.irfft2(np.fft.rfft2(white) * filt, s=shape)
    out -= out.mean()
    sd = out.std()
    return out / sd if sd > 0 else out


def _paint_particles(canvas: np.ndarray, rng: np.random.Generator, n: int, radius: tuple[float, float],
                     darkness: tuple[float, float], y_pdf: Callable[[np.ndarray], np.ndarray] | None,
                     irregular: bool) -> list[dict]:
    """Paint `n` soft dark disks (or blobs) into `canvas` (max-combined darkness)."""
    h, w = canvas.shape
    out = []
    for _ in range(n):
        x0 = rng.uniform(0, w)
        if y_pdf is None:
            y0 = rng.uniform(0, h)
        else:  # rejection sampling along rows
            for _try in range(50):
                y0 = rng.uniform(0, h)
                if rng.uniform() < y_pdf(np.array([y0]))[0]:
                    break
        rad = math.exp(rng.uniform(math.log(radius[0]), math.log(radius[1])))
        dark = rng.uniform(*darkness)
        lobes = [(x0, y0, rad)]
        if irregular:  # dirt: 2-3 overlapping lobes, elongated
            for _k in range(int(rng.integers(1, 3))):
                ang = rng.uniform(0, 2 * math.pi)
                lobes.append((x0 + 0.8 * rad * math.cos(ang), y0 + 0.8 * rad * math.sin(ang),
                              rad * rng.uniform(0.5, 0.9)))
        r_max = max(lr for _, _, lr in lobes) + 2 * rad + 3
        xa, xb = int(max(0, x0 - r_max)), int(min(w, x0 + r_max + 1))
        ya, yb = int(max(0, y0 - r_max)), int(min(h, y0 + r_max + 1))
        if xa >= xb or ya >= yb:
            continue
        yy, xx = np.mgrid[ya:yb, xa:xb]
        blob = np.zeros(yy.shape)
        for lx, ly, lr in lobes:
            d = np.hypot(xx - lx, yy - ly)
            blob = np.maximum(blob, np.clip(lr + 0.5 - d, 0, 1))  # 1-px anti-aliased edge
        canvas[ya:yb, xa:xb] = np.maximum(canvas[ya:yb, xa:xb], dark * blob)
        out.append({"x_px": x0, "y_px": y0, "radius_px": rad, "darkness": dark})
    return out


def _blurred_box(s: np.ndarray, half: np.ndarray | float, sigma: float, length: float) -> np.ndarray:
    """Soft box ``½[erf((s+h)/σ√2) − erf((s−h)/σ√2)]`` averaged over a window `length`.

    Exact time average over the exposure of a zone translating rigidly by
    `length` pixels during it (motion blur), via the antiderivative of erf.
    """
    k = sigma * math.sqrt(2.0)
    if length < 1e-3:
        return 0.5 * (erf((s + half) / k) - erf((s - half) / k))

    def G(u):
        return u * erf(u) + np.exp(-u * u) / math.sqrt(math.pi)

    L2 = length / 2
    val = (G((s + half + L2) / k) - G((s + half - L2) / k) - G((s - half + L2) / k) + G((s - half - L2) / k))
    return np.clip(val * k / (2 * length), 0.0, 1.0)


# --------------------------------------------------------------------------- waves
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
        self.waves = self._build_waves(rng_wave)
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

    def _build_waves(self, rng) -> list[Wave]:
        c = self.cfg
        specs: list[WaveSpec] = []
        duration = c.frame_interval_s * (c.n_frames + self.cfg.dropped_indices().size)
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
                        t = (self.x_mid + 0.5 * c.wave_dx_m / self.px) * self.px / mag + 2 * c.frame_interval_s
                else:
                    t += period * (1 + c.wave_jitter * rng.uniform(-1, 1))
                specs.append(WaveSpec(br, spd, c.wave_dx_m, t_cross_s=t))
        waves = []
        for i, s in enumerate(specs):
            W = s.zone_width_m if s.zone_width_m is not None else s.dx_m
            spd_px = s.c_m_s / self.px
            xi_b = -math.inf if s.branch == "+" else math.inf
            xi_d = -xi_b
            if s.x_start_px is not None:
                xi_b = self.sdir * (float(s.x_start_px) - self.x_mid)
            if s.x_end_px is not None:
                xi_d = self.sdir * (float(s.x_end_px) - self.x_mid)
            if s.t_cross_s is not None:
                tc = float(s.t_cross_s)
            elif s.t_start_s is not None and math.isfinite(xi_b):  # nucleates at x_start at t_start
                tc = float(s.t_start_s) - xi_b / spd_px
            elif s.t_start_s is not None:  # leading edge enters the view at t_start
                tc = float(s.t_start_s) + (self.x_mid + 0.5 + 0.5 * W / self.px) / abs(spd_px)
            else:
                tc = 0.5 * duration
            v0c = c.v0_m_s / s.c_m_s
            if abs(v0c) >= 0.5:
                raise ParameterError("c_m_s", f"wave {i}: |c| = {abs(s.c_m_s)} m/s must exceed 2 V0")
            tau = c.tau_r_over_g if s.tau_r_over_g is None else float(s.tau_r_over_g)
            r, U, src = slip_profile(s.branch, v0c, tau, nu=c.nu, sigma_r_over_g=c.sigma_r_over_g)
            fade = max(2 * c.frame_interval_s, (W / self.px) / abs(spd_px))
            waves.append(Wave(i, s.branch, s.c_m_s, s.dx_m, W, tc, tau, spd_px, s.dx_m / self.px,
                              W / self.px, r, U, src, xi_b, xi_d, fade))
        return waves

    def _chevron(self) -> np.ndarray:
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
        self.markers = _paint_particles(part, rng_part, int(round(c.marker_density * area)),
                                        c.marker_radius_px, (0.7, 0.9), strip_pdf, irregular=False)
        self.dirt = _paint_particles(part, rng_part, int(round(c.dirt_density * area)), (0.8, 2.2),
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
        _paint_particles(dust, rng, int(round(c.glass_dust_density * self.h * self.w / 1e4)), (1.0, 4.0),
                         (0.08, 0.2), None, irregular=True)
        self.glass_dust = dust.astype(np.float32)
        self._dust_factor = 1.0 - self.glass_dust.astype(np.float64)
        self._map_y = np.broadcast_to(np.arange(self.h, dtype=np.float32)[:, None], (self.h, self.w)).copy()
        self._chevron()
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
        lag = self._chevron() if plus else 0.0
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
            A = fade * _blurred_box(s, half, 0.9, blur if moving else 0.0)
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


# --------------------------------------------------------------------------- random configurations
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

    def loguni(a, b):
        return float(math.exp(rng.uniform(math.log(a), math.log(b))))

    for _attempt in range(200):
        dt = float(rng.choice([1e-4, 2e-4, 5e-4, 1e-3]))
        dx = loguni(8e-6, 40e-6)
        speeds = {"+": loguni(0.03, 0.3), "-": loguni(0.01, 0.08)}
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
            v0 = dx / period if n_w > 1 else loguni(0.05e-3, 2e-3)
            if not 0.05e-3 <= v0 <= 2e-3 or any(v0 / speeds[b] >= 0.2 for b in used):
                continue
        else:
            v0 = loguni(0.05e-3, 2e-3)
            period = dx / v0
        break
    else:  # pragma: no cover - the ranges always admit a draw
        raise ParameterError("seed", "could not draw a configuration")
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
        dirt_density=float(rng.uniform(1, 6)), snr=loguni(3.0, 60.0),
        vignetting=float(rng.uniform(0.05, 0.35)), flicker=float(rng.uniform(0.0, 0.05)),
        hot_pixel_fraction=float(rng.uniform(0, 5e-4)), timestamps=bool(rng.uniform() < 0.5),
        msb_aligned=bool(rng.uniform() < 0.2), seed=int(seed),
        description=f"random_config(seed={seed}, branch={branch!r})",
    )
    kw["dropped_frames"] = int(rng.integers(0, 3)) if kw["timestamps"] else 0
    kw.update(overrides)
    return SynthConfig(**kw).validate()
