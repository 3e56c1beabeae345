"""The frame cache's reading policy and the per-wave reading plan against their references.

References kept here: the former :class:`pipeline.slip.FrameCache` (blocks of 16 frames
read and copied, plain least-recently-used eviction) and the former
:func:`pipeline.slip.coverage` (every frame up to the end of the recording computed).
The new cache must hand out the same numbers whatever it keeps, read no more frames within
one :meth:`FrameCache.means` call, and hold no more memory; the slip of a wave must not
depend on the cache's size, and with room enough each frame of a wave is read once.
"""
from collections import OrderedDict

import numpy as np
import pytest

from pipeline.measure import ArrayRecording
from pipeline.slip import FrameCache, WaveGeometry, coverage
from pipeline.spacetime import read_rows


class _CountingRecording(ArrayRecording):
    """An ArrayRecording that counts the frames read through ``rows``."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.frames_asked = 0

    def rows(self, r0, r1, frames=None):
        self.frames_asked += 0 if frames is None else len(frames)
        return super().rows(r0, r1, frames)


class _OldCache(FrameCache):
    """The former reading policy: blocks of 16 frames, each copied out; LRU eviction."""

    def _load(self, frames, later=()):
        want = set(frames)
        missing = sorted(f for f in want if f not in self._raw)
        keep = max(self.max_frames, len(want))
        for f in list(self._raw):
            if len(self._raw) + len(missing) <= keep:
                break
            if f not in want:
                del self._raw[f]
        for i in range(0, len(missing), 16):
            chunk = missing[i:i + 16]
            block = read_rows(self.rec, self.r0, self.r1, chunk)
            self.frames_read += len(chunk)
            for f, img in zip(chunk, block):
                img = np.array(img)
                if f not in self._gain:
                    g = float(self.gains[f])
                    self._gain[f] = g if np.isfinite(g) and g > 0 else 1.0
                self._raw[f] = img
        for f in frames:
            self._raw.move_to_end(f)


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


@pytest.mark.parametrize("max_frames", [3, 8, 16, 40])
def test_cache_hands_out_the_same_numbers_as_the_former_cache(max_frames):
    rec, rng = _rec()
    gains = rng.uniform(0.8, 1.2, len(rec))
    gains[7] = np.nan                                    # falls back to 1, in both
    new = FrameCache(rec, None, 0, 30, max_frames=max_frames, gains=gains)
    old = _OldCache(rec, None, 0, 30, max_frames=max_frames, gains=gains)
    for step in range(40):
        kind = step % 3
        if kind == 0:
            reqs = _requests(rng, len(rec), int(rng.integers(1, 12)))
            for a, b in zip(new.means(reqs), old.means(reqs)):
                assert a.dtype == np.float32
                np.testing.assert_array_equal(a, b)
        else:
            frames, rows, cols = _requests(rng, len(rec), 1)[0]
            fn = "crop" if kind == 1 else "mean"
            np.testing.assert_array_equal(getattr(new, fn)(frames, rows, cols), getattr(old, fn)(frames, rows, cols))
        # memory: the frames held plus the spare buffers stay within the cache's size
        assert len(new._raw) <= max(max_frames, 16) and len(new._raw) + len(new._pool) <= max(max_frames, len(new._raw))
    # every frame read is counted
    assert new.frames_read == rec.frames_asked - old.frames_read


def test_means_keeps_the_frames_it_needs_later():
    # the cache (20 frames) holds 50..69; a request batch needs 0..19 and then 60..63:
    # the former LRU lets 60..63 go while reading 0..15 (and reads them again), the new
    # cache lets go of the frames nobody asked for first
    rec, rng = _rec(n=80)
    gains = np.ones(len(rec))
    counts = {}
    for name, cls in (("new", FrameCache), ("old", _OldCache)):
        cache = cls(rec, None, 0, 30, max_frames=20, gains=gains)
        cache.mean(list(range(50, 70)), (0, 5), (0, 5))
        before = cache.frames_read
        reqs = [(list(range(0, 20)), (0, 5), (0, 5)), (list(range(60, 64)), (2, 9), (3, 11))]
        got = cache.means(reqs)
        counts[name] = cache.frames_read - before
        ref = [np.mean([rec[f][r[0]:r[1], c[0]:c[1]].astype(np.float32) for f in fr], axis=0, dtype=np.float32)
               for fr, r, c in reqs]
        for a, b in zip(got, ref):
            np.testing.assert_array_equal(a, b)
    assert counts == {"new": 20, "old": 24}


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


def _coverage_ref(geoms, times, width, guard_px=4.0, wake_px=None, exposure_s=0.0):
    """The former coverage: every frame from the wave's first sighting to the end."""
    cov = np.zeros((times.size, width), bool)
    xs = np.arange(width)
    for g in geoms:
        wake = max(2.0 * g.half_width, 12.0) if wake_px is None else wake_px
        f0 = max(g.frame_first - 2, 0)
        f1 = times.size - 1
        t = times[f0:f1 + 1]
        xc = g.x(t)
        blur = abs(g.v) * exposure_s / 2
        lo = xc - g.half_width - guard_px - blur
        hi = xc + g.half_width + guard_px + blur
        if g.v > 0:
            lo = lo - wake
        else:
            hi = hi + wake
        m = (xs[None, :] >= lo[:, None]) & (xs[None, :] <= hi[:, None])
        t_end = times[min(g.frame_last, times.size - 1)] + (wake + 2 * g.half_width) / max(abs(g.v), 1e-12)
        m[t > t_end] = False
        cov[f0:f1 + 1] |= m
    return cov


