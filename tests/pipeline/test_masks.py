"""Contact mask and channel, verified on synthetic recordings with known strip geometry,
and the model's pieces (surfaces, gain, threshold map) against direct computations."""
import numpy as np
import pytest

from pipeline.errors import AnalysisError
from pipeline.masks import build_mask_model, flicker_gains, sample_indices, smooth
from pipeline.measure import ArrayRecording
from pipeline.parallel import thread_map_tasks
from pipeline.synth import SynthConfig, render


def _rec(cfg):
    frames, truth = render(cfg)
    return ArrayRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s), truth


def test_sample_indices_spread_and_bounded():
    idx = sample_indices(1000, 40)
    assert idx[0] == 0 and idx[-1] == 999 and len(idx) == 40
    assert list(sample_indices(5, 40)) == [0, 1, 2, 3, 4]


@pytest.mark.parametrize("tilt", [3.0, -3.0])
def test_channel_edges_tilt_and_width_match_truth(tilt):
    cfg = SynthConfig(width=192, height=64, n_frames=12, strip_tilt_deg=tilt, snr=5.0, vignetting=0.4,
                      flicker=0.05, seed=11)
    rec, truth = _rec(cfg)
    ch = build_mask_model(rec).channel
    # compared with the renderer's half-intensity edge rows
    top_true = np.array(truth["strip"]["top_row_by_column"])
    bot_true = np.array(truth["strip"]["bottom_row_by_column"])
    assert abs(ch.tilt_deg - tilt) < 0.3
    assert np.median(np.abs(ch.top() - top_true)) < 1.0
    assert np.median(np.abs(ch.bottom() - bot_true)) < 1.0
    assert abs(ch.width_px - truth["strip"]["width_px"]) < 2.0


def test_normalisation_flattens_vignetting_and_flicker():
    cfg = SynthConfig(width=192, height=64, n_frames=20, vignetting=0.6, flicker=0.1, flicker_hz=300.0,
                      seed=12, glass_dust_density=0.0)
    rec, truth = _rec(cfg)
    mm = build_mask_model(rec)
    ch = mm.channel
    inner = ch.weights(0, 64, 0.3, 0.7) > 0.99
    outside = ~(ch.weights(0, 64, -0.4, 1.4) > 0)
    for i in (0, 7, 13):
        n = mm.normalize(rec[i])
        # contact ~1 everywhere along the strip despite a 60 % vignetting fall-off
        prof = np.array([np.median(n[inner[:, x], x]) for x in range(0, 192, 16)])
        assert np.all(np.abs(prof - 1) < 0.15)
        assert abs(np.median(n[outside])) < 0.15
        assert mm.contact(rec[i])[inner].mean() > 0.95
        assert mm.detached(rec[i])[inner].mean() < 0.05


def test_timestamp_pixels_never_contact():
    cfg = SynthConfig(width=128, height=48, n_frames=8, timestamps=True, seed=13)
    frames, truth = render(cfg)
    valid = np.ones(frames.shape[1:], bool)
    valid[0, :14] = False
    rec = ArrayRecording(frames, 2.8e-6, 2e-4, valid_mask=valid)
    mm = build_mask_model(rec)
    assert not mm.contact(rec[3])[0, :14].any()


def test_no_strip_is_refused():
    rng = np.random.default_rng(1)
    frames = rng.normal(1000, 20, (10, 48, 128)).clip(0, 4095).astype(np.uint16)
    with pytest.raises(AnalysisError, match="no contact strip found"):
        build_mask_model(ArrayRecording(frames, 2.8e-6, 2e-4))


def test_strip_along_y_is_refused():
    cfg = SynthConfig(width=128, height=128, n_frames=8, seed=14)
    frames, _ = render(cfg)
    rotated = np.ascontiguousarray(np.transpose(frames, (0, 2, 1)))
    with pytest.raises(AnalysisError, match="not along x"):
        build_mask_model(ArrayRecording(rotated, 2.8e-6, 2e-4))


