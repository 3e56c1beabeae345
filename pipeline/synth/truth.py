"""The ground truth of a synthetic recording (what ``truth.json`` holds).

Conventions
-----------
* Frame indices are *output* indices (position in the written recording,
  0-based); ``frame_ideal_index`` gives the camera's index, which differs
  after dropped frames.
* ``frame_times_s[j]`` is the exposure start of output frame j (what the PCO
  timestamp records), relative to the first ideal frame. Frame j shows the
  scene averaged over ``[t_j, t_j + exposure_s]``.
* A wave's zone centre (mid-strip row; the apex of a '+' chevron) is at image
  column ``x_centre_px(t) = x0_px + vx_px_s * (t − t_cross_s)`` (``x0_px`` the
  centre column of the view); its apparent position in frame j is that law at
  mid-exposure, listed in ``x_centre_px_by_frame``.
* ``c_m_s`` is signed along V0 (> 0: '+' branch); ``vx_px_s`` is signed along
  the image x axis.
* ``tau_r_over_g`` of a wave is the τ_r/G its slip profile was drawn with; when
  a shear-force trace is written (``write(..., shear_force=...)``),
  ``truth["shear_force"]`` holds its model (G, contact area and length, block
  height, sensor noise) and, per wave, that τ_r/G, the force when the wave
  enters the contact and the stress it releases (:mod:`pipeline.synth.force`).
"""
from __future__ import annotations

import math

import numpy as np

from .. import __version__

__all__ = ["build_truth"]


def _admissible(v0_over_c: float, tau: float, nu: float, sigma: float):
    """The theory's verdict on the wave's parameters (None if unavailable)."""
    try:
        from theory import existence  # type: ignore

        return bool(existence.is_admissible(v0_over_c, tau, nu=nu, sigma_r_over_g=sigma))
    except Exception:  # the theory package is optional for rendering
        return None


def _wave_entry(scene, wv, t_start: np.ndarray, t_mid: np.ndarray, lag_max: float) -> dict:
    """The truth of one wave: parameters, the frames it is visible in, its laws of motion and slip."""
    cfg = scene.cfg
    px = scene.px
    dt = cfg.frame_interval_s
    T = cfg.exposure
    view_lo, view_hi = -scene.x_mid - 0.5, scene.x_mid + 0.5
    xi = wv.xi_zone(t_mid)
    fade = wv.fade(t_mid)
    blur = abs(wv.speed_px_s) * T
    back = wv.zone_px / 2 + blur / 2 + (lag_max if wv.branch == "+" else 0.0)
    front = wv.zone_px / 2 + blur / 2
    # extent along V0: '+' moves +xi (front ahead), '-' moves -xi (front at low xi)
    if wv.branch == "+":
        lo, hi = xi - back, xi + front
    else:
        lo, hi = xi - front, xi + front
    vis = (hi >= view_lo) & (lo <= view_hi) & (fade > 0.05)
    idx = np.flatnonzero(vis)
    x_img = scene.x_mid + scene.sdir * xi
    vx = scene.sdir * wv.speed_px_s
    t_cross = wv.t_cross_s
    return {
        "wave_id": wv.wave_id,
        "branch": wv.branch,
        "c_m_s": wv.c_m_s,
        "dx_m": wv.dx_m,
        "dx_um": wv.dx_m * 1e6,
        "dx_px": wv.dx_px,
        "zone_width_m": wv.zone_width_m,
        "zone_width_um": wv.zone_width_m * 1e6,
        "zone_width_px": wv.zone_px,
        "v0_over_c": cfg.v0_m_s / wv.c_m_s,
        "tau_r_over_g": wv.tau_r_over_g,
        "nu": cfg.nu,
        "slip_profile_source": wv.profile_source,
        "frame_first": int(idx[0]) if idx.size else None,
        "frame_last": int(idx[-1]) if idx.size else None,
        "n_frames_visible": int(idx.size),
        "t_first_s": float(t_start[idx[0]]) if idx.size else None,
        "t_last_s": float(t_start[idx[-1]]) if idx.size else None,
        "t_cross_centre_s": float(t_cross),
        "speed_px_per_frame": abs(wv.speed_px_s) * dt,
        "motion_blur_px": blur,
        "x_law": {
            "formula": "x_centre_px = x0_px + vx_px_s * (t_s - t_cross_s)",
            "x0_px": scene.x_mid,
            "vx_px_s": vx,
            "vx_m_s": vx * px,
            "t_cross_s": float(t_cross),
            "row": "mid-strip centre line (apex of a '+' chevron)",
            "time": "physical time; frame j shows the average over [t_j, t_j + exposure_s]",
        },
        "x_centre_px_by_frame": {int(j): float(x_img[j]) for j in idx},
        "x_start_px": None if not math.isfinite(wv.xi_birth) else scene.x_mid + scene.sdir * wv.xi_birth,
        "x_end_px": None if not math.isfinite(wv.xi_death) else scene.x_mid + scene.sdir * wv.xi_death,
        "t_nucleation_s": wv.t_birth if math.isfinite(wv.t_birth) else None,
        "t_end_s": wv.t_death if math.isfinite(wv.t_death) else None,
        "crosses_whole_view": bool(abs(wv.xi_birth) > scene.x_mid + wv.zone_px
                                   and abs(wv.xi_death) > scene.x_mid + wv.zone_px),
        "theory_admissible": _admissible(cfg.v0_m_s / wv.c_m_s, wv.tau_r_over_g, cfg.nu, cfg.sigma_r_over_g),
        "chevron_lag_px_at_strip_edge": lag_max if wv.branch == "+" else 0.0,
        "chevron_law": ("lag_px(q) = tan(chevron_deg) * half_width_px * (sqrt(q^2 + 0.04) - 0.2) / "
                        "(sqrt(1.04) - 0.2), q = row offset from the centre line / half width; the zone "
                        "at row q is centred lag_px behind the mid-strip centre (along V0)")
        if wv.branch == "+" else None,
        "slip_law": ("u_x(x, t) = dx * U(r), r = 2 (xi - xi_c(t) + lag) / zone_width_px, xi = image x "
                     "along V0 from the centre column: the displacement of the material seen at pixel x "
                     "(theory's u_x/dx with eta = alpha r, alpha = pi |V0/c|)"),
        "slip_profile": {"r": wv.profile_r[::20].tolist(), "U": wv.profile_u[::20].tolist()},
        "shape": "chevron, wrinkled, patchy wake" if wv.branch == "+" else "lens, smooth, full re-adhesion",
    }


