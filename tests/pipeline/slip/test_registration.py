"""The batched / cropped routines of the per-wave stage against their straightforward references.

Every fast routine (stacked band-pass, stacked template matching, batched half-spectrum
registration, single-kth medians, the cropping frame cache, bincount blob sums, the
geometric marker pre-selection) is compared with the plain per-patch computation it
replaces, on random data: the same numbers to rounding.
"""
import numpy as np
import pytest
from scipy import ndimage
from scipy.ndimage import gaussian_filter, shift as nd_shift

from pipeline.masks import Channel, MaskModel, smooth
from pipeline.measure import ArrayRecording
from pipeline.slip.registration import _median_rows
from pipeline.parallel import single_threaded
from pipeline.slip import (FrameCache, prepare_texture, prepare_texture_stack, shift_scores,
                           shift_scores_stack, texture_shift, texture_shift_stack)


def _texture(h, w, seed, scale=2.0):
    rng = np.random.default_rng(seed)
    return gaussian_filter(rng.normal(size=(h, w)), scale).astype(np.float32)


@pytest.mark.parametrize("shape", [(5, 20, 27), (3, 190, 60), (4, 3, 3), (2, 9, 200), (3, 2, 5), (1, 40, 41)])
def test_prepare_texture_stack_equals_per_slice(shape):
    # reference: prepare_texture called on each slice alone (its own borders, its own robust scale)
    rng = np.random.default_rng(sum(shape))
    stack = (rng.normal(size=shape) * 50 + 2000).astype(np.float32)
    stack[0, 0, 0] = 60000.0            # an outlier: the 4-sigma clip must act per slice
    valid = rng.random(shape[1:]) > 0.1
    for v in (None, valid):
        for taper in (True, False):
            ref = np.stack([prepare_texture(x, v, taper) for x in stack])
            new = prepare_texture_stack(stack, v, taper)
            assert new.dtype == np.float32
            # float32 rounding: relative to the result, and to the input's magnitude (the
            # high-pass subtracts two numbers of the input's size)
            np.testing.assert_allclose(new, ref, rtol=0, atol=1e-5 * np.abs(ref).max() + 1e-8 * np.abs(stack).max())


