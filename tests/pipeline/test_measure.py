"""measure_recording end to end on small synthetic recordings with known truth.

Every expectation is compared with the truth of the forward model
(``pipeline.synth``): wave count and branch, speed c within tolerance and within
a few stated standard errors, unit slip Δx within 1 px, and no false waves.
"""
import numpy as np
import pandas as pd
import pytest

from pipeline.errors import AnalysisError, MetadataError
from pipeline.measure import WAVE_COLUMNS, ArrayRecording, measure_recording
from pipeline.synth import SynthConfig, WaveSpec, render

PX = 2.8e-6


def _measure(cfg, **kw):
    frames, truth = render(cfg)
    rec = ArrayRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s)
    return measure_recording(rec, progress=False, sliding_sign=cfg.direction_sign, workers=1, **kw), truth


def _check_wave(row, tw, c_tol=0.02, k=4.0):
    assert row["branch"] == tw["branch"]
    err = row["c_m_s"] - tw["c_m_s"]
    assert abs(err) / abs(tw["c_m_s"]) < c_tol
    assert abs(err) <= k * row["c_stderr_m_s"]
    assert abs(row["dx_um"] - tw["dx_um"]) < PX * 1e6          # within 1 px
    if np.isfinite(row["dx_tracks_um"]):
        assert abs(row["dx_tracks_um"] - tw["dx_um"]) < PX * 1e6


@pytest.fixture(scope="module")
def plus_wave():
    cfg = SynthConfig(width=192, height=48, n_frames=60, frame_interval_s=2e-4, seed=21,
                      waves=[WaveSpec("+", 0.05, 40e-6, t_start_s=6e-4)])
    return _measure(cfg)


def test_plus_wave_count_branch_speed_slip(plus_wave):
    m, truth = plus_wave
    assert list(m.waves.columns[:len(WAVE_COLUMNS)]) == WAVE_COLUMNS
    assert m.summary["n_waves"] == 1 and m.summary["n_plus"] == 1 and m.summary["n_minus"] == 0
    _check_wave(m.waves.iloc[0], truth["waves"][0])
    # frames in which it is visible: close to the renderer's
    row = m.waves.iloc[0]
    assert abs(row["frame_first"] - truth["waves"][0]["frame_first"]) <= 3
    # contract: lines, bands, slip profiles, tracks, mask model
    assert [l.name for l in m.lines] == ["P1", "P2", "P3"]
    assert m.lines[0].intensity.shape == (60, 192)
    assert set(m.bands["line"]) >= {"centre", "P1", "P2", "P3"}
    prof = m.slip_profiles[0]
    assert list(prof.columns[:3]) == ["t_s", "x_m", "ux_m"]
    # before the passage u_x = 0, after it u_x = dx (independent of the dx estimate: per frame)
    good = prof.dropna()
    assert abs(good["ux_m"].iloc[0]) < 1.5 * PX
    assert abs(good["ux_m"].iloc[-1] - truth["waves"][0]["dx_m"]) < 1.5 * PX
    assert m.mask_model.contact(np.asarray(m.mask_model.reference)).shape == (48, 192)


def test_minus_wave_snr3():
    cfg = SynthConfig(width=160, height=64, n_frames=90, frame_interval_s=2e-4, snr=3.0, seed=22,
                      waves=[WaveSpec("-", -0.03, 30e-6, t_start_s=6e-4)])
    m, truth = _measure(cfg)
    assert m.summary["n_waves"] == 1 and m.summary["n_minus"] == 1
    _check_wave(m.waves.iloc[0], truth["waves"][0])


def test_both_branches_in_one_recording_and_frequency():
    cfg = SynthConfig(width=192, height=48, n_frames=260, frame_interval_s=2e-4, v0_m_s=1e-3, seed=23,
                      waves=[WaveSpec("+", 0.06, 30e-6, t_start_s=1e-3), WaveSpec("-", -0.04, 30e-6, t_start_s=26e-3)])
    m, truth = _measure(cfg)
    assert sorted(m.waves["branch"]) == ["+", "-"]
    for tw in truth["waves"]:
        row = m.waves[m.waves["branch"] == tw["branch"]].iloc[0]
        _check_wave(row, tw)
    # one wave per branch: no frequency, but V0 is measured from the long-time texture drift
    assert np.isnan(m.summary["frequency_plus_hz"])
    assert np.isfinite(m.summary["v0_measured_m_s"])


