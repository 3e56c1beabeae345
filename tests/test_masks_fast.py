"""Fast paths of pipeline.masks against the straightforward implementations they replaced.

The reference for the mask model is the numpy implementation of commit 94af27b, kept
here verbatim (``_reference_mask_model``: per-pixel ``np.median`` over the stacked
sample frames, full polynomial basis, per-column run loops); the fast one must give
the same illumination surfaces, threshold and channel.
"""
import numpy as np
import pytest

from pipeline.errors import AnalysisError
from pipeline.masks import (Channel, MaskModel, _crossing, _eval_surface, _longest_run, _longest_runs,
                            _poly_basis, build_mask_model, otsu_threshold, sample_indices, smooth)
from pipeline._stats import robust_line as _robust_line
from pipeline.measure import ArrayRecording

import cv2


def _np_median0(a, block=64):
    out = np.empty(a.shape[1:], np.result_type(a.dtype, np.float64) if a.dtype.kind in "iub" else a.dtype)
    for r in range(0, a.shape[1], block):
        out[r:r + block] = np.median(a[:, r:r + block], axis=0)
    return out


def _np_fit_surface(img, select, deg_x=4, deg_y=2, max_points=12000):
    """The old surface fit: evaluated with the full polynomial basis."""
    h, w = img.shape
    ys, xs = np.nonzero(select)
    if ys.size < 50:
        return None
    if ys.size > max_points:
        keep = np.random.default_rng(0).choice(ys.size, max_points, replace=False)
        ys, xs = ys[keep], xs[keep]
    xn = 2.0 * xs / max(w - 1, 1) - 1.0
    yn = 2.0 * ys / max(h - 1, 1) - 1.0
    A = _poly_basis(xn, yn, deg_x, deg_y)
    z = img[ys, xs].astype(np.float64)
    ok = np.ones(z.size, bool)
    coef = None
    for _ in range(3):
        Ak = A[ok]
        ata = np.einsum("ni,nj->ij", Ak, Ak) + 1e-9 * np.eye(A.shape[1])
        coef = np.linalg.solve(ata, np.einsum("ni,n->i", Ak, z[ok]))
        r = z - A @ coef
        mad = 1.4826 * np.median(np.abs(r[ok] - np.median(r[ok]))) + 1e-3 * abs(float(np.median(z))) + 1e-9
        ok = np.abs(r) < 3 * mad
        if ok.sum() < A.shape[1] * 3:
            break
    xg = 2.0 * np.arange(w) / max(w - 1, 1) - 1.0
    yg = 2.0 * np.arange(h) / max(h - 1, 1) - 1.0
    X, Y = np.meshgrid(xg, yg)
    out = np.empty((h, w), np.float32)
    for r in range(0, h, 64):
        out[r:r + 64] = _poly_basis(X[r:r + 64], Y[r:r + 64], deg_x, deg_y) @ coef
    return out


def _read_frame(rec, i):
    return np.asarray(rec[int(i)], dtype=np.float32)