def test_median_rows_equals_numpy_median():
    # reference: np.median (two-kth partition); odd and even counts, ties, float32
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 4, 881, 882, 20000):
        a = rng.normal(size=(4, n)).astype(np.float32)
        a[1, : n // 2] = 0.0
        assert np.array_equal(_median_rows(a), np.median(a, axis=1))
        assert float(_median_rows(a[2])) == float(np.median(a[2]))


def test_shift_scores_stack_equals_per_strip():
    # reference: shift_scores on each after-strip alone
    rng = np.random.default_rng(5)
    big = _texture(40, 300, 1)
    afters = np.stack([np.roll(big, int(rng.integers(-30, 30)), axis=1)
                       + rng.normal(0, 0.05, big.shape).astype(np.float32) for _ in range(7)])
    before = prepare_texture(big[4:36, 100:160], taper=False)
    wide = prepare_texture_stack(afters[:, 2:38, 40:280], taper=False)
    sc, dys = shift_scores_stack(before, wide, 60, 2, 80)
    for k in range(len(afters)):
        s1, d1 = shift_scores(before, wide[k], 60, 2, 80)
        np.testing.assert_allclose(sc[k], s1, atol=1e-6)
        assert np.array_equal(np.isnan(sc[k]), np.isnan(s1))
        assert np.array_equal(dys[k], d1)
        assert np.nanargmax(sc[k]) == np.nanargmax(s1)


def _reference_shift(before, after, upsample=20):
    """The straightforward registration: full complex spectrum, the upsampled DFT by
    explicit sums over every frequency (no half-spectrum, no batching)."""
    A = np.fft.fft2(before.astype(np.float64))
    B = np.fft.fft2(after.astype(np.float64))
    X = B * np.conj(A)
    cc = np.fft.ifft2(X).real
    H, W = cc.shape
    iy, ix = np.unravel_index(int(np.argmax(cc)), cc.shape)
    y0 = iy if iy <= H // 2 else iy - H
    x0 = ix if ix <= W // 2 else ix - W
    n = 2 * upsample + 1
    oy = y0 + (np.arange(n) - (n - 1) / 2) / upsample
    ox = x0 + (np.arange(n) - (n - 1) / 2) / upsample
    ky, kx = np.fft.fftfreq(H), np.fft.fftfreq(W)
    C = np.einsum("ah,hw,wb->ab", np.exp(2j * np.pi * oy[:, None] * ky[None]), X,
                  np.exp(2j * np.pi * kx[:, None] * ox[None])).real
    a, b = np.unravel_index(int(np.argmax(C)), C.shape)

    def para(p, q, r):
        d = p - 2 * q + r
        return 0.0 if d >= 0 else 0.5 * (p - r) / d
    fy = para(C[a - 1, b], C[a, b], C[a + 1, b]) if 0 < a < n - 1 else 0.0
    fx = para(C[a, b - 1], C[a, b], C[a, b + 1]) if 0 < b < n - 1 else 0.0
    q = C[a, b] / (np.sqrt(np.sum(before.astype(float) ** 2) * np.sum(after.astype(float) ** 2)) * H * W)
    return oy[a] + fy / upsample, ox[b] + fx / upsample, q


@pytest.mark.parametrize("shape", [(40, 64), (41, 63), (186, 96), (186, 40), (31, 40), (40, 33)])
def test_texture_shift_stack_equals_full_spectrum_reference(shape):
    # even and odd sizes (the Nyquist row and column of the half spectrum)
    H, W = shape
    rng = np.random.default_rng(H * W)
    big = _texture(H, W + 100, H)
    before = prepare_texture(big[:, 50:50 + W])
    afters = np.stack([prepare_texture(nd_shift(big, (rng.uniform(-2, 2), rng.uniform(-3, 3)), order=3,
                                                mode="nearest")[:, 50:50 + W]
                                       + rng.normal(0, 0.3, (H, W)).astype(np.float32)) for _ in range(5)])
    with single_threaded():
        res = texture_shift_stack(before, afters)
    for k in range(len(afters)):
        ref = _reference_shift(before, afters[k])
        np.testing.assert_allclose(res[k], ref, atol=1e-9)
        np.testing.assert_allclose(texture_shift(before, afters[k]), ref, atol=1e-9)


def test_texture_shift_finds_known_subpixel_shift():
    # compared with the imposed shift (independent of any implementation detail)
    big = _texture(48, 200, 9)
    for d in (-0.7, 0.25, 0.9):
        moved = nd_shift(big, (0.3, d), order=3, mode="nearest")
        dy, dx, q = texture_shift(prepare_texture(big[:, 60:124]), prepare_texture(moved[:, 60:124]))
        assert abs(dx - d) < 0.06 and abs(dy - 0.3) < 0.06 and q > 0.8


def _mm(h, w):
    ch = Channel(5.0, 0.0, h - 5.0, 0.0, width=w, height=h)
    C = np.full((h, w), 1000.0, np.float32)
    B = np.full((h, w), 100.0, np.float32)
    return MaskModel(C, B, C.copy(), 0.5, ch, np.ones((h, w), bool))


def test_frame_cache_crops_equal_whole_frame_correction():
    # reference: the whole channel rows of a frame as float32, divided by its gain, then cropped
    rng = np.random.default_rng(11)
    frames = rng.integers(0, 4000, (30, 40, 64)).astype(np.uint16)
    rec = ArrayRecording(frames, 2.8e-6, 1e-3)
    mm = _mm(40, 64)
    gains = rng.uniform(0.9, 1.1, 30)
    cache = FrameCache(rec, mm, 5, 35, max_frames=8, gains=gains)
    for fr in ([3], [0, 1, 2, 9], list(range(10, 22)), [4, 25, 3]):
        ref = np.stack([np.asarray(frames[f, 5:35], np.float32) / float(gains[f]) for f in fr])
        assert np.array_equal(cache.crop(fr, (2, 20), (7, 50)), ref[:, 2:20, 7:50])
        assert np.array_equal(cache.mean(fr, (0, 30), (0, 64)), ref.mean(axis=0))
        assert np.array_equal(cache.get(fr), ref)
    # several means at once, each frame read once: the same arrays as one mean at a time
    reqs = [([1, 2, 3], (0, 10), (5, 20)), ([2, 3, 4, 5], (3, 30), (0, 64)), ([27], (0, 30), (1, 2))]
    for got, (fr, rows, cols) in zip(cache.means(reqs), reqs):
        assert np.array_equal(got, cache.mean(fr, rows, cols))
    # bounded: at most max_frames frames (or the frames of one request) kept, as stored (uint16)
    assert len(cache._raw) <= 12 and all(a.dtype == np.uint16 for a in cache._raw.values())
    # without the streaming pass's gains: the mask model's gain of each frame
    cache2 = FrameCache(rec, mm, 5, 35)
    f = 7
    g = mm.gain(smooth(np.asarray(frames[f, 5:35], np.float32), *mm.sigma_px), 5, presmoothed=True)
    assert np.array_equal(cache2.crop([f])[0], np.asarray(frames[f, 5:35], np.float32) / g)


def test_detect_particles_equals_ndimage_sums():
    # reference: scipy.ndimage.sum per label for area and weighted centroids
    from pipeline.tracks import detect_particles
    h, w = 50, 90
    mm = _mm(h, w)
    rng = np.random.default_rng(2)
    img = np.full((h, w), 1000.0, np.float32) + rng.normal(0, 20, (h, w)).astype(np.float32)
    yy, xx = np.mgrid[0:h, 0:w]
    for (x0, y0, r) in ((20, 12, 3), (50, 25, 2.2), (80, 18, 4), (1, 30, 3), (40, 40, 1.5)):
        img[(xx - x0) ** 2 + (yy - y0) ** 2 <= r * r] = 150.0
    got = detect_particles(img, mm, 0, 0)
    n = (smooth(img, 1.0, 1.0) - 100.0) / 900.0
    lab, nlab = ndimage.label(n < 0.55)
    idx = np.arange(1, nlab + 1)
    wgt = np.clip(0.55 - n, 0, None)
    m = ndimage.sum(wgt, lab, idx)
    cy = ndimage.sum(wgt * yy, lab, idx) / m
    cx = ndimage.sum(wgt * xx, lab, idx) / m
    area = ndimage.sum(np.ones_like(n), lab, idx)
    ref = []
    for k, (ys, xs) in enumerate(ndimage.find_objects(lab)):
        if 3 <= area[k] <= 600 and not (ys.start == 0 or xs.start == 0 or ys.stop == h or xs.stop == w):
            ref.append((cx[k], cy[k]))
    np.testing.assert_allclose(got, np.array(ref), atol=1e-9)
    assert len(got) == 4        # of 5 blobs, the one on the border is left out


def test_marker_preselection_keeps_the_marker_profile():
    # reference: marker_profile over every marker (no geometry) on a synthetic wave with
    # markers; skipping the markers the zone never reaches must not change the output
    from pipeline.masks import build_mask_model
    from pipeline.slip import WaveGeometry, coverage, measure_slip
    from pipeline.spacetime import stream_spacetime
    from pipeline.synth import SynthConfig, WaveSpec, render
    from pipeline.tracks import marker_profile, particle_step, particles_with_step
    from pipeline.waves import detect_waves
    cfg = SynthConfig(width=256, height=96, n_frames=90, frame_interval_s=2e-4, seed=7, marker_density=4.0,
                      waves=[WaveSpec("+", 0.05, 40e-6, t_start_s=6e-4)])
    frames, truth = render(cfg)
    rec = ArrayRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s)
    times = np.arange(cfg.n_frames) * cfg.frame_interval_s
    mm = build_mask_model(rec)
    st = stream_spacetime(rec, mm, times, workers=1, progress=False)
    tracks, _ = detect_waves(st.channel.darkness, times, [(l.name, l.darkness) for l in st.lines])
    g = WaveGeometry.from_track(tracks[0])
    covered = coverage([g], times, frames.shape[2])
    ra, rb = mm.channel.row_range(margin=0)
    cache = FrameCache(rec, mm, ra, rb, gains=st.gain)
    sl = measure_slip(rec, mm, g, times, covered, cache)
    wins = sl["windows"]
    _, _, tdf = particle_step(wins, mm, 40.0, mm.channel.slope)
    follow = tdf if len(tdf) else particles_with_step(wins, mm, sl["dx_px"], mm.channel.slope)
    mid = wins[len(wins) // 2]
    all_markers = marker_profile(cache, mm, follow, mid, times, cfg.pixel_size_m)
    selected = marker_profile(cache, mm, follow, mid, times, cfg.pixel_size_m, geom=g)
    assert len(all_markers) > 0
    assert selected.reset_index(drop=True).equals(all_markers.reset_index(drop=True))


def test_single_threaded_restores_thread_counts():
    import cv2

    from pipeline.parallel import blas_threads as _blas_threads
    before = (cv2.getNumThreads(), _blas_threads())
    with single_threaded():
        assert cv2.getNumThreads() == 1
        assert _blas_threads() in (0, 1)       # 0: numpy does not use OpenBLAS here
    assert (cv2.getNumThreads(), _blas_threads()) == before