def _slip_at_centre_px(scene, t_mid: np.ndarray) -> np.ndarray:
    """Material slip along V0 (px) at the view centre, mid-strip row, per output frame."""
    cfg = scene.cfg
    slip = np.zeros(len(t_mid))
    for wv in scene.waves:
        slip += wv.dx_px * np.array([float(wv.slip_at(0.0, t)) for t in t_mid])
    if cfg.steady_sliding:
        slip += cfg.v0_m_s * t_mid / scene.px
    return slip


def _strip_entry(scene) -> dict:
    """The contact strip's geometry (rows of its half-intensity edges per column)."""
    cfg = scene.cfg
    px = scene.px
    return {
        "centre_row_at_centre_column": scene.strip_centre0,
        "width_px": scene.strip_width,
        "width_um": scene.strip_width * px * 1e6,
        "tilt_deg": cfg.strip_tilt_deg,
        "bow_px": cfg.strip_bow_px,
        "edge_sigma_px": cfg.strip_edge_px,
        "centre_row_by_column": scene.strip_yc.tolist(),
        "top_row_by_column": (scene.strip_yc - scene.strip_hw).tolist(),
        "bottom_row_by_column": (scene.strip_yc + scene.strip_hw).tolist(),
        "note": "rows of the half-intensity edges; the strip is the light adhesive contact",
    }


def build_truth(scene, camera) -> dict:
    """Assemble the truth dictionary of a scene rendered by a camera."""
    cfg = scene.cfg
    px = scene.px
    dt = cfg.frame_interval_s
    T = cfg.exposure
    ideal = cfg.ideal_indices()
    t_start = ideal * dt
    t_mid = t_start + 0.5 * T
    n_out = len(ideal)

    # chevron lag inside the strip (|q| <= 1)
    lag = scene.chevron_lag()
    in_strip = np.abs(scene.q) <= 1
    lag_max = float(lag[in_strip].max()) if np.any(in_strip) else 0.0
    waves = [_wave_entry(scene, wv, t_start, t_mid, lag_max) for wv in scene.waves]
    slip = _slip_at_centre_px(scene, t_mid)
    strip = _strip_entry(scene)
    n_plus = sum(1 for w in scene.waves if w.branch == "+")
    n_minus = len(scene.waves) - n_plus
    truth = {
        "generator": f"detwave {__version__} pipeline.synth",
        "seed": cfg.seed,
        "pixel_size_m": px,
        "pixel_size_um": px * 1e6,
        "frame_interval_s": dt,
        "frame_interval_ms": dt * 1e3,
        "exposure_s": T,
        "v0_m_s": cfg.v0_m_s,
        "v0_mm_s": cfg.v0_m_s * 1e3,
        "sliding_direction": cfg.sliding_direction,
        "shape": [n_out, cfg.height, cfg.width],
        "bit_depth": cfg.bit_depth,
        "msb_aligned": cfg.msb_aligned,
        "dtype": "uint16",
        "timestamps": cfg.timestamps,
        "timestamp_pixels": [[0, k] for k in range(14)] if cfg.timestamps else [],
        "steady_sliding": cfg.steady_sliding,
        "motion": "steady" if cfg.steady_sliding else ("waves" if scene.waves else "sticking"),
        "n_waves": len(scene.waves),
        "n_plus": n_plus,
        "n_minus": n_minus,
        "wave_frequency_hz": {
            br: (cfg.v0_m_s / np.mean([w.dx_m for w in scene.waves if w.branch == br]))
            for br in ("+", "-") if any(w.branch == br for w in scene.waves)
        },
        "strip": strip,
        "waves": waves,
        "frame_times_s": t_start.tolist(),
        "frame_ideal_index": ideal.tolist(),
        "frame_counter": [camera.counter(int(i)) for i in ideal] if cfg.timestamps else None,
        "dropped_frames_ideal": cfg.dropped_indices().tolist(),
        "start_datetime": cfg.start_datetime,
        "slip_at_centre_um_by_frame": (slip * px * 1e6).tolist(),
        "camera_shift_px_by_frame": [list(scene.jitter(float(t))) for t in t_mid] if cfg.jitter_px > 0 else None,
        "psf_sigma_px": cfg.psf_sigma_px,
        "markers": [{"x_rest_px": m["x_px"], "y_px": m["y_px"], "radius_px": m["radius_px"]}
                    for m in scene.markers if -20 <= m["x_px"] <= cfg.width + 20],
        "camera": camera.summary(),
        "config": cfg.to_dict(),
    }
    return truth
