"""The frame cache (pipeline/slip/framecache.py) against the plain computation.

Reference: each frame's channel rows as float32, divided by its flicker gain, cropped,
and ``np.mean`` over the frames. The cache must hand out those numbers whatever it keeps,
count every frame it reads, copy what it keeps, stay within its size, and read a frame
needed again later in a batch of requests only once.
"""
import numpy as np
import pytest

from pipeline.masks import Channel, MaskModel, smooth
from pipeline.measure import ArrayRecording
from pipeline.slip import FrameCache


class _CountingRecording(ArrayRecording):
    """An ArrayRecording that counts the frames read through ``rows``."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.frames_asked = 0

    def rows(self, r0, r1, frames=None):
        self.frames_asked += 0 if frames is None else len(frames)
        return super().rows(r0, r1, frames)


def _rec(n=120, h=30, w=50, seed=0):
    rng = np.random.default_rng(seed)
    frames = rng.integers(100, 4000, size=(n, h, w)).astype(np.uint16)
    return _CountingRecording(frames, pixel_size_m=2.8e-6, frame_interval_s=1e-3), rng


def _requests(rng, n_frames, k):
    out = []
    for _ in range(k):
        f0 = int(rng.integers(0, n_frames - 10))
        frames = sorted(set(int(x) for x in f0 + rng.integers(0, 10, size=int(rng.integers(1, 9)))))
        r0 = int(rng.integers(0, 20))
        c0 = int(rng.integers(0, 40))
        out.append((frames, (r0, r0 + int(rng.integers(1, 10))), (c0, c0 + int(rng.integers(1, 10)))))
    return out


def _truth(frames, gains, r0, f_list, rows, cols):
    """The plain computation: float32 raw rows / gain (1 where not finite or not > 0)."""
    out = []
    for f in f_list:
        g = float(gains[f])
        g = g if np.isfinite(g) and g > 0 else 1.0
        out.append(np.asarray(frames[f, r0:], np.float32)[slice(*rows), slice(*cols)] / np.float32(g))
    return np.stack(out)


@pytest.mark.parametrize("max_frames", [3, 8, 16, 40])
def test_cache_hands_out_the_plain_numbers_whatever_it_keeps(max_frames):
    rec, rng = _rec()
    frames = np.stack([rec[f] for f in range(len(rec))])
    gains = rng.uniform(0.8, 1.2, len(rec))
    gains[7] = np.nan                                    # falls back to 1
    cache = FrameCache(rec, None, 0, 30, max_frames=max_frames, gains=gains)
    for step in range(40):
        kind = step % 3
        if kind == 0:
            reqs = _requests(rng, len(rec), int(rng.integers(1, 12)))
            for got, (fr, rows, cols) in zip(cache.means(reqs), reqs):
                assert got.dtype == np.float32
                np.testing.assert_array_equal(got, _truth(frames, gains, 0, fr, rows, cols).mean(axis=0))
        else:
            fr, rows, cols = _requests(rng, len(rec), 1)[0]
            ref = _truth(frames, gains, 0, fr, rows, cols)
            if kind == 1:
                np.testing.assert_array_equal(cache.crop(fr, rows, cols), ref)
            else:
                np.testing.assert_array_equal(cache.mean(fr, rows, cols), ref.mean(axis=0))
        # memory: the frames held plus the spare buffers stay within the cache's size
        assert len(cache._raw) <= max(max_frames, 16)
        assert len(cache._raw) + len(cache._pool) <= max(max_frames, len(cache._raw))
    # every frame read is counted
    assert cache.frames_read == rec.frames_asked


def test_means_keeps_the_frames_it_needs_later():
    # the cache (20 frames) holds 50..69; a request batch needs 0..19 and then 60..63:
    # a plain least-recently-used cache would let 60..63 go while reading 0..15 (and read
    # them again: 24 reads); this one lets go of the frames nobody asked for first (20)
    rec, rng = _rec(n=80)
    gains = np.ones(len(rec))
    cache = FrameCache(rec, None, 0, 30, max_frames=20, gains=gains)
    cache.mean(list(range(50, 70)), (0, 5), (0, 5))
    before = cache.frames_read
    reqs = [(list(range(0, 20)), (0, 5), (0, 5)), (list(range(60, 64)), (2, 9), (3, 11))]
    got = cache.means(reqs)
    ref = [np.mean([rec[f][r[0]:r[1], c[0]:c[1]].astype(np.float32) for f in fr], axis=0, dtype=np.float32)
           for fr, r, c in reqs]
    for a, b in zip(got, ref):
        np.testing.assert_array_equal(a, b)
    assert cache.frames_read - before == 20


def test_cache_copies_a_view_into_a_larger_array():
    # a recording whose rows() hands out views of one big array: the cache must not keep
    # (nor alias) it
    class ViewRec(ArrayRecording):
        def rows(self, r0, r1, frames=None):
            f = np.asarray(frames)
            assert f.size and np.all(np.diff(f) == 1) or f.size == 1
            return self._a[f[0]:f[-1] + 1, r0:r1]

    frames = np.arange(6 * 4 * 5, dtype=np.uint16).reshape(6, 4, 5)
    rec = ViewRec(frames, pixel_size_m=1e-6, frame_interval_s=1e-3)
    cache = FrameCache(rec, None, 0, 4, max_frames=2, gains=np.ones(6))
    a = cache.crop([1], (0, 4), (0, 5))[0]
    frames[1] += 1000                                    # the cache holds its own copy
    np.testing.assert_array_equal(cache.crop([1], (0, 4), (0, 5))[0], a)
    assert not any(np.shares_memory(v, frames) for v in cache._raw.values())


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


def test_marker_templates_in_one_pass_equal_one_mean_each():
    # reference: FrameCache.mean per marker patch, one at a time
    rng = np.random.default_rng(0)
    frames = rng.integers(100, 4000, size=(30, 40, 60)).astype(np.uint16)
    rec = ArrayRecording(frames, pixel_size_m=2.8e-6, frame_interval_s=1e-3)
    cache = FrameCache(rec, None, 5, 35, max_frames=4, gains=rng.uniform(0.9, 1.1, 30))
    ref_frames = [3, 4, 5, 6, 7, 8, 9, 10]
    reqs = [(ref_frames, (cy - 6, cy + 7), (cx - 6, cx + 7)) for cy, cx in [(6, 6), (10, 30), (23, 53), (10, 30)]]
    got = cache.means(reqs)
    for (fr, rows, cols), g in zip(reqs, got):
        np.testing.assert_array_equal(g, cache.mean(fr, rows, cols))
