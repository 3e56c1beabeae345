"""Space–time diagrams: values against hand-made recordings and a direct computation,
streaming reads, exact times."""
import os

import numpy as np
import pytest

from pipeline.masks import build_mask_model, smooth
from pipeline.measure import ArrayRecording
from pipeline.parallel import processes_available, stream_workers
from pipeline.spacetime import stream_spacetime


def _two_workers():
    """stream_spacetime's scheduling as the analysis supplies it, for two workers."""
    map_tasks, empty = stream_workers(2)
    return {"map_tasks": map_tasks, "empty": empty}


def _strip_recording(n=30, h=40, w=96, top=12, bottom=28, zone=None):
    """Light strip rows top:bottom on a dark background; optional dark zone (frame -> (x0, x1))."""
    rng = np.random.default_rng(0)
    a = np.full((n, h, w), 300.0)
    a[:, top:bottom] = 2300.0
    if zone:
        for i, (x0, x1) in zone.items():
            a[i, top:bottom, x0:x1] = 300.0
    a += rng.normal(0, 20, a.shape)
    return a.clip(0, 4095).astype(np.uint16)


class CountingRecording(ArrayRecording):
    """Records which rows and frames were read (to check the streaming pass).

    Each read is appended as one line to a log file (O_APPEND: one write per read), so
    reads made in forked worker processes are counted too."""

    def __init__(self, *a, log=None, **k):
        super().__init__(*a, **k)
        self.log = log

    def rows(self, r0, r1, frames=None):
        fr = [] if frames is None else [int(f) for f in np.asarray(frames)]
        line = " ".join(map(str, [r0, r1, *fr])) + "\n"
        fd = os.open(self.log, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        try:
            os.write(fd, line.encode())
        finally:
            os.close(fd)
        return super().rows(r0, r1, frames)

    @property
    def row_reads(self):
        if not os.path.exists(self.log):
            return []
        out = []
        for ln in open(self.log).read().splitlines():
            v = [int(x) for x in ln.split()]
            out.append((v[0], v[1], v[2:]))
        return out


def test_detached_fraction_and_darkness_of_a_known_zone():
    # a zone covering the whole strip height in columns 40:50 of frames 10..14:
    # exact detached fraction 1 there and 0 elsewhere (compared with the construction)
    frames = _strip_recording(zone={i: (40, 50) for i in range(10, 15)})
    rec = ArrayRecording(frames, 2.8e-6, 1e-3)
    mm = build_mask_model(rec)
    st = stream_spacetime(rec, mm, np.arange(30) * 1e-3, progress=False)
    ch = st.channel
    assert ch.detached.shape == (30, 96)
    assert np.all(ch.detached[12, 42:48] > 0.95)
    assert np.all(ch.detached[12, :35] < 0.05) and np.all(ch.detached[5] < 0.05)
    assert abs(float(np.median(ch.darkness[12, 42:48])) - 1.0) < 0.1
    assert abs(float(np.median(ch.darkness[5]))) < 0.1
    # raw intensity along P2 equals the pixel values averaged across the line width
    p2 = st.lines[1]
    assert abs(float(np.median(p2.intensity[5])) - 2300) < 30
    assert abs(float(np.median(p2.intensity[12, 42:48])) - 300) < 30


@pytest.mark.parametrize("mode", ["processes", "threads"])
def test_reads_only_channel_rows_once_and_workers_agree(tmp_path, monkeypatch, mode):
    if mode == "threads":
        monkeypatch.setenv("DETWAVE_PARALLEL", "threads")
    elif not processes_available():
        pytest.fail("forked workers should be available on this Linux test machine")
    frames = _strip_recording(n=70, h=64, top=20, bottom=36, zone={i: (30, 45) for i in range(20, 30)})
    rec = CountingRecording(frames, 2.8e-6, 1e-3, log=tmp_path / "reads.log")
    mm = build_mask_model(rec)
    if os.path.exists(rec.log):
        os.remove(rec.log)             # count the pass's reads only
    t = np.arange(70) * 1e-3
    st2 = stream_spacetime(rec, mm, t, progress=False, **_two_workers(), chunk_frames=16)
    reads = list(rec.row_reads)
    # every frame exactly once (whoever read it), only a band of rows around the channel
    seen = sorted(f for _, _, fr in reads for f in fr)
    assert seen == list(range(70))
    assert len({(a, b) for a, b, _ in reads}) == 1
    r0, r1 = reads[0][:2]
    assert r0 >= 10 and r1 <= 46
    st1 = stream_spacetime(rec, mm, t, progress=False)
    # the same values whoever computed them (each chunk is reduced by the same code)
    for a, b in zip(st1.lines + [st1.channel], st2.lines + [st2.channel]):
        np.testing.assert_array_equal(a.darkness, b.darkness)
        np.testing.assert_array_equal(a.detached, b.detached)
        np.testing.assert_array_equal(a.intensity, b.intensity)
    np.testing.assert_array_equal(st1.gain, st2.gain)


def test_lines_follow_the_tilt_and_times_pass_through():
    frames = _strip_recording(n=8)
    # shear the strip: 2 px per 96 columns, as a tilted strip
    for x in range(96):
        frames[:, :, x] = np.roll(frames[:, :, x], int(round(2 * x / 95)), axis=1)
    times = np.cumsum(np.r_[0, np.full(7, 1e-3)]) + np.r_[0, 0, 0, 2e-3, 2e-3, 2e-3, 2e-3, 2e-3]  # a gap
    rec = ArrayRecording(frames, 2.8e-6, 1e-3, frame_times_s=times)
    mm = build_mask_model(rec)
    st = stream_spacetime(rec, mm, times, progress=False)
    assert abs(st.lines[1].rows[-1] - st.lines[1].rows[0] - 2.0) < 0.7
    np.testing.assert_array_equal(st.times_s, times)


# --------------------------------------------------------------------------- pass vs direct computation
# The streaming pass never forms the normalised image (its darkness is linear in the
# smoothed frame, its detached pixels one compare with g T); here each frame is smoothed,
# its gain taken with np.median, normalised and weighted the straightforward way.
def _direct_diagrams(rec, mm, line_fractions=(0.25, 0.5, 0.75), channel_fractions=(0.05, 0.95)):
    ch = mm.channel
    r0, r1 = ch.row_range(margin=int(np.ceil(max(mm.sigma_px) * 3)) + 1)
    lw = max(3.0, 0.1 * ch.width_px) / ch.cos_tilt
    weights = [ch.band_weights(r0, r1, f, lw) for f in line_fractions] + [ch.weights(r0, r1, *channel_fractions)]
    valid = mm.valid_mask[r0:r1]
    inside = (ch.weights(r0, r1, 0.0, 1.0) > 0.5) & valid
    B = mm.background_level[r0:r1].astype(np.float64)
    span = np.maximum(mm.contact_level[r0:r1] - mm.background_level[r0:r1], 1e-6).astype(np.float64)
    T = B + mm.threshold * span
    idx = mm.gain_pixels(r0, r1, max_pixels=3000).index       # which pixels: the model's choice
    Ws = []
    for W in weights:
        W = np.where(valid, W, 0.0)
        Ws.append(W / np.maximum(W.sum(axis=0, keepdims=True), 1e-6))
    n_frames = rec.shape[0]
    out = np.zeros((3, len(Ws), n_frames, rec.shape[2]))
    gains = np.empty(n_frames)
    for k in range(n_frames):
        raw = np.asarray(rec[k], np.float64)[r0:r1]
        sm = smooth(raw, *mm.sigma_px).astype(np.float64)
        ratio = sm.ravel()[idx] / np.maximum(mm.reference[r0:r1].ravel()[idx], 1e-6)
        g = np.median(ratio)
        keep = (sm.ravel()[idx] / g - B.ravel()[idx]) / span.ravel()[idx] > mm.threshold + 0.15
        if 20 <= keep.sum():
            g = np.median(ratio[keep])
        gains[k] = g
        n = (sm / g - B) / span
        det = (sm <= g * T) & inside
        for li, W in enumerate(Ws):
            out[0, li, k] = (W * raw).sum(axis=0)
            out[1, li, k] = (W * det).sum(axis=0)
            out[2, li, k] = 1.0 - (W * n).sum(axis=0)
    return out, gains


def _random_recording(seed, n=23, h=72, w=150, tilt_px=0.0, timestamp=False):
    """Random strip (random edges, tilt, vignetting, flicker, noise, dark zones of random
    depth and width): values anywhere between contact and background."""
    rng = np.random.default_rng(seed)
    y = np.arange(h)[:, None]
    x = np.arange(w)[None, :]
    top = 20 + rng.uniform(0, 4) + tilt_px * x / w
    bot = 50 + rng.uniform(0, 4) + tilt_px * x / w
    strip = 1.0 / (1 + np.exp(-(y - top) / 1.2)) / (1 + np.exp((y - bot) / 1.2))
    vign = 1 - 0.4 * ((x - w / 2) / w) ** 2
    frames = np.empty((n, h, w))
    for i in range(n):
        img = strip.copy()
        for _ in range(rng.integers(0, 3)):          # dark zones: partial and full
            x0 = rng.uniform(0, w)
            half = rng.uniform(3, 25)
            img *= 1 - rng.uniform(0.3, 1.0) * np.exp(-((x - x0) / half) ** 4)
        frames[i] = (300 + 2000 * img) * vign * (1 + rng.uniform(-0.08, 0.08))
    frames += rng.normal(0, rng.uniform(10, 60), frames.shape)
    frames = frames.clip(0, 4095).astype(np.uint16)
    return ArrayRecording(frames, 2.8e-6, 1e-3)



@pytest.mark.parametrize("seed,tilt_px,chunk", [(1, 0.0, 4), (2, 6.0, 3), (3, -9.0, 1), (4, 0.5, 16)])
def test_pass_matches_the_direct_computation(seed, tilt_px, chunk):
    rec = _random_recording(seed, tilt_px=tilt_px)
    mm = build_mask_model(rec)
    st = stream_spacetime(rec, mm, np.arange(rec.shape[0]) * 1e-3, chunk_frames=chunk, progress=False)
    want, g = _direct_diagrams(rec, mm)
    # float32 smoothing and sums against float64 ones: ~1e-6 relative
    np.testing.assert_allclose(st.gain, g, rtol=1e-5)
    for li, d in enumerate(st.lines + [st.channel]):
        np.testing.assert_allclose(d.intensity, want[0, li], rtol=2e-6, atol=1e-3)
        # a pixel within float32 rounding of the threshold may flip: at most a few, each
        # worth its weight (<= 1) in one column of one frame
        flipped = np.abs(d.detached - want[1, li]) > 1e-5
        assert flipped.mean() < 1e-3
        np.testing.assert_allclose(d.detached[~flipped], want[1, li][~flipped], atol=1e-5)
        np.testing.assert_allclose(d.darkness, want[2, li], atol=2e-5)
    # the recording really has detached pixels, partial fractions and a ragged/core split
    det = st.channel.detached
    assert 0.0 < float(det.max()) and np.any((det > 0.05) & (det < 0.95))


def test_stream_threads_and_chunking_give_the_same_diagrams():
    rec = _random_recording(7, n=41, tilt_px=3.0)
    mm = build_mask_model(rec)
    t = np.arange(41) * 1e-3
    a = stream_spacetime(rec, mm, t, progress=False, chunk_frames=16)
    b = stream_spacetime(rec, mm, t, progress=False, **_two_workers(), chunk_frames=5)
    for la, lb in zip(a.lines + [a.channel], b.lines + [b.channel]):
        for q in ("intensity", "detached", "darkness"):
            np.testing.assert_array_equal(getattr(la, q), getattr(lb, q))
    np.testing.assert_array_equal(a.gain, b.gain)


def test_float16_storage_rounds_once():
    # compared with the float32 pass: the same numbers rounded to float16 (nearest)
    rec = _random_recording(8, n=20, tilt_px=2.0)
    mm = build_mask_model(rec)
    t = np.arange(20) * 1e-3
    a = stream_spacetime(rec, mm, t, progress=False)
    b = stream_spacetime(rec, mm, t, progress=False, dtype=np.float16)
    for la, lb in zip(a.lines + [a.channel], b.lines + [b.channel]):
        assert lb.darkness.dtype == np.float16 and lb.detached.dtype == np.float16
        assert lb.intensity.dtype == np.float32
        np.testing.assert_array_equal(lb.darkness, la.darkness.astype(np.float16))
        np.testing.assert_array_equal(lb.detached, la.detached.astype(np.float16))
        np.testing.assert_array_equal(lb.intensity, la.intensity)
        assert np.abs(lb.darkness.astype(np.float32) - la.darkness).max() <= 4.9e-4
    with pytest.raises(ValueError, match="dtype"):
        stream_spacetime(rec, mm, t, progress=False, dtype=np.int16)


@pytest.mark.parametrize("sigma", [(2.0, 1.0), (1.0, 1.0), (0.7, 2.5), (3.0, 0.0), (0.0, 0.0)])
def test_smoothing_in_place_is_gaussian_blur_bit_for_bit(sigma):
    # the pass smooths into reused buffers (masks.smooth with out=, a separable filter);
    # compared with cv2.GaussianBlur (masks.smooth without out=): the very same float32
    # values, which the stored outputs' byte identity relies on
    from pipeline.masks import smooth

    rng = np.random.default_rng(11)
    img = rng.integers(0, 4096, (37, 83)).astype(np.float32)
    out = np.empty_like(img)
    assert smooth(img, *sigma, out=out) is out
    np.testing.assert_array_equal(out, smooth(img, *sigma))


def test_pass_restores_opencv_threads():
    import cv2
    rec = _random_recording(9, n=12)
    mm = build_mask_model(rec)
    n_cv = cv2.getNumThreads()
    stream_spacetime(rec, mm, np.arange(12) * 1e-3, progress=False, **_two_workers(), chunk_frames=4)
    assert cv2.getNumThreads() == n_cv
    # while the workers run, OpenCV runs each filter call on one thread (in every worker)
    map_tasks, _ = stream_workers(2)
    assert map_tasks(lambda i: cv2.getNumThreads(), 4) == [1, 1, 1, 1]
    assert cv2.getNumThreads() == n_cv