@pytest.mark.parametrize("seed", range(6))
def test_coverage_equals_the_full_computation(seed):
    rng = np.random.default_rng(seed)
    n, width = 300, 200
    times = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))
    if seed == 5:
        times = rng.permutation(times)                  # not increasing: computed in full
    geoms = []
    for _ in range(int(rng.integers(1, 6))):
        v = float(rng.choice([-1, 1]) * rng.uniform(1e3, 2e5))
        f_first = int(rng.integers(0, n))
        f_last = min(n - 1, f_first + int(rng.integers(0, 80)))
        geoms.append(WaveGeometry(x0=float(rng.uniform(0, width)), v=v, t_ref=float(times[f_first]),
                                  half_width=float(rng.uniform(1, 20)), x_seen_min=0.0, x_seen_max=width,
                                  frame_first=f_first, frame_last=f_last))
    for kw in ({}, {"wake_px": 3.0, "exposure_s": 1e-4}, {"guard_px": 0.0}):
        np.testing.assert_array_equal(coverage(geoms, times, width, **kw), _coverage_ref(geoms, times, width, **kw))


def test_slip_of_a_wave_does_not_depend_on_the_cache_and_reads_each_frame_once():
    # a rendered wave measured with caches of 16 frames and of every frame: the same
    # windows, shifts and mean images; with room for all, every frame is read once
    from pipeline.masks import build_mask_model
    from pipeline.slip import measure_slip
    from pipeline.spacetime import stream_spacetime
    from pipeline.synth import SynthConfig, WaveSpec, render
    from pipeline.waves import detect_waves

    cfg = SynthConfig(width=512, height=64, n_frames=90, frame_interval_s=2e-4, seed=5,
                      waves=[WaveSpec("+", 0.08, 40e-6, t_start_s=6e-4)])
    frames, _ = render(cfg)
    rec = _CountingRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s)
    times = np.arange(cfg.n_frames) * cfg.frame_interval_s
    mm = build_mask_model(rec)
    st = stream_spacetime(rec, mm, times, workers=1, progress=False)
    tracks, _ = detect_waves(st.channel.darkness, times, [(l.name, l.darkness) for l in st.lines])
    g = WaveGeometry.from_track(tracks[0])
    covered = coverage([g], times, frames.shape[2])
    ra, rb = mm.channel.row_range(margin=0)
    out = {}
    for size in (16, 10_000):
        cache = FrameCache(rec, mm, ra, rb, max_frames=size, gains=st.gain)
        out[size] = (measure_slip(rec, mm, g, times, covered, cache), cache.frames_read)
    (small, _), (big, n_big) = out[16], out[10_000]
    assert len(big["windows"]) >= 5
    for key in ("dx_px", "dx_stderr_px", "n_windows"):
        assert small[key] == big[key]
    for a, b in zip(small["windows"], big["windows"]):
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]))
    used = set()
    for wnd in big["windows"]:
        used |= set(wnd["frames_before"]) | set(wnd["frames_after"])
    asked = _frames_asked(rec, mm, g, times, covered, ra, rb, st.gain)
    assert used <= asked and n_big == len(asked)


def _frames_asked(rec, mm, g, times, covered, ra, rb, gains):
    """The distinct frames a measure_slip asks its cache for."""
    from pipeline.slip import measure_slip

    asked = set()

    class Spy(FrameCache):
        def _load(self, frames, later=()):
            asked.update(int(f) for f in frames)
            return super()._load(frames, later)

    measure_slip(rec, mm, g, times, covered, Spy(rec, mm, ra, rb, max_frames=10_000, gains=gains))
    return asked