def _random_strip(seed, n=30, h=80, w=160, tilt_px=0.0, timestamp=False, dtype=np.uint16):
    """A light strip with random edges, tilt, vignetting, flicker, noise and dark zones;
    returns the recording and its true edge rows at x = 0 and their slope."""
    rng = np.random.default_rng(seed)
    y = np.arange(h)[:, None]
    x = np.arange(w)[None, :]
    t0, b0 = 22 + rng.uniform(0, 5), 54 + rng.uniform(0, 5)
    top, bot = t0 + tilt_px * x / w, b0 + tilt_px * x / w
    strip = 1.0 / (1 + np.exp(-(y - top) / 1.5)) / (1 + np.exp((y - bot) / 1.5))
    vign = 1 - 0.5 * ((x - w / 2) / w) ** 2 - 0.2 * ((y - h / 2) / h) ** 2
    frames = np.empty((n, h, w))
    for i in range(n):
        img = strip.copy()
        for _ in range(rng.integers(0, 3)):
            x0, half = rng.uniform(0, w), rng.uniform(3, 20)
            img *= 1 - rng.uniform(0.3, 1.0) * np.exp(-((x - x0) / half) ** 4)
        frames[i] = (250 + 1800 * img) * vign * (1 + rng.uniform(-0.08, 0.08))
    frames += rng.normal(0, rng.uniform(10, 50), frames.shape)
    frames = frames.clip(0, 4095).astype(dtype)
    rec = ArrayRecording(frames, 2.8e-6, 1e-3)
    if timestamp:        # PCO-like stamp pixels: invalid, and holding garbage
        frames[:, 0, :14] = rng.integers(0, 4095, (n, 14))
        vm = np.ones((h, w), bool)
        vm[0, :14] = False
        rec.valid_mask = vm
    return rec, (t0, b0, tilt_px / w)


@pytest.mark.parametrize("seed,tilt_px,n,timestamp,dtype", [
    (1, 0.0, 30, False, np.uint16), (2, 7.0, 40, False, np.uint16), (3, -5.0, 17, True, np.uint16),
    (4, 2.0, 45, False, np.float32), (5, 0.0, 3, False, np.uint16)])
def test_channel_of_random_strips_matches_their_edges(seed, tilt_px, n, timestamp, dtype):
    # compared with the drawn edges (where the strip's profile is half way): random
    # vignetting, flicker, noise, dark zones, a timestamp, float frames, only 3 frames
    rec, (t0, b0, slope) = _random_strip(seed, n=n, tilt_px=tilt_px, timestamp=timestamp, dtype=dtype)
    mm = build_mask_model(rec)
    ch = mm.channel
    # the edges lie where the profile crosses the threshold (a logistic of 1.5 px, blurred
    # by the 2 px smoothing): Otsu's threshold below 0.5 moves both outwards by the same
    # amount, so the centre line is the drawn one (to 0.3 px: noise 10-50 counts on an
    # 1800-count step) and the width exceeds the drawn one by at most 2 * 1.5 px
    centre = 0.5 * (ch.top(0.0)[()] + ch.bottom(0.0)[()])
    assert centre == pytest.approx(0.5 * (t0 + b0), abs=0.3)
    assert 0 <= ch.bottom(0.0)[()] - ch.top(0.0)[()] - (b0 - t0) <= 3.0
    # the slope over 160 columns to 0.4 px
    assert ch.top_b == pytest.approx(slope, abs=0.4 / 160) and ch.bottom_b == pytest.approx(slope, abs=0.4 / 160)
    assert 0.25 <= mm.threshold <= 0.75 and mm.contrast > 1000
    assert mm.noise > 5


def test_mask_model_refusals_name_the_problem():
    rng = np.random.default_rng(0)
    flat = ArrayRecording((1000 + rng.normal(0, 5, (6, 40, 64))).astype(np.uint16), 2.8e-6, 1e-3)
    with pytest.raises(AnalysisError, match="no contrast"):
        build_mask_model(flat)
    along_y = np.full((6, 64, 40), 200.0)
    along_y[:, :, 12:28] = 2000
    along_y = ArrayRecording((along_y + rng.normal(0, 30, along_y.shape)).astype(np.uint16), 2.8e-6, 1e-3)
    with pytest.raises(AnalysisError, match="not along x"):
        build_mask_model(along_y)


