"""Faster kernels of pipeline.waves give bit-identical values to the implementations
they replaced (kept here as references)."""
import numpy as np
import pytest

from pipeline import waves
import bisect
import math

from pipeline.waves import Segment, WaveTrack, _seg_width, column_percentile, link_segments


def _column_percentile_ref(diagram, q):
    # the previous implementation: numpy's converting transposed copy, 64 columns a block
    diagram = np.asarray(diagram)
    n, w = diagram.shape
    out = np.empty(w, np.float32)
    vi = q / 100.0 * (n - 1)
    lo = int(np.floor(vi))
    hi = min(lo + 1, n - 1)
    g = np.float32(vi - lo)
    for c0 in range(0, w, 64):
        X = np.ascontiguousarray(diagram[:, c0:c0 + 64].T, dtype=np.float32)
        X.partition(lo, axis=1)
        a = X[:, lo]
        b = X[:, lo + 1:].min(axis=1) if hi != lo else a
        d = b - a
        v = a + d * g
        if g >= 0.5:
            v = b - d * (np.float32(1) - g)
        out[c0:c0 + X.shape[0]] = v
    return out


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
@pytest.mark.parametrize("shape", [(500, 300), (1, 7), (9, 1), (1, 1), (40, 129)])
def test_column_percentile_is_bit_identical_to_the_previous_kernel(dtype, shape):
    rng = np.random.default_rng(sum(shape))
    a = rng.normal(0.2, 0.1, shape).astype(dtype)
    a[::7] = a[::7].round(1)            # ties
    for q in (0.0, 25.0, 50.0, 99.0, 100.0):
        got = column_percentile(a, q)
        np.testing.assert_array_equal(got, _column_percentile_ref(a, q))
        np.testing.assert_allclose(got, np.percentile(a.astype(np.float32), q, axis=0), rtol=1e-6, atol=1e-7)
    # a strided (non-contiguous) view
    v = a[::2, ::-1]
    np.testing.assert_array_equal(column_percentile(v, 25.0), _column_percentile_ref(v, 25.0))


def test_float32_threshold_gives_the_float64_comparison():
    # reference: the float32 values compared with the float64 level after a cast
    rng = np.random.default_rng(5)
    x = rng.normal(0, 0.05, 20000).astype(np.float32)
    f32 = [float(x[7]), float(np.nextafter(x[7], np.float32(1))), float(np.nextafter(x[7], np.float32(-1)))]
    levels = f32 + [f + d for f in f32 for d in (1e-12, -1e-12, 3e-9, -3e-9)] + \
        [0.0, -0.0, 0.013, 1e-30, -1e-30, 1e39, -1e39, np.inf, -np.inf, np.nan]
    x[:4] = [np.inf, -np.inf, np.nan, 0.0]
    x[4:7] = f32
    for lv in levels:
        lv = np.float64(lv)
        np.testing.assert_array_equal(waves._above(x, lv), x.astype(np.float64) > lv, err_msg=repr(lv))
    # other precisions are compared as they are
    y = x.astype(np.float64)
    np.testing.assert_array_equal(waves._above(y, np.float64(0.013)), y > 0.013)


def _random_segments(seed, n_frames=400, w=300):
    # tracks of a few moving zones, partly outside the view (NaN edges), plus noise
    # segments; some frames empty
    rng = np.random.default_rng(seed)
    per = []
    zones = [(rng.uniform(0, w), rng.uniform(-6, 6), rng.uniform(4, 20)) for _ in range(6)]
    for f in range(n_frames):
        segs = []
        for x0, v, width in zones:
            c = x0 + v * f + rng.normal(0, 0.3)
            half = 0.5 * width * rng.uniform(0.3, 1.7)      # the width hint matters
            lo, hi = c - half, c + half
            if hi < 0 or lo > w or rng.random() < 0.1:
                continue
            lo = lo if lo > 0 and rng.random() > 0.3 else float("nan")
            hi = hi if hi < w and rng.random() > 0.3 else float("nan")
            segs.append((lo, hi, c))
        for _ in range(rng.poisson(3)):
            c = rng.uniform(0, w)
            segs.append((c - 2, c + 2 if rng.random() > 0.2 else float("nan"), c))
        segs.sort(key=lambda q: q[2])
        per.append([Segment(f, f * 2e-4, lo, hi, xm, 1.0, 1.0) for lo, hi, xm in segs])
    return per


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_link_segments_equals_the_previous_linker(seed):
    per = _random_segments(seed)
    got = link_segments(per, 150.0)
    ref = _link_segments_ref(per, 150.0)
    assert len(got) == len(ref) > 6
    assert any(len(t.segments) > 30 for t in got)      # long tracks: the hint slides
    for a, b in zip(got, ref):
        assert [id(s) for s in a.segments] == [id(s) for s in b.segments]


