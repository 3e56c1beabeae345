"""Space–time diagrams: values against hand-made recordings, streaming reads, exact times."""
import os

import numpy as np
import pytest

from pipeline.masks import build_mask_model
from pipeline.measure import ArrayRecording
from pipeline.parallel import processes_available
from pipeline.spacetime import stream_spacetime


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
    st = stream_spacetime(rec, mm, np.arange(30) * 1e-3, progress=False, workers=1)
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
    st2 = stream_spacetime(rec, mm, t, progress=False, workers=2, chunk_frames=16)
    reads = list(rec.row_reads)
    # every frame exactly once (whoever read it), only a band of rows around the channel
    seen = sorted(f for _, _, fr in reads for f in fr)
    assert seen == list(range(70))
    assert len({(a, b) for a, b, _ in reads}) == 1
    r0, r1 = reads[0][:2]
    assert r0 >= 10 and r1 <= 46
    st1 = stream_spacetime(rec, mm, t, progress=False, workers=1)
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


# --------------------------------------------------------------------------- fast path vs reference
# The streaming pass's per-frame work (pipeline.spacetime._process_chunk, reused buffers,
# core-row column sums, one-partition medians) is compared with the straightforward numpy
# implementation it replaced (commit 94af27b), kept here verbatim as the reference.
def _reference_plan(mm, r0, r1, weights, ch_mask_rows):
    valid = mm.valid_mask[r0:r1]
    B = mm.background_level[r0:r1].astype(np.float32)
    span = mm._span(r0, r1).astype(np.float32)
    lines = []
    for W in weights:
        W = np.where(valid, W, 0.0).astype(np.float32)
        W /= np.maximum(W.sum(axis=0, keepdims=True), 1e-6)
        rows = np.flatnonzero(W.any(axis=1))
        a, b = (int(rows[0]), int(rows[-1]) + 1) if rows.size else (0, 1)
        Wb = np.ascontiguousarray(W[a:b])
        lines.append((a, b, Wb, np.ascontiguousarray(Wb / span[a:b]), (Wb * B[a:b] / span[a:b]).sum(axis=0)))
    sel = mm._gain_sel[r0:r1]
    if sel.sum() < 20:
        sel = valid
    idx = np.flatnonzero(sel)
    if idx.size > 3000:
        idx = idx[:: idx.size // 3000]
    return dict(lines=lines, T=(B + mm.threshold * span).astype(np.float32), det_mask=ch_mask_rows & valid,
                gidx=idx, ref=np.maximum(mm.reference[r0:r1].ravel()[idx], 1e-6), B_sel=B.ravel()[idx],
                span_sel=span.ravel()[idx])


def _reference_chunk(mm, plan, block):
    from pipeline.masks import smooth
    k, nr, w = block.shape
    raw = np.asarray(block, np.float32)
    sm = np.stack([smooth(raw[j], *mm.sigma_px) for j in range(k)])
    smf = sm.reshape(k, -1)[:, plan["gidx"]]
    ratio = smf / plan["ref"][None, :]
    g = np.median(ratio, axis=1)
    n_sel = (smf / g[:, None] - plan["B_sel"][None]) / plan["span_sel"][None]
    keep = n_sel > mm.threshold + 0.15
    for j in range(k):
        if keep[j].sum() >= 20:
            g[j] = np.median(ratio[j, keep[j]])
    g = np.where(np.isfinite(g) & (g > 0), g, 1.0)
    det = ((sm <= g[:, None, None].astype(np.float32) * plan["T"][None]) & plan["det_mask"][None]).astype(np.float32)
    inv_g = (1.0 / g).astype(np.float32)[:, None]
    out = []
    for a, b, Wb, Ws, const in plan["lines"]:
        out.append((np.einsum("krx,rx->kx", raw[:, a:b], Wb), np.einsum("krx,rx->kx", det[:, a:b], Wb),
                    1.0 - inv_g * np.einsum("krx,rx->kx", sm[:, a:b], Ws) + const))
    return out, g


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


import pytest  # noqa: E402


@pytest.mark.parametrize("seed,tilt_px,sub", [(1, 0.0, 4), (2, 6.0, 3), (3, -9.0, 1), (4, 0.5, 16)])
def test_fast_chunk_matches_reference_implementation(seed, tilt_px, sub):
    from pipeline import spacetime as S
    rec = _random_recording(seed, tilt_px=tilt_px)
    mm = build_mask_model(rec)
    ch = mm.channel
    n, h, w = rec.shape
    r0, r1 = ch.row_range(margin=int(np.ceil(max(mm.sigma_px) * 3)) + 1)
    lw = max(3.0, 0.1 * ch.width_px) / ch.cos_tilt
    weights = [ch.band_weights(r0, r1, f, lw) for f in (0.25, 0.5, 0.75)] + [ch.weights(r0, r1, 0.05, 0.95)]
    chm = ch.weights(r0, r1, 0.0, 1.0) > 0.5
    block = rec.rows(r0, r1, np.arange(n))
    ref, g_ref = _reference_chunk(mm, _reference_plan(mm, r0, r1, weights, chm), block)
    plan = S._Plan(mm, r0, r1, weights, chm)
    inten, det, dark, g = S._process_chunk(plan, block, S._Workspace(r1 - r0, w, *plan.det_rows, frames=sub))
    # the gains are the same numbers (same pixels, same medians)
    np.testing.assert_array_equal(g, g_ref.astype(np.float32))
    for li, (ri, rd, rk) in enumerate(ref):
        # float32 sums in another order: ~1e-7 relative
        np.testing.assert_allclose(inten[li], ri, rtol=2e-6, atol=1e-3)
        np.testing.assert_allclose(det[li], rd, atol=2e-6)
        np.testing.assert_allclose(dark[li], rk, atol=2e-6)
    # the recording really has detached pixels, partial fractions and a ragged/core split
    assert 0.0 < float(det[-1].max()) and np.any((det[-1] > 0.05) & (det[-1] < 0.95))


def test_stream_threads_and_chunking_give_the_same_diagrams():
    rec = _random_recording(7, n=41, tilt_px=3.0)
    mm = build_mask_model(rec)
    t = np.arange(41) * 1e-3
    a = stream_spacetime(rec, mm, t, progress=False, workers=1, chunk_frames=16)
    b = stream_spacetime(rec, mm, t, progress=False, workers=2, chunk_frames=5)
    for la, lb in zip(a.lines + [a.channel], b.lines + [b.channel]):
        for q in ("intensity", "detached", "darkness"):
            np.testing.assert_array_equal(getattr(la, q), getattr(lb, q))
    np.testing.assert_array_equal(a.gain, b.gain)


def test_float16_storage_rounds_once():
    # compared with the float32 pass: the same numbers rounded to float16 (nearest)
    rec = _random_recording(8, n=20, tilt_px=2.0)
    mm = build_mask_model(rec)
    t = np.arange(20) * 1e-3
    a = stream_spacetime(rec, mm, t, progress=False, workers=1)
    b = stream_spacetime(rec, mm, t, progress=False, workers=1, dtype=np.float16)
    for la, lb in zip(a.lines + [a.channel], b.lines + [b.channel]):
        assert lb.darkness.dtype == np.float16 and lb.detached.dtype == np.float16
        assert lb.intensity.dtype == np.float32
        np.testing.assert_array_equal(lb.darkness, la.darkness.astype(np.float16))
        np.testing.assert_array_equal(lb.detached, la.detached.astype(np.float16))
        np.testing.assert_array_equal(lb.intensity, la.intensity)
        assert np.abs(lb.darkness.astype(np.float32) - la.darkness).max() <= 4.9e-4
    with pytest.raises(ValueError, match="dtype"):
        stream_spacetime(rec, mm, t, progress=False, dtype=np.int16)


@pytest.mark.parametrize("sigma", [(2.0, 1.0), (1.0, 1.0), (0.7, 2.5), (3.0, 0.0)])
def test_plan_smoothing_is_gaussian_blur_bit_for_bit(sigma):
    # compared with pipeline.masks.smooth (cv2.GaussianBlur): the pass's separable filter
    # with GaussianBlur's own kernels must give the very same float32 values
    from pipeline import spacetime as S
    from pipeline.masks import smooth

    rng = np.random.default_rng(11)
    img = rng.integers(0, 4096, (37, 83)).astype(np.float32)
    plan = S._Plan.__new__(S._Plan)
    plan._smooth, plan._kx, plan._ky = S._blur_kernels(*sigma)
    out = np.empty_like(img)
    plan.smooth_into(img, out)
    np.testing.assert_array_equal(out, smooth(img, *sigma))


def test_pass_restores_opencv_threads():
    import cv2
    rec = _random_recording(9, n=12)
    mm = build_mask_model(rec)
    n_cv = cv2.getNumThreads()
    stream_spacetime(rec, mm, np.arange(12) * 1e-3, progress=False, workers=2, chunk_frames=4)
    assert cv2.getNumThreads() == n_cv


# --------------------------------------------------------------------------- fast path vs previous
# The pass as of commit c348637 (before the lines went straight into the diagrams), kept
# verbatim: the current pass must give the very same numbers.
def _previous_chunk(plan, block, ws):
    # pipeline.spacetime._process_chunk as of commit c348637, verbatim (numpy product
    # g T, fresh (n_lines, k, w) float32 results)
    from pipeline._stats import median_1d
    from pipeline._stats import median_rows as _row_medians
    mm = plan.mm
    k, nr, w = block.shape
    n_lines = len(plan.lines)
    inten = np.empty((n_lines, k, w), np.float32)
    detf = np.empty((n_lines, k, w), np.float32)
    dark = np.empty((n_lines, k, w), np.float32)
    gains = np.empty(k, np.float64)
    d0, d1 = plan.det_rows
    thr2 = mm.threshold + 0.15
    sb = ws.raw.shape[0]
    for j0 in range(0, k, sb):
        j1 = min(j0 + sb, k)
        m = j1 - j0
        raw, sm, gT, det = ws.raw[:m], ws.sm[:m], ws.gT, ws.det[:m]
        np.copyto(raw, block[j0:j1], casting="unsafe")
        for j in range(m):
            plan.smooth_into(raw[j], sm[j])
        # flicker gain: median ratio to the median frame on contact pixels, then again on
        # the pixels still in contact in this frame (a wide dark zone biases the first)
        smf = np.take(sm.reshape(m, -1), plan.gidx, axis=1)      # (3x faster than fancy indexing)
        ratio = smf / plan.ref
        g = _row_medians(ratio)
        nsel = np.divide(smf, g[:, None])
        nsel -= plan.B_sel
        nsel /= plan.span_sel
        keep = nsel > thr2
        for j in range(m):
            nk = np.count_nonzero(keep[j])
            if 20 <= nk < keep.shape[1]:      # (all kept: the same median)
                g[j] = median_1d(ratio[j][keep[j]])   # (row first: 2-D mixed indexing is ~8x slower)
        g = np.where(np.isfinite(g) & (g > 0), g, np.float32(1.0)).astype(np.float32)
        gains[j0:j1] = g
        for j in range(m):      # frame by frame: the threshold map stays in cache for the compare
            np.multiply(plan.T, g[j], out=gT)
            np.less_equal(sm[j, d0:d1], gT, out=det[j])
        inv_g = (np.float32(1.0) / g)[:, None]
        det8 = det.view(np.uint8)
        for li, ((a, b, Wb, Ws, const), (c0, c1, s, ragged)) in enumerate(zip(plan.lines, plan.cores)):
            if s is not None:
                ti = np.add.reduce(raw[:, c0:c1], axis=1)
                ti *= s
                td = np.add.reduce(det8[:, c0 - d0:c1 - d0], axis=1,
                                   dtype=np.uint16 if c1 - c0 < 65536 else np.uint32).astype(np.float32)
                td *= s
            else:
                ti = np.zeros((m, w), np.float32)
                td = np.zeros((m, w), np.float32)
            for r0_, r1_, Wr in ragged:
                ti += np.einsum("krx,rx->kx", raw[:, r0_:r1_], Wr)
                td += np.einsum("krx,rx->kx", det[:, r0_ - d0:r1_ - d0], Wr)
            inten[li, j0:j1] = ti
            detf[li, j0:j1] = td
            dark[li, j0:j1] = 1.0 - inv_g * np.einsum("krx,rx->kx", sm[:, a:b], Ws) + const
    return inten, detf, dark, gains


@pytest.mark.parametrize("seed,tilt_px,sub,k,dtype", [
    (21, 0.0, 4, 23, np.uint16), (22, 7.0, 3, 10, np.uint16), (23, -4.0, 1, 5, np.uint16),
    (24, 1.5, 16, 23, np.uint16), (25, 3.0, 4, 23, np.float32)])
def test_chunk_is_bit_identical_to_the_previous_pass(seed, tilt_px, sub, k, dtype):
    from pipeline import spacetime as S
    rec = _random_recording(seed, tilt_px=tilt_px)
    mm = build_mask_model(rec)
    ch = mm.channel
    n, h, w = rec.shape
    r0, r1 = ch.row_range(margin=int(np.ceil(max(mm.sigma_px) * 3)) + 1)
    lw = max(3.0, 0.1 * ch.width_px) / ch.cos_tilt
    weights = [ch.band_weights(r0, r1, f, lw) for f in (0.25, 0.5, 0.75)] + [ch.weights(r0, r1, 0.05, 0.95)]
    chm = ch.weights(r0, r1, 0.0, 1.0) > 0.5
    plan = S._Plan(mm, r0, r1, weights, chm)
    block = rec.rows(r0, r1, np.arange(n))[:k].astype(dtype)
    ref = _previous_chunk(plan, block, S._Workspace(r1 - r0, w, *plan.det_rows, frames=4))
    # returned arrays (no out=): the same numbers bit for bit
    got = S._process_chunk(plan, block, S._Workspace(r1 - r0, w, *plan.det_rows, frames=sub))
    for a, b in zip(got, ref):
        np.testing.assert_array_equal(a, b)
    # stored straight into float32 / float16 diagrams at a frame offset: the same numbers
    # rounded once, and nothing written outside frames at:at + k
    at = 3
    for dt in (np.float32, np.float16):
        out = [np.full((len(weights), k + 6, w), -7.0, np.float32), np.full((len(weights), k + 6, w), -7.0, dt),
               np.full((len(weights), k + 6, w), -7.0, dt)]
        views = S._process_chunk(plan, block, S._Workspace(r1 - r0, w, *plan.det_rows, frames=sub),
                                 out=out, at=at)
        np.testing.assert_array_equal(views[3], ref[3])
        for q, v, r in zip(out, views, ref[:3]):
            assert np.shares_memory(q, v)
            np.testing.assert_array_equal(q[:, at:at + k], r.astype(q.dtype))
            assert np.all(q[:, :at] == -7.0) and np.all(q[:, at + k:] == -7.0)
    # the recording really has detached pixels and partial detached fractions
    assert 0.0 < float(ref[1][-1].max()) and np.any((ref[1][-1] > 0.05) & (ref[1][-1] < 0.95))
