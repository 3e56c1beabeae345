"""The two-stage coarse search of :func:`pipeline.slip.measure_slip` against the full search.

Reference: the full-range search of every window (``two_stage=False``, the vote over all
windows' full score curves). Windows are built from a random texture and its copy shifted
by a known integer amount per window: when all windows share the shift, the two-stage
search finds the same integer match in every window; when they do not (a wake, dirt, a
wave seen in part of the view), it falls back to the full search wherever the common shift
is not trustworthy, so every window keeps its full-search match.
"""
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from pipeline.slip.unit_slip import _coarse_search, _prep_batched, _vote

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
        cands.append(dict(xa=xa, xb=xb, ra=ra, rb=rb, s0=s0, s1=s1, a0=a0, a1=a1, r_lo=ra - Y_PAD,
                          r_hi=rb + Y_PAD, ib=before, stack_a=after.astype(np.float32),
                          valid=np.ones(before.shape, bool)))
    _prep_batched(cands, [(i, c["ib"]) for i, c in enumerate(cands)], "pb", with_valid=True)
    return cands


def _picks(cands):
    """Each window's best match within +-2 of the common shift (as measure_slip picks)."""
    k_ref = _vote(cands, SEARCH)
    out = []
    for c in cands:
        sc = c["scores"]
        lo, hi = k_ref - 2 + SEARCH, k_ref + 3 + SEARCH
        loc = sc[max(lo, 0):min(hi, sc.size)]
        out.append(None if not np.isfinite(loc).any() else max(lo, 0) + int(np.nanargmax(loc)) - SEARCH)
    return k_ref, out


def _both(shifts, **kw):
    full, fast = _cands(shifts, **kw), _cands(shifts, **kw)
    _coarse_search(full, SEARCH, Y_PAD, two_stage=False, refine_px=8)
    _coarse_search(fast, SEARCH, Y_PAD, two_stage=True, refine_px=8)
    return full, fast


def test_common_shift_same_matches_as_full_search():
    shifts = [23] * 12
    full, fast = _both(shifts, noise=5.0)
    assert _picks(full) == _picks(fast) == (23, shifts)
    # the shortcut was taken: most windows were searched only near the common shift
    narrow = [c for c in fast if np.isfinite(c["scores"]).sum() <= 2 * 8 + 1]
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
    k_ref = _vote(full, SEARCH)
    for c, s in zip(fast, shifts):
        if abs(s - k_ref) > 8:
            assert np.isfinite(c["scores"]).sum() > 2 * 8 + 1


def test_measure_slip_two_stage_equals_full_search_on_a_rendered_wave(monkeypatch):
    # reference: the whole analysis with the full coarse search in every window
    from functools import partial

    import pipeline.slip as slip
    import pipeline.slip.unit_slip as unit_slip
    from pipeline.measure import ArrayRecording, measure_recording
    from pipeline.synth import SynthConfig, WaveSpec, render

    cfg = SynthConfig(width=512, height=64, n_frames=90, frame_interval_s=2e-4, seed=5,
                      waves=[WaveSpec("+", 0.08, 40e-6, t_start_s=6e-4)])
    frames, truth = render(cfg)
    rec = ArrayRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s)
    calls = []
    orig = unit_slip._coarse_search

    def spy(cands, *a, **k):
        calls.append(len(cands))
        return orig(cands, *a, **k)

    monkeypatch.setattr(unit_slip, "_coarse_search", spy)
    fast = measure_recording(rec, progress=False, workers=1)
    assert calls and max(calls) >= 7           # enough windows for the two-stage search
    monkeypatch.setattr(slip, "measure_slip", partial(slip.measure_slip, two_stage=False))
    full = measure_recording(rec, progress=False, workers=1)
    assert fast.summary["n_waves"] == full.summary["n_waves"] == 1
    for col in ("dx_um", "dx_stderr_um", "n_slip_windows", "dx_tracks_um"):
        np.testing.assert_array_equal(fast.waves[col].to_numpy(float), full.waves[col].to_numpy(float))
    assert abs(fast.waves["dx_um"].iloc[0] - truth["waves"][0]["dx_um"]) < 2.8