def test_tilted_strip():
    cfg = SynthConfig(width=192, height=64, n_frames=60, frame_interval_s=2e-4, strip_tilt_deg=3.0, snr=5.0,
                      seed=24, waves=[WaveSpec("+", 0.05, 40e-6, t_start_s=6e-4)])
    m, truth = _measure(cfg)
    assert abs(m.channel.tilt_deg - 3.0) < 0.3
    assert m.summary["n_waves"] == 1
    _check_wave(m.waves.iloc[0], truth["waves"][0])


def test_wave_already_in_view_at_the_start():
    # the zone is mid-view in the first frame (entering the record mid-view): speed still right
    cfg = SynthConfig(width=192, height=48, n_frames=45, frame_interval_s=2e-4, seed=25,
                      waves=[WaveSpec("-", -0.04, 30e-6, t_cross_s=0.0)])
    m, truth = _measure(cfg)
    assert m.summary["n_waves"] == 1
    row = m.waves.iloc[0]
    assert row["branch"] == "-"
    assert abs(row["c_m_s"] - truth["waves"][0]["c_m_s"]) / 0.04 < 0.02
    assert row["frame_first"] == 0
    # cut off by the start: in view at frame 0 (the truth: its centre crosses the view
    # centre at t = 0), so not complete
    assert not row["complete"]


def test_wave_cut_off_by_the_end_is_measured_and_marked():
    # detwave synth --branch + --c-mm-s 50 --dx-um 40 --v0-mm-s 2 --frames 120: the second
    # wave is still entering when the recording ends. It is measured as far as the
    # frames allow (speed; no slip seen: an empty profile with the usual columns) and
    # marked incomplete; the first one, entering and leaving inside the record, complete
    cfg = SynthConfig(n_frames=120, v0_m_s=2e-3, n_waves=2, wave_c_m_s=0.05, wave_dx_m=40e-6, seed=0,
                      wave_jitter=0.0)
    m, truth = _measure(cfg)
    assert len(m.waves) == 2
    assert list(m.waves["complete"]) == [True, False]
    assert m.waves["complete"].dtype == bool
    last = m.waves.iloc[1]
    assert abs(last["c_m_s"] - 0.05) / 0.05 < 0.03          # from ~16 frames, partly in view
    for prof in m.slip_profiles.values():
        assert {"t_s", "x_m", "ux_m", "frame", "method"} <= set(prof.columns)


@pytest.mark.parametrize("kind", ["stick", "steady"])
def test_no_waves_never_raises_and_has_the_columns(kind):
    kw = {"stick": dict(), "steady": dict(steady_sliding=True, v0_m_s=5e-3)}[kind]
    cfg = SynthConfig(width=192, height=64, n_frames=150, seed=27, **kw)
    m, _ = _measure(cfg)
    assert list(m.waves.columns) == WAVE_COLUMNS
    assert m.waves["complete"].dtype == bool
    assert np.isnan(m.summary["v0_measured_m_s"]) and np.isnan(m.summary["v0_measured_stderr_m_s"])


def test_zone_width_on_the_centre_line():
    # the synth's zone spans its zone width on the centre line, seen through the
    # exposure's motion blur (known here, as in a camera file): 5 %, the target; the
    # ratio to the unit slip is the renderer's zone width / dx
    cfg = SynthConfig(width=256, height=64, n_frames=90, frame_interval_s=2e-4, seed=28,
                      waves=[WaveSpec("+", 0.05, 30e-6, t_start_s=6e-4, zone_width_m=45e-6)])
    frames, truth = render(cfg)
    rec = ArrayRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s)
    rec.metadata.exposure_s = cfg.exposure
    m = measure_recording(rec, progress=False, workers=1)
    row = m.waves.iloc[0]
    assert abs(row["zone_width_um"] / 45.0 - 1) < 0.05
    assert abs(row["zone_width_over_dx"] - 1.5) < 0.1
    # the stated error: the spread of <= 9 frames' widths (texture, wrinkles of the synth's
    # '+' zone); it covers the error and stays below 15 %
    assert abs(row["zone_width_um"] - 45.0) <= 3 * row["zone_width_stderr_um"]
    assert 0 < row["zone_width_stderr_um"] < 0.15 * 45.0


