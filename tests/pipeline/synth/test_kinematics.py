"""Kinematics of the rendered waves (pipeline.synth.kinematics): zones move with c, the material slips by Δx.

Every check measures the rendered frames with simple, independent image
operations (half-maximum edges, a sliding dark window, phase correlation)
and compares with ``truth`` or the configuration — never with the renderer's
internal fields.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import uniform_filter1d
from skimage.registration import phase_cross_correlation

from pipeline.synth import SynthConfig, WaveSpec, render


PX = 2.8e-6


def _cfg(**kw):
    base = dict(width=256, height=64, n_frames=40, frame_interval_s=5e-4, exposure_s=1e-4, v0_m_s=0.5e-3, seed=5)
    base.update(kw)
    return SynthConfig(**base)


def test_zone_moves_the_right_way_with_minus_x_sliding():
    """With V0 along -x a '+' wave moves towards -x in the image (truth vx < 0) and the frames agree."""
    cfg = _cfg(n_frames=30, waves=[WaveSpec("+", 0.05, 20e-6, t_cross_s=0.007)], sliding_direction="-x",
               marker_density=0, dirt_density=0, wake_strength=0.0)
    frames, truth = render(cfg)
    wv = truth["waves"][0]
    assert wv["x_law"]["vx_px_s"] < 0
    xs = wv["x_centre_px_by_frame"]
    js = sorted(int(j) for j in xs)
    assert xs[js[0]] > xs[js[-1]]
    ref = np.median(frames.astype(float), axis=0)
    yc = int(round(truth["strip"]["centre_row_at_centre_column"]))
    j = js[len(js) // 2]
    prof = uniform_filter1d(frames[j, yc - 2:yc + 3].mean(0) / ref[yc - 2:yc + 3].mean(0), 7)
    assert abs(np.argmin(prof) - xs[j]) <= 2


def _shift(a, b, rows):
    """Sub-pixel x shift of b relative to a in a band of rows (high-passed)."""
    from scipy.ndimage import gaussian_filter

    def prep(f):
        f = f[rows[0]:rows[1]].astype(float)
        f = f - gaussian_filter(f, 6)
        return f * np.hanning(f.shape[1])[None, :]

    shift, _, _ = phase_cross_correlation(prep(a), prep(b), upsample_factor=50, normalization=None)
    return -shift[1]


@pytest.mark.parametrize("branch, c", [("+", 0.08), ("-", -0.04)])
def test_material_slips_by_dx_after_a_wave_and_not_between(branch, c):
    """Phase correlation of the strip: shift 0 between waves, exactly dx (<= 0.1 px) across one."""
    dx = 22.4e-6  # 8 px
    cfg = _cfg(n_frames=60, waves=[WaveSpec(branch, c, dx, t_cross_s=0.015)], wake_strength=0.0,
               glass_dust_density=0, marker_density=3.0, dirt_density=6.0)
    frames, truth = render(cfg)
    wv = truth["waves"][0]
    top = int(math.ceil(max(truth["strip"]["top_row_by_column"]))) + 3
    bot = int(math.floor(min(truth["strip"]["bottom_row_by_column"]))) - 3
    f0, f1 = wv["frame_first"], wv["frame_last"]
    assert f0 >= 4 and f1 <= cfg.n_frames - 5
    before = frames[: f0 - 1].astype(float).mean(0)
    before2 = frames[: (f0 - 1) // 2].astype(float).mean(0)
    after = frames[f1 + 2:].astype(float).mean(0)
    assert abs(_shift(before2, frames[f0 - 2], (top, bot))) < 0.1
    s = _shift(before, after, (top, bot))
    assert abs(s - dx / PX) < 0.1, s
    assert abs(truth["slip_at_centre_um_by_frame"][-1] - dx * 1e6) < 1e-6


def test_sticking_recording_has_no_motion_and_steady_sliding_moves_at_v0():
    cfg = _cfg(n_frames=30, frame_interval_s=1e-3, exposure_s=5e-4)
    frames, truth = render(cfg)
    assert truth["n_waves"] == 0 and truth["motion"] == "sticking"
    top = int(truth["strip"]["top_row_by_column"][0]) + 4
    bot = int(truth["strip"]["bottom_row_by_column"][0]) - 4
    assert abs(_shift(frames[0], frames[-1], (top, bot))) < 0.05
    v0 = 2e-3  # 2 mm/s: 29 ms -> 58 um = 20.7 px
    cfg2 = _cfg(n_frames=30, frame_interval_s=1e-3, exposure_s=5e-4, steady_sliding=True, v0_m_s=v0)
    frames2, truth2 = render(cfg2)
    assert truth2["motion"] == "steady"
    s = _shift(frames2[0], frames2[-1], (top, bot))
    assert abs(s - v0 * 29e-3 / PX) < 0.1, s


def test_motion_blur_widens_a_fast_zone():
    """A zone moving L px during the exposure is box-averaged: area (darkness x width) kept, width ~ max(W, L).

    Convolving a box of width W with a box of length L > W gives a trapezoid of
    area W and height W/L, so its equivalent width (area / height) is L.
    """
    common = dict(n_frames=16, marker_density=0, dirt_density=0, wake_strength=0.0, wrinkle_contrast=0.0,
                  frame_interval_s=1e-3, glass_dust_density=0, texture_contrast=0.0)
    fast = [WaveSpec("-", -0.05, 14e-6, t_cross_s=0.008)]  # 17.9 px per ms
    widths, areas = [], []
    for exp_s in (1e-5, 1e-3):
        frames, truth = render(_cfg(waves=fast, exposure_s=exp_s, **common))
        wv = truth["waves"][0]
        ref = np.median(frames.astype(float), axis=0)
        yc = int(round(truth["strip"]["centre_row_at_centre_column"]))
        j = min(wv["x_centre_px_by_frame"], key=lambda k: abs(wv["x_centre_px_by_frame"][k] - 128))
        prof = 1 - frames[int(j), yc - 1:yc + 2].mean(0) / ref[yc - 1:yc + 2].mean(0)
        near = np.abs(np.arange(prof.size) - wv["x_centre_px_by_frame"][j])
        height = prof[near <= (1.0 if exp_s < 1e-4 else 4.0)].mean()  # the plateau, robust to noise
        area = prof[near <= 20].sum()
        widths.append(area / height)  # equivalent width
        areas.append(area)
    assert abs(widths[0] - 5.0) < 1.0  # W = 5 px, sharp
    assert abs(widths[1] - 17.86) < 1.5  # L = 0.05 m/s * 1 ms / 2.8 um
    assert abs(areas[1] / areas[0] - 1) < 0.1


def test_wave_nucleating_and_stopping_inside_the_view():
    """Material slips by dx only between the nucleation and end columns; the zone is absent before nucleation."""
    dx = 19.6e-6  # 7 px
    wave = WaveSpec("+", 0.06, dx, t_start_s=0.003, x_start_px=70.0, x_end_px=190.0)
    cfg = _cfg(n_frames=50, waves=[wave], wake_strength=0.0, glass_dust_density=0, marker_density=3.0,
               dirt_density=8.0)
    frames, truth = render(cfg)
    wv = truth["waves"][0]
    assert wv["x_start_px"] == 70.0 and wv["x_end_px"] == 190.0 and not wv["crosses_whole_view"]
    t = np.array(truth["frame_times_s"])
    assert t[wv["frame_first"]] + cfg.exposure >= 0.003 - 1e-9  # not visible before nucleation
    xs = list(wv["x_centre_px_by_frame"].values())
    assert min(xs) >= 70.0 - 1e-9 and max(xs) <= 190.0 + 1e-9
    top = int(math.ceil(max(truth["strip"]["top_row_by_column"]))) + 3
    bot = int(math.floor(min(truth["strip"]["bottom_row_by_column"]))) - 3
    before = frames[: wv["frame_first"] - 1].astype(float).mean(0)
    after = frames[wv["frame_last"] + 4:].astype(float).mean(0)
    # columns well away from the scars at 70 and 190 (which relax to 3 zone widths)
    up, mid, down = (slice(0, 45), slice(95, 165), slice(215, 256))
    for sl, expected in ((up, 0.0), (mid, dx / PX), (down, 0.0)):
        s = _shift(before[:, sl], after[:, sl], (top, bot))
        assert abs(s - expected) < 0.15, (sl, s, expected)


@pytest.mark.parametrize("length", [0.0, 3.0, 12.0])
def test_blurred_box_is_the_time_average_of_the_moving_box(length):
    """The closed-form exposure average equals a midpoint-rule average of 4000 shifted erf boxes.

    Tolerance 1e-5: the midpoint rule errs by at most L² max|f''| / (24 N²) < 1e-6 here (|f''| <= 1/σ²).
    """
    from scipy.special import erf

    from pipeline.synth.kinematics import blurred_box

    s = np.linspace(-20, 20, 401)
    half, sigma = 4.0, 0.9
    n = 4000
    shifts = -length / 2 + (np.arange(n) + 0.5) * length / n if length else np.zeros(1)
    k = sigma * math.sqrt(2)
    brute = np.mean([0.5 * (erf((s - d + half) / k) - erf((s - d - half) / k)) for d in shifts], axis=0)
    assert np.max(np.abs(blurred_box(s, half, sigma, length) - brute)) < 1e-5


def test_wave_slip_law_is_zero_ahead_one_behind_and_frozen_at_nucleation():
    """A '+' wave nucleating at ξ = 0: before it nothing slips; later, 1 between the start and the zone, 0 elsewhere."""
    from pipeline.synth.kinematics import Wave

    r = np.linspace(-1, 1, 11)
    w = Wave(0, "+", 0.1, 20e-6, 20e-6, t_cross_s=0.0, tau_r_over_g=0.5, speed_px_s=1000.0, dx_px=7.0, zone_px=7.0,
             profile_r=r, profile_u=(1 - r) / 2, xi_birth=0.0, xi_death=math.inf, fade_s=0.0)
    xi = np.array([-50.0, -20.0, 30.0, 80.0])   # the nucleation scar relaxes to 3 zone widths (±10.5 px)
    assert np.array_equal(w.slip_at(xi, -0.01), np.zeros(4))          # not nucleated yet
    u = w.slip_at(xi, 0.05)                                            # zone centre at ξ = 50
    np.testing.assert_allclose(u, [0.0, 0.0, 1.0, 0.0], atol=1e-12)