def _reference_mask_model(rec, n_samples=40, sigma_px=(2.0, 1.0), where=None):
    where = where or str(getattr(rec, "path", None) or "recording")
    n_frames, h, w = (int(s) for s in rec.shape)
    valid = np.asarray(getattr(rec, "valid_mask", None) if getattr(rec, "valid_mask", None) is not None
                       else np.ones((h, w), bool), bool)
    idx = sample_indices(n_frames, n_samples)
    frames = np.empty((len(idx), h, w), np.float32)                  # (k, h, w), filled in place
    for j, i in enumerate(idx):
        frames[j] = _read_frame(rec, i)
    # invalid pixels (PCO timestamp) -> neighbour column median of the frame, so they
    # neither look like contact nor like background
    if not valid.all():
        fill = np.array([np.median(f[valid]) for f in frames])   # per frame: no (k, n) copy
        frames[:, ~valid] = fill[:, None]
    ref = _np_median0(frames).astype(np.float32)
    ref_s = smooth(ref, 3.0, 3.0)

    # ---- pass 1: per-column normalisation (handles vignetting along x) -> rough classes
    lo = np.percentile(ref_s, 5, axis=0)
    hi = np.percentile(ref_s, 95, axis=0)
    k = max(3, (w // 8) | 1)
    lo = cv2.blur(lo.astype(np.float32)[None, :], (k, 1), borderType=cv2.BORDER_REFLECT).ravel()
    hi = cv2.blur(hi.astype(np.float32)[None, :], (k, 1), borderType=cv2.BORDER_REFLECT).ravel()
    span = hi - lo
    noise = float(1.4826 * np.median(np.abs(np.diff(frames[len(frames) // 2], axis=1)))) / np.sqrt(2)
    min_span = max(3.0 * noise / np.sqrt(50), 1e-3)
    if not np.isfinite(span).all() or np.median(span) < min_span or np.median(span) <= 0:
        # no contrast down the columns: is there a light band across them (a strip along y)?
        row_span = np.percentile(ref_s, 95, axis=1) - np.percentile(ref_s, 5, axis=1)
        if np.isfinite(row_span).all() and np.median(row_span) >= max(min_span, 5.0 * noise):
            raise AnalysisError(where, "contact strip is not along x: the light band runs along the "
                                       "image columns (y); rotate the recording so the strip runs along x.")
        raise AnalysisError(where, "no contact strip found: looked for a light band along x "
                                   "brighter than the dark background, but the image has no contrast "
                                   "(too dark or uniform).")
    n1 = (ref_s - lo[None, :]) / np.maximum(span[None, :], 1e-6)
    t1 = otsu_threshold(n1[valid])
    cls1 = (n1 > t1) & valid
    # drop the soft strip edges (and the smoothing's leakage) before fitting levels
    ker = np.ones((7, 7), np.uint8)
    contact_core = cv2.erode(cls1.astype(np.uint8), ker).astype(bool)
    if contact_core.sum() < 50:
        contact_core = cv2.erode(cls1.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    back_core = cv2.erode((~cls1 & valid).astype(np.uint8), np.ones((11, 11), np.uint8)).astype(bool)
    if back_core.sum() < 50:
        back_core = cv2.erode((~cls1 & valid).astype(np.uint8), ker).astype(bool)

    # ---- pass 2: smooth surfaces C (contact level) and B (background level), fitted to the
    # (lightly smoothed) median frame; the contact band is narrow in y: low y-degree there
    ref_fit = smooth(ref, 1.0, 1.0)
    band_rows = float(np.median(cls1.sum(axis=0)))
    C = _np_fit_surface(ref_fit, contact_core, deg_x=4, deg_y=2 if band_rows > 0.4 * h else 1)
    B = _np_fit_surface(ref_fit, back_core, deg_x=4, deg_y=2)
    if C is None:
        raise AnalysisError(where, "no contact strip found: looked for a light band along x "
                                   "and found almost no light pixels.")
    if B is None:  # no background visible: assume a dark level from the low tail
        B = np.full((h, w), float(np.percentile(ref_s[valid], 1)), np.float32)
    C = np.maximum(C, B + 0.05 * max(float(np.median(span)), 1e-3)).astype(np.float32)
    contrast = float(np.median((C - B)[contact_core])) if contact_core.any() else float("nan")

    # ---- threshold: Otsu on normalised, smoothed, flicker-corrected sample frames
    sel = contact_core.copy()
    idx = np.flatnonzero(sel)
    if idx.size > 4000:
        sel[:] = False
        sel.ravel()[idx[:: idx.size // 4000]] = True
    norm = None
    for j, f in enumerate(frames):
        fs = smooth(f, *sigma_px)
        g = float(np.median(fs[sel] / np.maximum(ref[sel], 1e-6))) if sel.any() else 1.0
        nj = (fs / g - B) / (C - B)
        if norm is None:     # filled in place: no list of frames plus its stacked copy
            norm = np.empty((len(frames),) + nj.shape, nj.dtype)
        norm[j] = nj
    del frames, f, nj, fs    # the raw sample frames are not needed any more (memory)
    # every third valid pixel of each frame (as norm[:, valid][:, ::3], without the copy
    # of all valid pixels first)
    thr = otsu_threshold(norm.reshape(norm.shape[0], -1)[:, np.flatnonzero(valid)[::3]])
    if not np.isfinite(thr) or not 0.25 <= thr <= 0.75:
        thr = 0.5

    # ---- channel: per column the rows in contact in most sampled frames
    pc = ((norm > thr) & valid[None]).mean(axis=0) >= 0.5
    pc = cv2.morphologyEx(pc.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)
    n_ref = _np_median0(norm)
    tops = np.full(w, np.nan)
    bots = np.full(w, np.nan)
    run_len = np.zeros(w)
    for x in range(w):
        s, e = _longest_run(pc[:, x])
        run_len[x] = e - s
        if e - s >= 3:
            tops[x] = _crossing(n_ref[:, x], s, -1, thr) if s > 0 else np.nan
            bots[x] = _crossing(n_ref[:, x], e - 1, +1, thr) if e < h else np.nan
    good = run_len >= 3
    # is it a band along y instead (light columns spanning the whole height)?
    row_runs = np.array([_longest_run(pc[r, :])[1] - _longest_run(pc[r, :])[0] for r in range(h)])
    full_cols = (run_len >= 0.95 * h).mean()
    if good.mean() < 0.5 or full_cols > 0.3:
        if (row_runs >= 3).mean() > 0.5 and good.mean() < 0.9:
            raise AnalysisError(where, "contact strip is not along x: the light band runs along the "
                                       "image rows (y); rotate the recording so the strip runs along x.")
        raise AnalysisError(where, "no contact strip found: looked for a light band along x "
                                   "(rows in contact in most sampled frames, in most columns) "
                                   f"and found one in only {100 * good.mean():.0f}% of the columns.")
    xs = np.arange(w, dtype=float)
    if np.isfinite(tops).sum() < 0.3 * w or np.isfinite(bots).sum() < 0.3 * w:
        raise AnalysisError(where, "no contact strip found: looked for a light band along x with a "
                                   "dark background above and below it, but the band fills the "
                                   "image height (no edges).")
    ta, tb, trms = _robust_line(xs, tops)
    ba, bb, brms = _robust_line(xs, bots)
    slope = 0.5 * (tb + bb)
    if abs(np.degrees(np.arctan(slope))) > 15:
        raise AnalysisError(where, f"contact strip is not along x: its edges are tilted by "
                                   f"{np.degrees(np.arctan(slope)):.0f} degrees (at most 15 supported).")
    ch = Channel(ta, tb, ba, bb, width=w, height=h, edge_rms_px=float(np.nanmean([trms, brms])))
    if ch.width_px < 4:
        raise AnalysisError(where, "no contact strip found: the light band along x is narrower "
                                   "than 4 pixels.")
    return MaskModel(contact_level=C, background_level=B.astype(np.float32), reference=ref,
                     threshold=float(thr), channel=ch, valid_mask=valid, sigma_px=tuple(sigma_px),
                     contrast=contrast, noise=noise)


# --------------------------------------------------------------------------- recordings
def _random_strip(seed, n=30, h=80, w=160, tilt_px=0.0, timestamp=False, dtype=np.uint16):
    """A light strip with random edges, tilt, vignetting, flicker, noise and dark zones."""
    rng = np.random.default_rng(seed)
    y = np.arange(h)[:, None]
    x = np.arange(w)[None, :]
    top = 22 + rng.uniform(0, 5) + tilt_px * x / w
    bot = 54 + rng.uniform(0, 5) + tilt_px * x / w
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
    return rec


# --------------------------------------------------------------------------- mask model
@pytest.mark.parametrize("seed,tilt_px,n,timestamp,dtype", [
    (1, 0.0, 30, False, np.uint16), (2, 7.0, 40, False, np.uint16), (3, -5.0, 17, True, np.uint16),
    (4, 2.0, 45, False, np.float32), (5, 0.0, 3, False, np.uint16)])
def test_mask_model_matches_reference_implementation(seed, tilt_px, n, timestamp, dtype):
    rec = _random_strip(seed, n=n, tilt_px=tilt_px, timestamp=timestamp, dtype=dtype)
    a = build_mask_model(rec)
    b = _reference_mask_model(rec)
    # the median frame and the surfaces are the same numbers (same medians, same fits;
    # the surface evaluation sums the terms in another order: ~1e-7 relative)
    np.testing.assert_array_equal(a.reference, b.reference)
    np.testing.assert_allclose(a.contact_level, b.contact_level, rtol=1e-6)
    np.testing.assert_allclose(a.background_level, b.background_level, rtol=1e-6)
    # small frames: the same Otsu sample, hence the same threshold and channel
    assert a.threshold == pytest.approx(b.threshold, abs=1e-6)
    for k in ("top_a", "top_b", "bottom_a", "bottom_b", "edge_rms_px"):
        assert getattr(a.channel, k) == pytest.approx(getattr(b.channel, k), abs=1e-5), k
    assert a.noise == pytest.approx(b.noise) and a.contrast == pytest.approx(b.contrast, rel=1e-6)


def test_mask_model_refusals_match_reference():
    rng = np.random.default_rng(0)
    flat = ArrayRecording((1000 + rng.normal(0, 5, (6, 40, 64))).astype(np.uint16), 2.8e-6, 1e-3)
    along_y = np.full((6, 64, 40), 200.0)
    along_y[:, :, 12:28] = 2000
    along_y = ArrayRecording((along_y + rng.normal(0, 30, along_y.shape)).astype(np.uint16), 2.8e-6, 1e-3)
    for rec in (flat, along_y):
        with pytest.raises(AnalysisError) as e1:
            build_mask_model(rec)
        with pytest.raises(AnalysisError) as e2:
            _reference_mask_model(rec)
        assert str(e1.value) == str(e2.value)


# --------------------------------------------------------------------------- pieces
def test_longest_runs_equal_the_loop():
    rng = np.random.default_rng(2)
    for _ in range(200):
        m = rng.random((rng.integers(1, 12), rng.integers(1, 40))) < rng.random()
        s, e = _longest_runs(m)
        assert [(int(a), int(b)) for a, b in zip(s, e)] == [_longest_run(r) for r in m]


def test_surface_evaluation_equals_full_basis():
    rng = np.random.default_rng(3)
    for dx, dy in ((4, 2), (4, 1), (0, 0), (3, 3)):
        coef = rng.normal(size=(dx + 1) * (dy + 1))
        h, w = 37, 53
        X, Y = np.meshgrid(2.0 * np.arange(w) / (w - 1) - 1, 2.0 * np.arange(h) / (h - 1) - 1)
        want = (_poly_basis(X, Y, dx, dy) @ coef).astype(np.float32)
        np.testing.assert_allclose(_eval_surface(coef, h, w, dx, dy), want, rtol=1e-6, atol=1e-6)


def test_gain_equals_direct_computation():
    # MaskModel.gain (cached pixel indices) against the formula applied with boolean masks
    rec = _random_strip(4, n=12)
    mm = build_mask_model(rec)
    r0, r1 = mm.channel.row_range(margin=0)
    for i in range(12):
        f = smooth(np.asarray(rec[i], np.float32)[r0:r1], *mm.sigma_px)
        sel = mm._gain_sel[r0:r1]
        ratio = f[sel] / np.maximum(mm.reference[r0:r1][sel], 1e-6)
        g = float(np.median(ratio))
        nn = (f[sel] / g - mm.background_level[r0:r1][sel]) / mm._span(r0, r1)[sel]
        keep = nn > mm.threshold + 0.15
        if keep.sum() >= 20:
            g = float(np.median(ratio[keep]))
        assert mm.gain(f, r0, presmoothed=True) == g
        # whole frames too (another band of rows: its own cached indices)
        full = np.asarray(rec[i], np.float32)
        assert mm.gain(full) == pytest.approx(mm.gain(smooth(full, *mm.sigma_px), presmoothed=True))


def test_mask_model_threads_give_the_same_model():
    rec = _random_strip(6, n=25, tilt_px=3.0, timestamp=True)
    a = build_mask_model(rec)
    b = build_mask_model(rec, workers=2)
    for k in ("reference", "contact_level", "background_level"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert a.threshold == b.threshold and a.channel == b.channel


def test_column_crossings_equal_the_scalar_walk():
    # masks._crossings walks all columns at once; compared with the scalar _crossing per
    # column (the loop it replaced) on lazily computed medians: the very same floats,
    # with walks that reach either border, plateaus (a == b), values equal to the level
    from pipeline.masks import _Columns, _crossings, _LazyMedian
    rng = np.random.default_rng(9)
    for trial in range(30):
        k, h, w = int(rng.integers(1, 8)), int(rng.integers(3, 40)), int(rng.integers(1, 50))
        frames = [(rng.random((h, w)) * 8).round() / 8 for _ in range(k)]    # quantised: ties
        frames = [f.astype(np.float32) for f in frames]
        level = float(rng.choice([0.5, 0.375, float(rng.random())]))
        for step in (-1, +1):
            cols = np.flatnonzero(rng.random(w) < 0.7)
            if not cols.size:
                continue
            starts = rng.integers(0, h, cols.size)
            got = _crossings(_Columns(_LazyMedian(frames, block=int(rng.integers(1, 9))), cols),
                             starts, step, level)
            med = _LazyMedian(frames)
            want = [_crossing(med.column(int(x)), int(s), step, level) for x, s in zip(cols, starts)]
            assert got.tolist() == want
