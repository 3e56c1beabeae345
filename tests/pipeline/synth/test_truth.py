"""The truth of a rendered recording (pipeline.synth.truth): positions, shifts and laws the frames obey.

Every check measures the rendered frames with simple, independent image
operations (half-maximum edges, a sliding dark window, phase correlation)
and compares with ``truth`` or the configuration — never with the renderer's
internal fields.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import uniform_filter1d
from skimage.registration import phase_cross_correlation

from pipeline.synth import SynthConfig, WaveSpec, render


def _cfg(**kw):
    base = dict(width=256, height=64, n_frames=40, frame_interval_s=5e-4, exposure_s=1e-4, v0_m_s=0.5e-3, seed=5)
    base.update(kw)
    return SynthConfig(**base)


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


def _shift(a, b, rows):
    """Sub-pixel x shift of b relative to a in a band of rows (high-passed)."""
    from scipy.ndimage import gaussian_filter

    def prep(f):
        f = f[rows[0]:rows[1]].astype(float)
        f = f - gaussian_filter(f, 6)
        return f * np.hanning(f.shape[1])[None, :]

    shift, _, _ = phase_cross_correlation(prep(a), prep(b), upsample_factor=50, normalization=None)
    return -shift[1]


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


def test_per_frame_positions_follow_the_stated_law_and_the_slip_adds_up():
    """x_centre_px_by_frame is the truth's own x_law at mid-exposure; the centre slips by Σ Δx of the waves passed.

    Both are identities between fields of truth.json that a user relies on
    separately (1e-9 px: rounding only).
    """
    cfg = _cfg(waves=[WaveSpec("+", 0.05, 20e-6, t_cross_s=6e-3), WaveSpec("-", -0.03, 30e-6, t_cross_s=1.2e-2)],
               sliding_direction="-x")
    _, truth = render(cfg)
    times = np.asarray(truth["frame_times_s"])
    for w in truth["waves"]:
        law = w["x_law"]
        frames = sorted(w["x_centre_px_by_frame"])
        assert len(frames) == w["n_frames_visible"] and frames[0] == w["frame_first"] and frames[-1] == w["frame_last"]
        for j in frames:
            t_mid = times[j] + 0.5 * truth["exposure_s"]
            assert w["x_centre_px_by_frame"][j] == pytest.approx(law["x0_px"] + law["vx_px_s"] * (t_mid - law["t_cross_s"]),
                                                                abs=1e-9)
        assert np.sign(law["vx_px_s"]) == -np.sign(w["c_m_s"])   # V0 along −x: a '+' wave moves towards −x
    slip = truth["slip_at_centre_um_by_frame"]
    assert slip[0] == pytest.approx(0.0, abs=1e-9)
    assert slip[-1] == pytest.approx(sum(w["dx_um"] for w in truth["waves"]), rel=1e-9)