def test_gain_equals_direct_computation():
    # MaskModel.gain (cached pixel indices, one-partition medians) against the formula
    # applied with np.median on the model's gain pixels
    rec, _ = _random_strip(4, n=12)
    mm = build_mask_model(rec)
    r0, r1 = mm.channel.row_range(margin=0)
    px = mm.gain_pixels(r0, r1)
    assert px.keep_level == pytest.approx(mm.threshold + 0.15)
    rows = []
    for i in range(12):
        f = smooth(np.asarray(rec[i], np.float32)[r0:r1], *mm.sigma_px)
        v = f.ravel()[px.index]
        ratio = v / np.maximum(mm.reference[r0:r1].ravel()[px.index], 1e-6)
        g = float(np.median(ratio))
        nn = (v / g - mm.background_level[r0:r1].ravel()[px.index]) / mm.span(r0, r1).ravel()[px.index]
        keep = nn > mm.threshold + 0.15
        if keep.sum() >= 20:
            g = float(np.median(ratio[keep]))
        # float32 data, the same pixels and the same order statistic: equal to float32 rounding
        assert mm.gain(f, r0, presmoothed=True) == pytest.approx(g, rel=1e-6)
        rows.append(v)
        full = np.asarray(rec[i], np.float32)
        assert mm.gain(full) == pytest.approx(mm.gain(smooth(full, *mm.sigma_px), presmoothed=True), rel=1e-6)
    # the vectorised form the streaming pass uses: per frame the same gains
    many = flicker_gains(np.stack(rows), px)
    np.testing.assert_allclose(many, [mm.gain(smooth(np.asarray(rec[i], np.float32)[r0:r1], *mm.sigma_px),
                                              r0, presmoothed=True) for i in range(12)], rtol=1e-6)


def test_threshold_map_is_the_threshold_in_counts():
    # a pixel at exactly the map's value, divided by the gain, is at the threshold on the
    # normalised scale (the definition n = (s / g - B) / (C - B))
    rec, _ = _random_strip(5, n=10)
    mm = build_mask_model(rec)
    r0, r1 = mm.channel.row_range(margin=0)
    T = mm.threshold_map(r0, r1)
    n = (T - mm.background_level[r0:r1]) / mm.span(r0, r1)
    np.testing.assert_allclose(n, mm.threshold, atol=1e-5)      # float32 counts ~1e3: 1e-7 relative
    inside = mm.channel.weights(r0, r1, 0.0, 1.0) > 0.5
    Ti = mm.threshold_map(r0, r1, inside=inside)
    assert np.all(np.isneginf(Ti[~inside])) and np.array_equal(Ti[inside], T[inside])


def test_mask_model_threads_give_the_same_model():
    rec, _ = _random_strip(6, n=25, tilt_px=3.0, timestamp=True)
    a = build_mask_model(rec)
    b = build_mask_model(rec, map_tasks=thread_map_tasks(2))
    for k in ("reference", "contact_level", "background_level"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert a.threshold == b.threshold and a.channel == b.channel


def test_frames_too_large_for_memory_are_refused_naming_their_size():
    # 48 float32 frames of 20 000 × 20 000 px are 71.5 GiB: more than 24 GiB (closed form)
    import pytest as _pytest

    from pipeline.errors import ResourceError
    from pipeline.masks import check_frame_memory

    with _pytest.raises(ResourceError) as info:
        check_frame_memory(20_000, 20_000, where="big.tif", total_bytes=24 << 30)
    text = info.value.one_line()
    assert text.startswith("big.tif: frames of 20000 × 20000 px need about 71.5 GiB") and "24.0 GiB" in text
    check_frame_memory(1024, 1024, where="ok.tif", total_bytes=24 << 30)   # 0.2 GiB: fine
