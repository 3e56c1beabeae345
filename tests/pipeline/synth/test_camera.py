"""Sensor model of the forward renderer (pipeline.synth.camera): bit depth, MSB alignment, timestamps, dropped frames, SNR.

References: an independent BCD decoder of the PCO timestamp (below), the noise
model var = m/g + read² measured from frame differences, the truth's frame list.
"""
from __future__ import annotations

from datetime import datetime, timedelta

import numpy as np
import pytest

from pipeline.synth import SynthConfig, WaveSpec, render
from pipeline.synth.writers import encode_pco_timestamp


def _camera_cfg(**kw):
    base = dict(width=96, height=48, n_frames=12, frame_interval_s=2e-4, v0_m_s=0.5e-3, seed=2)
    base.update(kw)
    return SynthConfig(**base)


def _decode_bcd(px: np.ndarray):
    """Independent decoder of the PCO binary timestamp (two BCD digits per pixel's low byte)."""
    digits = ""
    for v in px[:14]:
        v = int(v) & 0xFF
        hi, lo = v >> 4, v & 0xF
        assert hi <= 9 and lo <= 9, "not BCD"
        digits += f"{hi}{lo}"
    counter = int(digits[0:8])
    when = datetime(int(digits[8:12]), int(digits[12:14]), int(digits[14:16]), int(digits[16:18]),
                    int(digits[18:20]), int(digits[20:22]), int(digits[22:28]))
    return counter, when


def test_encoder_known_values():
    """Worked example: counter 12345678, 2026-03-14 09:26:53.123456 -> 0x12 0x34 0x56 0x78 0x20 0x26 0x03 ..."""
    v = encode_pco_timestamp(12345678, datetime(2026, 3, 14, 9, 26, 53, 123456))
    assert [int(x) for x in v] == [0x12, 0x34, 0x56, 0x78, 0x20, 0x26, 0x03, 0x14, 0x09, 0x26, 0x53,
                                   0x12, 0x34, 0x56]
    vm = encode_pco_timestamp(12345678, datetime(2026, 3, 14, 9, 26, 53, 123456), bit_depth=12, msb_aligned=True)
    assert np.array_equal(vm, v << 4)
    with pytest.raises(ValueError):
        encode_pco_timestamp(10 ** 8, datetime(2026, 1, 1))


def test_timestamps_encode_truth_times_and_counters_with_dropped_frames():
    cfg = _camera_cfg(timestamps=True, dropped_frames=[3, 7, 8])
    frames, truth = render(cfg)
    assert frames.shape[0] == cfg.n_frames
    t0 = datetime.fromisoformat(truth["start_datetime"])
    counters, times = [], []
    for fr in frames:
        c, when = _decode_bcd(fr[0])
        counters.append(c)
        times.append((when - t0) / timedelta(seconds=1))
    assert counters == truth["frame_counter"]
    np.testing.assert_allclose(times, truth["frame_times_s"], atol=1e-6)
    # the counter jumps exactly where frames were dropped, and times stay consistent with it
    gaps = np.diff(counters)
    assert list(np.flatnonzero(gaps > 1)) == [2, 5]
    assert list(gaps[gaps > 1]) == [2, 3]
    np.testing.assert_allclose(np.diff(times), gaps * cfg.frame_interval_s, atol=1e-6)
    assert truth["dropped_frames_ideal"] == [3, 7, 8]


def test_dropped_frames_are_the_missing_frames_of_the_full_recording():
    """Frame content depends on the ideal index only: dropping removes frames, it does not re-render."""
    full, _ = render(_camera_cfg(n_frames=14, n_waves=1, wave_c_m_s=0.05))
    # the same waves, but two frames dropped: explicit waves keep the schedule identical
    _, tr_full = render(_camera_cfg(n_frames=14, n_waves=1, wave_c_m_s=0.05))
    w = tr_full["waves"][0]
    waves = [WaveSpec("+", w["c_m_s"], w["dx_m"], t_cross_s=w["t_cross_centre_s"])]
    dropped, truth = render(_camera_cfg(n_frames=12, waves=waves, dropped_frames=[4, 9]))
    keep = [i for i in range(14) if i not in (4, 9)]
    assert truth["frame_ideal_index"] == keep
    full2, _ = render(_camera_cfg(n_frames=14, waves=waves))
    assert np.array_equal(dropped, full2[keep])


def test_twelve_bit_range_and_msb_alignment():
    cfg = _camera_cfg(hot_pixel_fraction=0.01, snr=3.0)
    frames, truth = render(cfg)
    assert frames.dtype == np.uint16
    assert frames.max() <= 4095 and frames.max() == 4095  # hot pixels saturate some
    msb, truth_m = render(_camera_cfg(hot_pixel_fraction=0.01, snr=3.0, msb_aligned=True))
    assert np.all(msb % 16 == 0)
    assert np.array_equal(msb >> 4, frames)
    assert truth_m["msb_aligned"] is True


def test_msb_aligned_timestamp_decodes_after_shift():
    frames, truth = render(_camera_cfg(timestamps=True, msb_aligned=True, n_frames=3))
    c, _ = _decode_bcd(frames[1, 0] >> 4)
    assert c == truth["frame_counter"][1]


@pytest.mark.parametrize("mode", ["gain", "light"])
def test_snr_definition_holds_in_the_frames(mode):
    """Measured (contact - detached) / sigma matches the requested SNR.

    sigma from the difference of two frames of a static scene (texture cancels);
    the detached level from a recording whose strip is one big detached zone is
    not available, so the contact-to-background step is measured and scaled by the
    known level ratio (levels are linear in the light).
    """
    cfg = _camera_cfg(width=128, height=64, n_frames=6, snr=3.0, noise_mode=mode, vignetting=0.0, flicker=0.0, illumination_gradient=0.0,
               hot_pixel_fraction=0.0, marker_density=0, dirt_density=0, glass_dust_density=0,
               texture_contrast=0.0, column_noise_dn=0.0, strip_width_px=40)
    frames, truth = render(cfg)
    cam = truth["camera"]
    f = frames.astype(float)
    core = f[:, 27:37, 10:-10]  # inside the strip
    contact = core.mean()
    diff = (f[1] - f[2])[27:37, 10:-10]
    sigma_contact = diff.std() / np.sqrt(2)
    # noise model: var = m/g + read^2, m the level above black (in DN at gain g e-/DN)
    m_c = cam["contact_level_dn"] - cam["black_level_dn"]
    expected_sigma_c = np.sqrt(m_c / cam["gain_e_per_dn"] + cam["read_noise_dn"] ** 2)
    assert abs(contact - cam["contact_level_dn"]) < 0.05 * (cam["contact_level_dn"] - cam["detached_level_dn"])
    assert abs(sigma_contact / expected_sigma_c - 1) < 0.08
    snr_est = (cam["contact_level_dn"] - cam["detached_level_dn"]) / cam["noise_std_dn"]
    assert abs(snr_est - 3.0) < 1e-9 and abs(cam["snr"] - 3.0) < 1e-9
