"""Unit slip of a wave (pipeline/slip/unit_slip.py): the coarse search against the full search
and known shifts, and measure_slip against the renderer's truth and its own options.

Two-stage search reference: the full-range search of every window (``two_stage=False``,
the vote over all windows' full score curves). Windows are built from a random texture
and its copy shifted by a known integer amount per window: when all windows share the
shift, the two-stage search finds the same integer match in every window; when they do
not (a wake, dirt, a wave seen in part of the view), it falls back to the full search
wherever the common shift is not trustworthy, so every window keeps its full-search match.
"""
import dataclasses
from functools import partial

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

import pipeline.slip as slip
from pipeline.measure import ArrayRecording
from pipeline.slip import FrameCache, TextureWindow, coarse_search, common_shift, prepare_texture
from slip_wave import rendered_wave

SEARCH, Y_PAD, WIN, H = 60, 2, 48, 30


def _texture(h, w, seed):
    rng = np.random.default_rng(seed)
    return (gaussian_filter(rng.normal(size=(h, w)), 1.5) * 100 + 1000).astype(np.float32)


def _cands(shifts, seed=0, noise=0.0):
    """One window per shift: before-window at columns xa:xa+WIN of a texture, the
    after-strip the same texture moved by ``shift`` px along x (plus noise)."""
    n = len(shifts)
    w = 2 * SEARCH + WIN * (n + 2)
    tex = _texture(H + 8, w + 2 * SEARCH, seed)
    rng = np.random.default_rng(seed + 1)
    cands = []
    for i, s in enumerate(shifts):
        xa = SEARCH + 40 + i * (WIN // 2)
        xb = xa + WIN
        ra, rb = 4, 4 + H - 8
        s0, s1 = xa - SEARCH, xb + SEARCH
        a0, a1 = 0, H
        # after(x) = before(x - s): the texture moved by +s
        after = tex[a0:a1, s0 - s + SEARCH:s1 - s + SEARCH] + rng.normal(0, noise, (a1 - a0, s1 - s0))
        before = tex[ra:rb, xa + SEARCH:xb + SEARCH]
        valid = np.ones(before.shape, bool)
        c = TextureWindow(xa, xb, 0, 0, [0], [1], ra, rb, ra - Y_PAD, rb + Y_PAD, a0, a1, s0, s1, valid,
                          before=before, after=after.astype(np.float32))
        c.before_bp = prepare_texture(before, valid, taper=False)
        cands.append(c)
    return cands


def _picks(cands):
    """Each window's best match within +-2 of the common shift (as measure_slip picks)."""
    k_ref = common_shift(cands, SEARCH)
    out = []
    for c in cands:
        sc = c.scores
        lo, hi = k_ref - 2 + SEARCH, k_ref + 3 + SEARCH
        loc = sc[max(lo, 0):min(hi, sc.size)]
        out.append(None if not np.isfinite(loc).any() else max(lo, 0) + int(np.nanargmax(loc)) - SEARCH)
    return k_ref, out


def _both(shifts, **kw):
    full, fast = _cands(shifts, **kw), _cands(shifts, **kw)
    coarse_search(full, SEARCH, y_pad=Y_PAD, two_stage=False, refine_px=8)
    coarse_search(fast, SEARCH, y_pad=Y_PAD, two_stage=True, refine_px=8)
    return full, fast


def test_common_shift_same_matches_as_full_search():
    shifts = [23] * 12
    full, fast = _both(shifts, noise=5.0)
    assert _picks(full) == _picks(fast) == (23, shifts)
    # the shortcut was taken: most windows were searched only near the common shift
    narrow = [c for c in fast if np.isfinite(c.scores).sum() <= 2 * 8 + 1]
    assert len(narrow) >= 6


@pytest.mark.parametrize("shifts", [
    [23] * 4 + [-31] * 8,                    # the first windows are not the majority
    [23, -31, 23, -31, 23, -31, 23, -31, 23, -31, 23, -31],   # two shifts, interleaved
    [23] * 6 + [45] * 6,                     # the second half moved further (a wake, dirt)
])
def test_disagreeing_windows_fall_back_to_full_search(shifts):
    full, fast = _both(shifts, noise=5.0)
    # the reference: full search; every window whose full-range scores were used must
    # give the same pick, and the vote the same common shift
    assert _picks(fast) == _picks(full)
    # windows away from the common shift were searched over the full range
    k_ref = common_shift(full, SEARCH)
    for c, s in zip(fast, shifts):
        if abs(s - k_ref) > 8:
            assert np.isfinite(c.scores).sum() > 2 * 8 + 1


@pytest.fixture(scope="module")
def wave():
    return rendered_wave()


def test_measure_slip_is_the_rendered_unit_slip(wave):
    # reference: the renderer's unit slip (its own code, not the pipeline's)
    mm, rec = wave["mm"], wave["rec"]
    ra, rb = mm.channel.row_range(margin=0)
    res = slip.measure_slip(rec, mm, wave["g"], wave["times"], wave["covered"],
                            FrameCache(rec, mm, ra, rb, gains=wave["gains"]))
    dx_um = res.dx_px * wave["cfg"].pixel_size_m * 1e6
    # 2.8 um = 1 px: the renderer resamples its texture (its own interpolation, not the
    # pipeline's); the registration is good to a fraction of that
    assert abs(dx_um - wave["truth"]["waves"][0]["dx_um"]) < 2.8
    assert res.n_windows >= 5 and 0 < res.dx_stderr_px < 1.0
    assert res.why["plans"] >= res.why["with_clean_frames"] >= res.n_windows
    # the windows measure one slip: most agree with the median within half a pixel
    assert np.mean([abs(w.s_px - res.dx_px) < 0.5 for w in res.windows]) >= 0.8


def test_slip_of_a_wave_does_not_depend_on_the_cache_and_reads_each_frame_once(wave):
    # caches of 16 frames and of every frame: the same windows, shifts and mean images;
    # with room for all, every frame is read once
    mm, rec = wave["mm"], wave["rec"]
    ra, rb = mm.channel.row_range(margin=0)
    out = {}
    for size in (16, 10_000):
        rec.asked = []
        cache = FrameCache(rec, mm, ra, rb, max_frames=size, gains=wave["gains"])
        out[size] = (slip.measure_slip(rec, mm, wave["g"], wave["times"], wave["covered"], cache), list(rec.asked))
    (small, _), (big, asked) = out[16], out[10_000]
    assert len(big.windows) >= 5
    for key in ("dx_px", "dx_stderr_px", "n_windows"):
        assert getattr(small, key) == getattr(big, key)
    for a, b in zip(small.windows, big.windows):
        for f in dataclasses.fields(a):
            np.testing.assert_array_equal(np.asarray(getattr(a, f.name)), np.asarray(getattr(b, f.name)))
    used = set()
    for wnd in big.windows:
        used |= set(wnd.frames_before) | set(wnd.frames_after)
    assert used <= set(asked) and len(asked) == len(set(asked))


def test_measure_slip_two_stage_equals_full_search_on_a_rendered_wave(monkeypatch, wave):
    # reference: the whole analysis with the full coarse search in every window
    from pipeline.measure import measure_recording

    cfg = wave["cfg"]
    rec = ArrayRecording(wave["frames"], cfg.pixel_size_m, cfg.frame_interval_s)
    fast = measure_recording(rec, progress=False, workers=1)
    assert fast.waves["n_slip_windows"].iloc[0] >= 7     # enough windows for the two-stage search
    monkeypatch.setattr(slip, "measure_slip", partial(slip.measure_slip, two_stage=False))
    full = measure_recording(rec, progress=False, workers=1)
    assert fast.summary["n_waves"] == full.summary["n_waves"] == 1
    for col in ("dx_um", "dx_stderr_um", "n_slip_windows", "dx_tracks_um"):
        np.testing.assert_array_equal(fast.waves[col].to_numpy(float), full.waves[col].to_numpy(float))
    assert abs(fast.waves["dx_um"].iloc[0] - wave["truth"]["waves"][0]["dx_um"]) < 2.8

