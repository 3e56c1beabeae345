"""The fast array kernels of pipeline.waves against the straightforward reference
implementations they replace (scipy.ndimage filters, np.percentile, np.median,
scipy.optimize.least_squares, the per-frame segment finder)."""
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d, median_filter
from scipy.optimize import least_squares

from pipeline import waves
from pipeline.waves import (Segment, column_percentile, detect_waves, find_segments_block, fit_line,
                            noise_level, running_median_x, smooth_x)
# the scalar half-peak walk (still used for single profiles) serves the reference finder below
from pipeline.waves import _half_crossing


@pytest.mark.parametrize("shape,size", [((7, 64), 31), ((5, 9), 31), ((40, 300), 5), ((3, 1), 3)])
def test_running_median_equals_scipy_median_filter(shape, size):
    # reference: scipy.ndimage.median_filter with a 1 x size footprint, 'nearest' borders
    rng = np.random.default_rng(1)
    a = rng.normal(0, 1, shape).astype(np.float32)
    a[:, ::7] = 0.25            # ties
    ref = median_filter(a, size=(1, size), mode="nearest")
    assert np.array_equal(running_median_x(a, size), ref)
    # float16 input: the same as filtering its float32 values
    h = a.astype(np.float16)
    assert np.array_equal(running_median_x(h, size), median_filter(h.astype(np.float32), size=(1, size),
                                                                   mode="nearest"))


@pytest.mark.parametrize("sigma", [0.0, 2.0, 6.0, 16.0])
def test_smooth_x_equals_scipy_gaussian_filter1d(sigma):
    # reference: scipy.ndimage.gaussian_filter1d along x, 'nearest' borders (float32 rounding)
    rng = np.random.default_rng(2)
    a = rng.normal(0, 1, (30, 257)).astype(np.float32)
    ref = gaussian_filter1d(a, sigma, axis=1, mode="nearest") if sigma else a
    out = smooth_x(a, sigma)
    assert out.dtype == np.float32 and out.shape == a.shape
    np.testing.assert_allclose(out, ref, rtol=0, atol=2e-6)
    np.testing.assert_allclose(smooth_x(a[3], sigma), ref[3], rtol=0, atol=2e-6)


def test_column_percentile_and_noise_level_equal_numpy():
    # references: np.percentile(axis=0, linear) and the MAD formula with np.median
    rng = np.random.default_rng(3)
    for n, w in ((1000, 70), (17, 5), (2, 3)):
        a = rng.normal(0, 1, (n, w)).astype(np.float32)
        for q in (0.0, 25.0, 50.0, 87.5, 100.0):
            np.testing.assert_allclose(column_percentile(a, q), np.percentile(a, q, axis=0), rtol=1e-6, atol=1e-7)
        d = np.diff(a, axis=0)
        ref = 1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2)
        assert noise_level(a) == pytest.approx(float(ref), rel=1e-6)
    a = rng.normal(0, 1, (20, 10))
    a[3, 4] = np.nan
    assert np.isnan(noise_level(a))      # as np.median: NaN in, NaN out


def test_fit_line_is_the_soft_l1_minimum_of_least_squares():
    # reference: scipy.optimize.least_squares(loss="soft_l1") with tight tolerances, the
    # same scale and start as fit_line uses; heavy-tailed noise and outliers
    rng = np.random.default_rng(4)
    for _ in range(60):
        n = int(rng.integers(3, 150))
        t = np.sort(rng.uniform(0, 0.03, n))
        x = 7.0 + rng.normal(0, 2000) * t + rng.standard_t(1.5, n) * rng.uniform(0.05, 2)
        f = fit_line(t, x)
        tt = t - t.mean()
        v0, a0 = np.polyfit(tt, x, 1)
        r0 = x - (a0 + v0 * tt)
        scale = max(1.4826 * np.median(np.abs(r0 - np.median(r0))), 0.15)
        ref = least_squares(lambda p: p[0] + p[1] * tt - x, [a0, v0], loss="soft_l1", f_scale=scale,
                            ftol=1e-15, xtol=1e-15, gtol=1e-15)
        assert abs(f.v - ref.x[1]) <= 1e-6 * f.se_v + 1e-9 * abs(ref.x[1])
        assert abs(f.x0 - ref.x[0]) <= 1e-6 * (abs(ref.x[0]) + scale)