@pytest.mark.parametrize("kind", ["stick", "steady", "flicker"])
def test_no_false_waves(kind):
    kw = {"stick": dict(snr=3.0), "steady": dict(snr=3.0, steady_sliding=True, v0_m_s=5e-3),
          "flicker": dict(flicker=0.1, flicker_hz=40.0)}[kind]
    cfg = SynthConfig(width=192, height=64, n_frames=120, seed=26, **kw)
    m, truth = _measure(cfg)
    assert len(m.waves) == 0
    assert "no detachment wave" in m.summary["reason"]
    assert list(m.waves.columns[:len(WAVE_COLUMNS)]) == WAVE_COLUMNS


def test_timestamps_and_dropped_frames_through_the_reader(tmp_path):
    from pipeline.io import open_recording
    from pipeline.synth import write
    cfg = SynthConfig(width=160, height=48, n_frames=50, frame_interval_s=2e-4, timestamps=True,
                      dropped_frames=[10, 11, 12, 20], seed=27, waves=[WaveSpec("+", 0.05, 40e-6, t_start_s=6e-4)])
    truth = write(cfg, tmp_path / "rec", fmt="tiff")
    rec = open_recording(tmp_path / "rec" / "rec.tif")
    assert rec.metadata.has_timestamps
    m = measure_recording(rec, progress=False, workers=1)
    assert m.summary["n_waves"] == 1
    # the speed is right only with the exact frame times (4 frames are missing in the middle)
    _check_wave(m.waves.iloc[0], truth["waves"][0])
    np.testing.assert_allclose(m.lines[0].times_s, truth["frame_times_s"], atol=2e-6)


def test_sliding_to_minus_x_signs_along_v0():
    cfg = SynthConfig(width=192, height=48, n_frames=60, frame_interval_s=2e-4, sliding_direction="-x",
                      seed=28, waves=[WaveSpec("+", 0.05, 40e-6, t_start_s=6e-4)])
    m, truth = _measure(cfg)
    row = m.waves.iloc[0]
    assert row["branch"] == "+" and row["c_m_s"] > 0 and row["dx_um"] > 0


def test_bad_inputs():
    frames, _ = render(SynthConfig(width=128, height=48, n_frames=10, seed=29))
    with pytest.raises(MetadataError, match="pixel size"):
        measure_recording(ArrayRecording(frames, None, 2e-4), progress=False)
    with pytest.raises(MetadataError, match="frame interval"):
        measure_recording(ArrayRecording(frames, 2.8e-6, None), progress=False)
    with pytest.raises(AnalysisError, match="at least 3"):
        measure_recording(ArrayRecording(frames[:2], 2.8e-6, 2e-4), progress=False)
    dark = np.full((10, 48, 128), 100, np.uint16)
    with pytest.raises(AnalysisError, match="no contact strip"):
        measure_recording(ArrayRecording(dark, 2.8e-6, 2e-4), progress=False)


def test_wave_train_frequency_v0_and_check():
    # 4 '+' waves at the renderer's period dx/V0 (n = 62.5 Hz): n, V0 from the texture drift,
    # and n dx / V0 = 1 are compared with the truth
    v0 = 30e-6 / 0.016
    cfg = SynthConfig(width=160, height=48, n_frames=300, frame_interval_s=2e-4, seed=31, n_waves=4,
                      wave_c_m_s=0.08, wave_dx_m=30e-6, v0_m_s=v0, wave_jitter=0.0)
    m, truth = _measure(cfg)
    assert m.summary["n_waves"] == 4 and m.summary["n_plus"] == 4
    assert abs(m.summary["frequency_plus_hz"] - truth["wave_frequency_hz"]["+"]) < 0.02 * 62.5
    assert abs(m.summary["v0_measured_m_s"] - v0) < 0.03 * v0
    assert abs(m.summary["n_dx_over_v0"]["+"] - 1.0) < 0.03


