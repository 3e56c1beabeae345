"""The per-frame segment finder against profiles of known dark zones (closed-form edges)."""
import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.special import erf

from pipeline.waves import find_segments, find_segments_block
from pipeline.waves.segments import above_level


def _soft_box(x, lo, hi, amp=1.0, soft=1.5):
    """A box from lo to hi with Gaussian (sigma ``soft``) edges: exactly amp / 2 at lo and hi."""
    k = soft * np.sqrt(2)
    return 0.5 * amp * (erf((x - lo) / k) - erf((x - hi) / k))


def test_segment_edges_of_a_box_at_half_level():
    # a box from x=20.3 to 34.8 with soft (Gaussian, sigma 1.5 px) edges: its profile is
    # 1/2 at the box edges (closed form with erf), so the half-level crossings are the
    # edges; 0.03 px: the linear interpolation error of an erf edge over one pixel
    x = np.arange(64, dtype=float)
    segs = find_segments(_soft_box(x, 20.3, 34.8), 0.1, frame=0, t=0.0)
    assert len(segs) == 1
    s = segs[0]
    assert abs(s.lead_lo - 20.3) < 0.03 and abs(s.lead_hi - 34.8) < 0.03
    # the darkness centroid and integrated darkness are sums over the whole pixels of the
    # half-peak span, 20..35 (the closed-form profile summed there; float64 rounding)
    u = np.arange(20, 36, dtype=float)
    zone = _soft_box(u, 20.3, 34.8)
    assert abs(s.mass - zone.sum()) < 1e-9
    assert abs(s.x_mass - (zone * u).sum() / zone.sum()) < 1e-9


def test_block_of_frames_finds_every_known_zone():
    # rows with boxes of known edges, several per row, some leaving the view (that edge
    # is NaN), on weak noise, at the detection scales; each box is found once, its edges
    # within 0.15 px (noise 0.005 against an edge slope of 0.13 per px: 0.04 px rms,
    # and up to 0.03 px of linear interpolation on an erf edge)
    rng = np.random.default_rng(5)
    n, w = 40, 400
    x = np.arange(w, dtype=float)
    D = rng.normal(0, 0.005, (n, w))
    truth = []
    for i in range(n):
        # far enough apart (> 70 px) that the 16 px smoothing does not join them into one run
        boxes = [(-30.0, 15.3 + 0.2 * i), (100.4 + 0.5 * i, 121.7 + 0.5 * i), (240.2, 280.9 - 0.3 * i),
                 (380.6 - 0.1 * i, 430.0)]
        truth.append(boxes)
        for lo, hi in boxes:
            D[i] += _soft_box(x, lo, hi, amp=0.5)
    scales = [0.0, 2.0, 6.0, 16.0]
    P = [D if s == 0 else gaussian_filter1d(D, s, axis=1, mode="nearest") for s in scales]
    got = find_segments_block(P, [0.05, 0.03, 0.02, 0.01], range(n), np.arange(n) * 2e-4)
    for i in range(n):
        assert len(got[i]) == 4, i
        for seg, (lo, hi) in zip(got[i], truth[i]):
            assert seg.frame == i and seg.t == i * 2e-4
            if lo < 0:
                assert np.isnan(seg.lead_lo) and seg.run_touches
            else:
                assert abs(seg.lead_lo - lo) < 0.15
            if hi > w:
                assert np.isnan(seg.lead_hi) and seg.run_touches
            else:
                assert abs(seg.lead_hi - hi) < 0.15
            assert abs(seg.peak - 0.5) < 0.03


def test_weak_wide_zone_is_found_on_a_coarse_scale_and_gaps_close():
    # a zone below the finest scale's level but clear once smoothed (a motion-blurred
    # smear) is found, edges at its half peak on the coarse profile: 1.2 px outside the
    # zone's edges there (the smoothed peak is 0.94 of the amplitude, erf edges of
    # sigma 16 px), so within 2 px; two zones 2 px apart are one segment (close_gap 3)
    x = np.arange(300, dtype=float)
    rng = np.random.default_rng(2)
    p = _soft_box(x, 100.0, 160.0, amp=0.04) + rng.normal(0, 0.01, x.size)
    P = [p, gaussian_filter1d(p, 16.0, mode="nearest")]
    segs = find_segments(P, [0.06, 0.01], frame=3, t=0.1)
    assert len(segs) == 1 and abs(segs[0].lead_lo - 100) < 2.0 and abs(segs[0].lead_hi - 160) < 2.0
    q = np.zeros(60)
    q[10:20] = 1.0
    q[22:30] = 1.0
    assert len(find_segments(q, 0.1, frame=0, t=0.0)) == 1
    assert len(find_segments(q, 0.1, frame=0, t=0.0, close_gap=1)) == 2


def test_float32_threshold_gives_the_float64_comparison():
    # reference: the float32 values compared with the float64 level after a cast (numpy)
    rng = np.random.default_rng(5)
    x = rng.normal(0, 0.05, 20000).astype(np.float32)
    f32 = [float(x[7]), float(np.nextafter(x[7], np.float32(1))), float(np.nextafter(x[7], np.float32(-1)))]
    levels = f32 + [f + d for f in f32 for d in (1e-12, -1e-12, 3e-9, -3e-9)] + \
        [0.0, -0.0, 0.013, 1e-30, -1e-30, 1e39, -1e39, np.inf, -np.inf, np.nan]
    x[:4] = [np.inf, -np.inf, np.nan, 0.0]
    x[4:7] = f32
    for lv in levels:
        lv = np.float64(lv)
        np.testing.assert_array_equal(above_level(x, lv), x.astype(np.float64) > lv, err_msg=repr(lv))
    # other precisions are compared as they are
    y = x.astype(np.float64)
    np.testing.assert_array_equal(above_level(y, np.float64(0.013)), y > 0.013)