def _find_segments_ref(profiles, levels, frame, t, min_len=2, close_gap=3):
    """The per-frame segment finder as it was before vectorisation (reference)."""
    profiles = [np.asarray(p, float) for p in profiles]
    above = np.zeros(profiles[0].size, bool)
    for p, lv in zip(profiles, levels):
        above |= p > lv
    if not above.any():
        return []
    d = np.diff(np.concatenate([[0], above.astype(np.int8), [0]]))
    runs = []
    for s, e in zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]):
        if runs and s - runs[-1][1] <= close_gap:
            runs[-1][1] = e
        else:
            runs.append([s, e])
    segs = []
    for s, e in runs:
        if e - s < min_len:
            continue
        found = False
        for p, lv in zip(profiles, levels):
            ip = s + int(np.argmax(p[s:e]))
            peak = float(p[ip])
            if peak >= 2.0 * lv:
                found = True
                break
        if not found:
            continue
        lo = _half_crossing(p, ip, -1, 0.5 * peak)
        hi = _half_crossing(p, ip, +1, 0.5 * peak)
        a = int(np.floor(lo)) if np.isfinite(lo) else 0
        b = int(np.ceil(hi)) + 1 if np.isfinite(hi) else p.size
        wgt = np.clip(profiles[0][a:b], 0, None)
        xm = float(np.sum(wgt * np.arange(a, b)) / wgt.sum()) if wgt.sum() > 0 else float(ip)
        pc = np.clip(profiles[-1][s:e], 0, None)
        xr = float(np.sum(pc * np.arange(s, e)) / pc.sum()) if pc.sum() > 0 else float(ip)
        segs.append(Segment(frame, float(t), lo, hi, xm, peak, float(wgt.sum()), xr, bool(s == 0 or e == p.size)))
    return segs


def test_block_segments_equal_the_per_frame_reference():
    # noisy rows with dark bumps of many widths (some touching the borders, some weak
    # enough to need a coarse scale), smoothed at the detection scales
    rng = np.random.default_rng(5)
    n, w = 60, 400
    x = np.arange(w)
    D = rng.normal(0, 0.02, (n, w)).astype(np.float32)
    for i in range(n):
        for _ in range(int(rng.integers(0, 5))):
            c, hw, amp = rng.uniform(-20, w + 20), rng.uniform(1, 40), rng.uniform(0.03, 0.6)
            D[i] += (amp * np.clip(hw + 1 - np.abs(x - c), 0, 1)).astype(np.float32)
    scales = [0.0, 2.0, 6.0, 16.0]
    P = [D if s == 0 else gaussian_filter1d(D, s, axis=1, mode="nearest") for s in scales]
    levels = [0.1, 0.05, 0.03, 0.02]
    times = np.arange(n) * 2e-4
    got = find_segments_block(P, levels, range(n), times, scales=scales)
    n_seg = 0
    for i in range(n):
        ref = _find_segments_ref([p[i] for p in P], levels, i, times[i])
        assert len(got[i]) == len(ref)
        for a, b in zip(got[i], ref):
            n_seg += 1
            assert (a.frame, a.run_touches) == (b.frame, b.run_touches)
            for f in ("t", "lead_lo", "lead_hi", "x_mass", "peak", "mass", "x_run"):
                np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=1e-12, atol=1e-10)
    assert n_seg > 50


def test_difference_rows_equal_the_whole_array_formula():
    # reference: the running median of the whole frame-difference diagram (row 0 = 0)
    rng = np.random.default_rng(6)
    a = rng.normal(0, 1, (600, 90)).astype(np.float32)
    d = np.zeros_like(a)
    d[1:] = a[1:] - a[:-1]
    ref = median_filter(d, size=(1, 31), mode="nearest")
    r = waves._Rows(a, "diff", median_px=31)
    blocks = np.concatenate([r.block(s, min(600, s + 256)) for s in range(0, 600, 256)])
    assert np.array_equal(blocks, ref)
    frames = [0, 1, 255, 256, 599]
    assert np.array_equal(r.take(frames), ref[frames])
    # and the block-wise noise of a smoothed version equals noise_level of the whole
    assert waves._noise_of(r, 6.0) == pytest.approx(noise_level(gaussian_filter1d(ref, 6.0, axis=1,
                                                                                  mode="nearest")), rel=1e-5)