def test_marker_slip_profile_through_the_passage():
    # markers stay visible in the detached zone: u_x(t) rises from 0 to the true unit slip
    # with samples in between (the texture profile is hidden there)
    cfg = SynthConfig(width=256, height=96, n_frames=90, frame_interval_s=2e-4, seed=7, marker_density=4.0,
                      waves=[WaveSpec("+", 0.05, 40e-6, t_start_s=6e-4)])
    m, truth = _measure(cfg)
    prof = m.slip_profiles[0]
    mk = prof[prof["method"] == "marker"]
    assert len(mk) > 0
    dx = truth["waves"][0]["dx_m"]
    for _, d in mk.groupby("x_m"):
        u = d.sort_values("t_s")["ux_m"].to_numpy()
        assert abs(u[0]) < 1.5 * PX and abs(u[-1] - dx) < 1.5 * PX
        assert np.any((u > 0.15 * dx) & (u < 0.85 * dx))


def test_waves_on_threads_equal_the_serial_loop():
    # the reference is the serial per-wave loop (workers=1): waves measured on 3 threads
    # give the same table, profiles, particle tracks (ids in wave order) and V0 drift
    cfg = SynthConfig(width=224, height=96, n_frames=300, frame_interval_s=2e-4, seed=32, n_waves=4,
                      wave_c_m_s=0.08, wave_dx_m=30e-6, v0_m_s=30e-6 / 0.016, wave_jitter=0.0,
                      marker_density=4.0)
    frames, _ = render(cfg)
    rec = ArrayRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s)
    serial = measure_recording(rec, progress=False, workers=1)
    threaded = measure_recording(rec, progress=False, workers=3)
    assert serial.summary["n_waves"] >= 3
    pd.testing.assert_frame_equal(serial.waves, threaded.waves)
    pd.testing.assert_frame_equal(serial.bands, threaded.bands)
    pd.testing.assert_frame_equal(serial.tracks, threaded.tracks)
    assert len(serial.tracks) > 0 and serial.tracks["track_id"].is_monotonic_increasing
    assert serial.slip_profiles.keys() == threaded.slip_profiles.keys()
    for k in serial.slip_profiles:
        pd.testing.assert_frame_equal(serial.slip_profiles[k], threaded.slip_profiles[k])
    assert serial.summary["v0_measured_m_s"] == threaded.summary["v0_measured_m_s"]


def test_image_scale_converts_once_along_the_strip_and_v0():
    # closed forms for a strip tilted by 30 degrees, 2.5 µm pixels, V0 towards -x
    from pipeline.measure import ImageScale

    cos = np.cos(np.radians(30.0))
    s = ImageScale(pixel_m=2.5e-6, cos_tilt=cos, sign=-1)
    # an image-x speed of 1000 px/s is 1000 / cos px/s along the strip, and negative
    # along x means positive along V0; relative 1e-12: a few roundings of float64
    assert s.speed_m_s(-1000.0) == pytest.approx(1000.0 / cos * 2.5e-6, rel=1e-12)
    assert s.speed_se_m_s(10.0) == pytest.approx(10.0 / cos * 2.5e-6, rel=1e-12)
    assert s.length_um(8.0) == pytest.approx(8.0 / cos * 2.5, rel=1e-12)
    # slips and drifts are measured along the strip already: no 1 / cos
    assert s.slip_um(4.0) == pytest.approx(-10.0, rel=1e-12)
    assert s.slip_se_um(4.0) == pytest.approx(10.0, rel=1e-12)
    assert s.drift_m_s(-400.0) == pytest.approx(1e-3, rel=1e-12)
    assert s.drift_se_m_s(40.0) == pytest.approx(1e-4, rel=1e-12)
    assert s.width_um(10.0) == pytest.approx(25.0, rel=1e-12)
    assert s.along_v0(3.0) == -3.0
