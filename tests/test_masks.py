"""Contact mask and channel, verified on synthetic recordings with known strip geometry."""
import numpy as np
import pytest

from pipeline.errors import AnalysisError
from pipeline.masks import build_mask_model, otsu_threshold, sample_indices
from pipeline.measure import ArrayRecording
from pipeline.synth import SynthConfig, render


def _rec(cfg):
    frames, truth = render(cfg)
    return ArrayRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s), truth


def test_otsu_matches_skimage_and_separates_classes():
    # compared with an independent implementation (scikit-image), on skewed classes
    from skimage.filters import threshold_otsu
    rng = np.random.default_rng(0)
    v = np.concatenate([rng.normal(0.0, 0.1, 30000), rng.normal(1.0, 0.15, 10000)])
    t = otsu_threshold(v)

    def between(th):  # between-class variance, computed directly from the samples
        a, b = v[v <= th], v[v > th]
        return a.size * b.size * (a.mean() - b.mean()) ** 2 / v.size ** 2

    # Otsu's optimum is flat between the modes: compare the criterion, not the position
    assert between(t) >= 0.995 * between(threshold_otsu(v))
    assert 0.25 < t < 0.75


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
