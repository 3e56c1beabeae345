"""The forward model renders what its truth says.

Every check measures the rendered frames with simple, independent image
operations (half-maximum edges, a sliding dark window, phase correlation)
and compares with ``truth`` — never with the renderer's internal fields.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import uniform_filter1d
from skimage.registration import phase_cross_correlation

from pipeline.synth import SynthConfig, WaveSpec, closed_form_ux_over_dx, render, slip_profile

PX = 2.8e-6


def _cfg(**kw):
    base = dict(width=256, height=64, n_frames=40, frame_interval_s=5e-4, exposure_s=1e-4, v0_m_s=0.5e-3, seed=5)
    base.update(kw)
    return SynthConfig(**base)


# ----------------------------------------------------------------------------- slip profile
@pytest.mark.parametrize("v0_over_c, tau", [(0.005, 0.5), (-0.01, 0.5), (0.1, 1.0), (-0.2, 0.2)])
def test_closed_form_profile_boundary_values_and_monotone(v0_over_c, tau):
    """u_x/dx is 0 ahead and 1 behind the wave, monotone in between (paper Eq. slipBC)."""
    alpha = math.pi * abs(v0_over_c)
    eta = np.linspace(-math.pi, math.pi, 4001)
    u = closed_form_ux_over_dx(eta, v0_over_c, tau)
    ahead = eta > alpha if v0_over_c > 0 else eta < -alpha
    behind = eta < -alpha if v0_over_c > 0 else eta > alpha
    assert np.all(u[ahead] == 0) and np.all(u[behind] == 1)
    inside = np.abs(eta) < alpha
    du = np.diff(u[inside])
    assert np.all(du <= 1e-12) if v0_over_c > 0 else np.all(du >= -1e-12)
    # continuity at the zone edges (the profile becomes vertical but stays bounded)
    assert u[inside].min() > -1e-9 and u[inside].max() < 1 + 1e-9


def test_closed_form_matches_arcsine_limit():
    """For tau_r = 0 the '+' profile is 1/2 - asin(p)/pi with p = tan(eta/2)/tan(alpha/2) (Eq. incomp_disp_x_P)."""
    v0c = 0.01
    alpha = math.pi * v0c
    eta = np.linspace(-0.99 * alpha, 0.99 * alpha, 101)
    p = np.tan(eta / 2) / math.tan(alpha / 2)
    a = math.tan(alpha / 2)
    expected = 0.5 - np.arctan(p * math.sqrt(1 + a * a) / np.sqrt(1 - p * p)) / math.pi
    np.testing.assert_allclose(closed_form_ux_over_dx(eta, v0c, 0.0), expected, atol=1e-12)
    # small-a limit: arcsine law
    np.testing.assert_allclose(expected, 0.5 - np.arcsin(p) / math.pi, atol=1e-4)


def test_slip_profile_table_is_monotone_with_exact_ends():
    for br, v in (("+", 0.004), ("-", -0.004)):
        r, U, src = slip_profile(br, v, 0.5)
        assert src == "theory"
        assert (U[0], U[-1]) == ((1.0, 0.0) if br == "+" else (0.0, 1.0))
        d = np.diff(U)
        assert np.all(d <= 0) if br == "+" else np.all(d >= 0)


# ----------------------------------------------------------------------------- strip
def test_strip_edges_where_truth_says():
    """Half-intensity rows of the time-averaged strip match truth's top/bottom rows within 1 px."""
    cfg = _cfg(n_frames=12, strip_tilt_deg=2.5, strip_bow_px=3.0, marker_density=0, dirt_density=0,
               glass_dust_density=0, vignetting=0.0, hot_pixel_fraction=0, illumination_gradient=0.0)
    frames, truth = render(cfg)
    img = frames.astype(float).mean(0)
    top_t = np.array(truth["strip"]["top_row_by_column"])
    bot_t = np.array(truth["strip"]["bottom_row_by_column"])
    lo = truth["camera"]["background_level_dn"]
    hi = truth["camera"]["contact_level_dn"]
    half = 0.5 * (lo + hi)
    y = np.arange(cfg.height)
    errs = []
    for x in range(8, cfg.width - 8, 8):
        col = uniform_filter1d(img[:, x - 3:x + 4].mean(1), 3)
        above = col > half
        i0 = np.argmax(above)  # first row above half (top edge)
        i1 = len(col) - 1 - np.argmax(above[::-1])  # last row above half (bottom edge)
        # sub-pixel crossing by linear interpolation
        t = y[i0 - 1] + (half - col[i0 - 1]) / (col[i0] - col[i0 - 1])
        b = y[i1] + (col[i1] - half) / (col[i1] - col[i1 + 1])
        errs += [t - top_t[x], b - bot_t[x]]
    errs = np.abs(errs)
    assert errs.max() < 1.0, errs.max()