def _link_segments_ref(segments_per_frame: list[list[Segment]], max_jump_px: float,
                  max_gap_frames: int = 2) -> list[WaveTrack]:
    # the previous implementation (width hint: filter and sort the last 20 widths each time)
    active: list[dict] = []
    done: list[dict] = []
    isfinite = math.isfinite
    nan = float("nan")

    def width_hint(widths):
        # median of the last 20 finite widths, in plain Python (np.median's overhead
        # dominated the linking); same value as np.median
        ws = [x for x in widths[-20:] if x == x]
        n = len(ws)
        if not n:
            return nan
        ws.sort()
        return float(ws[n // 2]) if n % 2 else float((ws[n // 2 - 1] + ws[n // 2]) / 2)

    def xc_of(c, lo, hi, xm, wh):
        # _track_xc on plain floats
        if c is not None:
            return c
        if isfinite(lo) and isfinite(wh):
            return lo + 0.5 * wh
        if isfinite(hi) and isfinite(wh):
            return hi - 0.5 * wh
        return xm

    def line_of(pts):
        # np.polyfit(tt - tt[-1], xx, 1) over the last 12 points, closed form (plain
        # floats, one pass; the times of a track increase, so the span is last - first)
        tail = pts[-12:]
        t_last = tail[-1][0]
        if not t_last - tail[0][0] > 0:
            return 0.0, tail[-1][1], t_last
        m = len(tail)
        su = sx = suu = sux = 0.0
        for tq, xq in tail:
            u = tq - t_last
            su += u
            sx += xq
            suu += u * u
            sux += u * xq
        mt = su / m
        v = (sux - mt * sx) / (suu - mt * su)
        return v, sx / m - v * mt, t_last

    def new_track(s, c, lo, hi, xm, i):
        widths = [_seg_width(s)]
        return {"segs": [s], "pts": [(s.t, xm)], "widths": widths, "last": i,
                "wh": width_hint(widths), "line": None}

    for i, segs in enumerate(segments_per_frame):
        if not segs and not active:
            continue
        still = []
        for tr in active:
            (done if i - tr["last"] > max_gap_frames + 1 else still).append(tr)
        active = still
        if not segs:
            continue
        t_i = segs[0].t
        info = []
        for s in segs:
            lo, hi = s.lead_lo, s.lead_hi
            c = 0.5 * (lo + hi) if isfinite(lo) and isfinite(hi) else None
            info.append((c, lo, hi, s.x_mass))
        # segments seen whole, sorted by centre: a predicting track looks only at those
        # near its prediction (the others cost >= 1); the rest are looked at one by one
        whole = sorted((q[0], si) for si, q in enumerate(info) if q[0] is not None)
        whole_c = [q[0] for q in whole]
        partial = [si for si, q in enumerate(info) if q[0] is None]
        cands = []
        for ti, tr in enumerate(active):
            pts = tr["pts"]
            wh = tr["wh"]
            if len(pts) >= 2:
                if tr["line"] is None:
                    tr["line"] = line_of(pts)
                v, a, t_last = tr["line"]
                dt = t_i - t_last
                pred = a + v * dt
                gate = max(4.0, 0.6 * (wh if isfinite(wh) else 4.0), 0.35 * abs(v) * dt)
                pad = gate * (1.0 + 1e-9)
                for k in range(bisect.bisect_left(whole_c, pred - pad), bisect.bisect_right(whole_c, pred + pad)):
                    c, si = whole[k]
                    cost = abs(c - pred) / gate
                    if cost < 1.0:
                        cands.append((cost, ti, si))
                for si in partial:
                    c, lo, hi, xm = info[si]
                    cost = abs(xc_of(c, lo, hi, xm, wh) - pred) / gate
                    if cost < 1.0:
                        cands.append((cost, ti, si))
            else:
                pred = pts[-1][1]
                gate = max_jump_px
                last = tr["segs"][-1]
                lo_l = last.lead_lo if isfinite(last.lead_lo) else -math.inf
                hi_l = last.lead_hi if isfinite(last.lead_hi) else math.inf
                for si, (c, lo, hi, xm) in enumerate(info):
                    cost = abs(xc_of(c, lo, hi, xm, wh) - pred) / gate
                    if lo_l - 2 <= xm <= hi_l + 2:
                        cost = min(cost, 0.01)   # overlapping: the same zone
                    if cost < 1.0:
                        cands.append((cost, ti, si))
        cands.sort()
        used_t, used_s = set(), set()
        for cost, ti, si in cands:
            if ti in used_t or si in used_s:
                continue
            used_t.add(ti)
            used_s.add(si)
            tr = active[ti]
            s = segs[si]
            c, lo, hi, xm = info[si]
            tr["segs"].append(s)
            tr["widths"].append(hi - lo if c is not None else nan)
            tr["wh"] = width_hint(tr["widths"])
            tr["pts"].append((s.t, xc_of(c, lo, hi, xm, tr["wh"])))
            tr["line"] = None
            tr["last"] = i
        for si, s in enumerate(segs):
            if si not in used_s:
                active.append(new_track(s, *info[si], i))
    done.extend(active)
    tracks = [WaveTrack(segments=tr["segs"]) for tr in done]
    tracks.sort(key=lambda tr: tr.segments[0].frame)
    return tracks


def _noise_of_ref(src, sigma, max_pairs=None):
    # the previous implementation: the pair differences from two gathered copies
    n, w = src.shape
    max_pairs = waves.NOISE_MAX_PAIRS if max_pairs is None else max_pairs
    if n - 1 > max_pairs:
        run = 20
        starts = np.linspace(0, n - 1 - run, max(1, max_pairs // run)).round().astype(np.int64)
        pairs = np.unique((starts[:, None] + np.arange(run)[None, :]).ravel())
        rows = np.unique(np.concatenate([pairs, pairs + 1]))
        R = src.take(rows)
    else:
        pairs = np.arange(n - 1)
        rows = np.arange(n)
        R = src.block(0, n)
    i0, i1 = np.searchsorted(rows, pairs), np.searchsorted(rows, pairs + 1)
    S = np.empty(R.shape, np.float32)
    for a in range(0, R.shape[0], waves._BLOCK):
        S[a:a + waves._BLOCK] = waves.smooth_x(R[a:a + waves._BLOCK], sigma)
    d = S[i1]
    d -= S[i0]
    return waves._mad_destroy(d.ravel()) / np.sqrt(2)


@pytest.mark.parametrize("n,max_pairs", [(2, None), (300, None), (1500, None), (700, 100), (700, 30), (90, 19)])
def test_noise_of_equals_the_previous_estimator(n, max_pairs):
    rng = np.random.default_rng(n)
    raw = rng.normal(0, 0.05, (n, 130)).astype(np.float16)
    for kind in ("base", "diff"):
        for sigma in (0.0, 2.0, 6.0):
            src = waves._Rows(raw, kind, base=column_percentile(raw, 25.0), median_px=31)
            ref = waves._Rows(raw, kind, base=column_percentile(raw, 25.0), median_px=31)
            assert waves._noise_of(src, sigma, max_pairs) == _noise_of_ref(ref, sigma, max_pairs)


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
def test_derived_rows_equal_the_converted_copies_formula(dtype):
    # reference: convert each operand to float32, then subtract (the previous code)
    rng = np.random.default_rng(8)
    raw = rng.normal(0.3, 0.1, (40, 90)).astype(dtype)
    base = column_percentile(raw, 25.0)
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)    # noqa: E731
    frames = np.array([0, 3, 4, 17, 39])
    D = waves._Rows(raw, "base", base)
    np.testing.assert_array_equal(D.block(5, 30), f32(raw[5:30]) - base[None, :])
    np.testing.assert_array_equal(D.take(frames), f32(raw[frames]) - base[None, :])
    np.testing.assert_array_equal(D.take_cols(frames, 10, 50), f32(raw[frames, 10:50]) - base[None, 10:50])
    Dd = waves._Rows(raw, "diff", median_px=5)
    prev = np.maximum(frames - 1, 0)
    ref = waves.running_median_x(f32(raw[frames]) - f32(raw[prev]), 5)
    np.testing.assert_array_equal(Dd.take(frames), ref)
    np.testing.assert_array_equal(Dd.take_cols(frames, 10, 50), ref[:, 10:50])
    assert D.block(0, 2).dtype == Dd.take(frames).dtype == np.float32