def test_float16_diagrams_give_the_float32_detections():
    # a moving dark box whose values are exact in float16: the same waves from both dtypes
    dt = 2e-4
    n, w = 200, 256
    rng = np.random.default_rng(7)
    x = np.arange(w)
    D = np.round(rng.normal(0, 0.01, (n, w)) * 1024) / 1024
    for i in range(n):
        D[i] += np.clip(np.minimum(x + 0.5 - (-10 + 2.5 * i - 6), (-10 + 2.5 * i + 6) - (x - 0.5)), 0, 1) * 0.5
    D32 = D.astype(np.float32)
    D16 = D.astype(np.float16)
    assert np.array_equal(D16.astype(np.float32), D32)
    t32, _ = detect_waves(D32, np.arange(n) * dt, [("P1", D32), ("P2", D32), ("P3", D32)])
    t16, _ = detect_waves(D16, np.arange(n) * dt, [("P1", D16), ("P2", D16), ("P3", D16)])
    assert len(t32) == len(t16) == 1
    assert t32[0].v_px_s == t16[0].v_px_s and t32[0].se_v_px_s == t16[0].se_v_px_s
    assert abs(t32[0].v_px_s * dt - 2.5) < 0.03


def test_sampled_noise_level_estimates_the_whole_diagram_noise():
    # a long diagram (more frame pairs than NOISE_MAX_PAIRS): the level from the evenly
    # spread runs of pairs must agree with noise_level over all pairs (white noise of
    # known sigma 0.01 plus static texture, which the frame differences remove)
    rng = np.random.default_rng(8)
    n, w = 3 * waves.NOISE_MAX_PAIRS, 300
    D = (rng.normal(0, 0.01, (n, w)) + rng.normal(0, 0.3, w)[None, :]).astype(np.float32)
    r = waves._Rows(D, "base", column_percentile(D, 25.0))
    full = noise_level(D)
    assert full == pytest.approx(0.01, rel=0.01)
    assert waves._noise_of(r, 0.0) == pytest.approx(full, rel=0.01)
    sm = noise_level(gaussian_filter1d(D, 6.0, axis=1, mode="nearest"))
    assert waves._noise_of(r, 6.0) == pytest.approx(sm, rel=0.03)


def test_vectorised_line_edges_equal_the_per_row_reference():
    # reference: waves._edges_near applied row by row
    rng = np.random.default_rng(9)
    k, w = 40, 200
    x = np.arange(w)
    R = rng.normal(0, 0.01, (k, w)).astype(np.float32)
    xp = rng.uniform(-5, w + 5, k)
    for j in range(k):
        R[j] += (0.4 * np.exp(-0.5 * ((x - xp[j] - rng.normal(0, 2)) / 5.0) ** 2)).astype(np.float32)
    lo, hi = waves._edges_near_rows(R, xp, 6.0, 5.0, 0.05)
    for j in range(k):
        a, b, _ = waves._edges_near(R[j].astype(np.float64), float(xp[j]), 6.0, 5.0, 0.05)
        np.testing.assert_allclose([lo[j], hi[j]], [a, b], rtol=0, atol=1e-9)
    assert np.isfinite(lo).sum() > 20


def test_threaded_passes_give_the_sequential_detections():
    # compared with threads=1 (the passes one after the other): a slow and a fast wave
    # (the difference pass finds the fast one too; its twin test decides between them)
    dt = 2e-4
    n, w = 240, 320
    rng = np.random.default_rng(12)
    x = np.arange(w)
    D = rng.normal(0, 0.01, (n, w))
    for i in range(n):
        for x0, v, hw in ((-10.0, 1.5, 6.0), (330.0, -9.0, 10.0)):
            c = x0 + v * i
            D[i] += np.clip(np.minimum(x + 0.5 - (c - hw), (c + hw) - (x - 0.5)), 0, 1) * 0.5
    D = D.astype(np.float32)
    lines = [("P1", D), ("P2", D * 0.9), ("P3", D)]
    t1, i1 = detect_waves(D, np.arange(n) * dt, lines, threads=1)
    t2, i2 = detect_waves(D, np.arange(n) * dt, lines, threads=2)
    assert len(t1) == len(t2) >= 1 and i1 == i2
    for a, b in zip(t1, t2):
        assert (a.v_px_s, a.se_v_px_s, a.width_px, a.source) == (b.v_px_s, b.se_v_px_s, b.width_px, b.source)
        assert [s.frame for s in a.segments] == [s.frame for s in b.segments]