# ----------------------------------------------------------------------------- zones
@pytest.mark.parametrize("branch, c", [("+", 0.05), ("-", -0.03)])
def test_dark_zone_at_truth_positions(branch, c):
    """The darkest zone-wide window at mid-strip is where truth's x_centre_px_by_frame says (<= 1.5 px)."""
    cfg = _cfg(n_frames=40, waves=[WaveSpec(branch, c, 20e-6, t_cross_s=0.01)], marker_density=0,
               dirt_density=0, glass_dust_density=0, wake_strength=0.0, sliding_direction="+x")
    frames, truth = render(cfg)
    wv = truth["waves"][0]
    ref = np.median(frames.astype(float), axis=0)  # the zone is in each pixel only briefly
    yc = int(round(truth["strip"]["centre_row_at_centre_column"]))
    win = wv["zone_width_px"] + wv["motion_blur_px"]
    checked = 0
    for j_str, x_true in wv["x_centre_px_by_frame"].items():
        j = int(j_str)
        if not 1.5 * win < x_true < cfg.width - 1.5 * win:
            continue  # zone partly outside the view
        ratio = frames[j, yc - 2:yc + 3].astype(float).mean(0) / ref[yc - 2:yc + 3].mean(0)
        prof = uniform_filter1d(ratio, max(3, int(round(win))))
        x_meas = np.argmin(prof)
        # parabolic refinement of the minimum
        if 0 < x_meas < len(prof) - 1:
            a, b, cc = prof[x_meas - 1], prof[x_meas], prof[x_meas + 1]
            x_meas = x_meas + 0.5 * (a - cc) / (a - 2 * b + cc)
        assert abs(x_meas - x_true) <= 1.5, (j, x_meas, x_true)
        checked += 1
    assert checked >= 5
    assert wv["c_m_s"] == c and wv["branch"] == branch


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


# ----------------------------------------------------------------------------- slip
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


def test_profile_from_theory_matches_the_closed_form_at_nu_half():
    """Two independent implementations: theory.solve (Riemann-Hilbert) and the paper's nu=0.5 closed form."""
    r, U, src = slip_profile("+", 0.004, 0.5, nu=0.5, sigma_r_over_g=0.1)
    if src != "theory":
        pytest.skip("theory.solve does not provide ux_over_dx_eta")  # pragma: no cover
    eta = r * math.pi * 0.004
    np.testing.assert_allclose(U[1:-1], closed_form_ux_over_dx(eta, 0.004, 0.5)[1:-1], atol=1e-6)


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


def test_detached_truth_mask_sits_on_the_dark_zone():
    """iter_detached's mask: centroid at mid-strip on truth's x_centre; zero outside the strip."""
    from pipeline.synth import iter_detached, strip_fraction

    cfg = _cfg(n_frames=20, waves=[WaveSpec("-", -0.03, 20e-6, t_cross_s=0.005)])
    _, truth = render(cfg)
    wv = truth["waves"][0]
    yc = int(round(truth["strip"]["centre_row_at_centre_column"]))
    strip = strip_fraction(cfg)
    for j, det in enumerate(iter_detached(cfg)):
        assert det.min() >= 0 and det.max() <= 1 and np.all(det <= strip + 1e-6)
        x = wv["x_centre_px_by_frame"].get(j)
        if x is not None and 10 < x < cfg.width - 10:
            row = det[yc]
            assert abs((row * np.arange(cfg.width)).sum() / row.sum() - x) < 0.3
            assert abs(row.sum() - wv["zone_width_px"]) < 0.3  # a zone of width W, fully detached


def test_camera_jitter_moves_everything_by_the_truth_shift():
    """With vibration the whole image (strip, dust, material) shifts by truth's camera_shift_px_by_frame."""
    cfg = _cfg(n_frames=8, jitter_px=1.5, snr=None)
    frames, truth = render(cfg)
    shifts = np.array(truth["camera_shift_px_by_frame"])
    top = int(truth["strip"]["top_row_by_column"][0]) + 4
    bot = int(truth["strip"]["bottom_row_by_column"][0]) - 4
    for j in (3, 7):
        s = _shift(frames[0], frames[j], (top, bot))
        assert abs(s - (shifts[j, 0] - shifts[0, 0])) < 0.1


def test_random_configs_are_plausible():
    """Drawn configurations stay in the experiment's ranges and their waves are measurable (truth only, no render)."""
    from pipeline.synth import build, random_config

    kinds = set()
    for seed in range(25):
        cfg = random_config(seed, max_frames=300)
        _, _, truth = build(cfg)
        kinds.add(truth["motion"])
        assert 0.05e-3 <= cfg.v0_m_s <= 2e-3 and 3 <= cfg.snr <= 60 and cfg.n_frames <= 300
        for w in truth["waves"]:
            assert w["n_frames_visible"] >= 8 and w["crosses_whole_view"]
            assert (w["c_m_s"] > 0) == (w["branch"] == "+")
            assert abs(w["v0_over_c"]) < 0.2
    assert kinds == {"waves", "sticking", "steady"}
    assert all(w.branch == "-" for w in random_config(1, branch="-").waves)
    assert random_config(1, branch="none").waves == []
