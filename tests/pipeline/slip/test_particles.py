"""Texture registration, particle steps and frequency, against known shifts."""
import numpy as np
import pandas as pd
from scipy.ndimage import shift as nd_shift

from pipeline.slip import prepare_texture, shift_scores, texture_shift


def _texture(h, w, seed, scale=2.0):
    from scipy.ndimage import gaussian_filter
    rng = np.random.default_rng(seed)
    return gaussian_filter(rng.normal(size=(h, w)), scale).astype(np.float32)


def test_texture_shift_subpixel_against_known_shift():
    # compared with the imposed shift (spline interpolation), with noise
    rng = np.random.default_rng(0)
    errs = []
    for k in range(12):
        big = _texture(40, 200, k)
        d = rng.uniform(-1, 1)  # the refinement step: the coarse step removes the integer part
        moved = nd_shift(big, (0, d), order=3, mode="nearest")
        a = big[:, 60:124] + rng.normal(0, 0.02, (40, 64))
        b = moved[:, 60:124] + rng.normal(0, 0.02, (40, 64))
        dy, dx, q = texture_shift(prepare_texture(a), prepare_texture(b))
        errs.append(dx - d)
        assert q > 0.5
    assert np.max(np.abs(errs)) < 0.08 and np.median(np.abs(errs)) < 0.03


def test_coarse_shift_finds_large_displacement():
    big = _texture(30, 300, 7)
    moved = np.roll(big, 57, axis=1)
    before = prepare_texture(big[:, 100:160], taper=False)
    after_wide = prepare_texture(moved[:, 40:280], taper=False)
    scores, dys = shift_scores(before, after_wide, x_off=60, y_off=0, search=80)
    k = int(np.nanargmax(scores)) - 80
    assert k == 57 and dys[k + 80] == 0
    # shifts whose window would leave the strip are not scored
    assert np.isnan(scores[0]) and np.isfinite(scores[80])


def test_particle_step_from_blobs():
    from pipeline.tracks import particle_step
    from pipeline.masks import Channel, MaskModel
    h, w = 40, 120
    ch = Channel(5.0, 0.0, 35.0, 0.0, width=w, height=h)
    C = np.full((h, w), 1000.0, np.float32)
    B = np.full((h, w), 100.0, np.float32)
    mm = MaskModel(C, B, C.copy(), 0.5, ch, np.ones((h, w), bool))
    yy, xx = np.mgrid[0:h, 0:w]

    def img(offset):
        out = np.full((h, w), 1000.0, np.float32)
        for (x0, y0) in ((20, 12), (50, 25), (80, 18)):
            out[(xx - x0 - offset) ** 2 + (yy - y0) ** 2 <= 9] = 150.0
        return out

    win = {"xa": 0, "rows": (0, h), "before": img(0.0), "after": img(7.0),
           "frames_before": [1], "frames_after": [9]}
    step, se, tracks = particle_step([win], mm, max_slip_px=30, slope=0.0)
    assert abs(step - 7.0) < 0.1
    assert set(tracks.columns) >= {"track_id", "frame", "x_px", "y_px"}
    assert tracks["track_id"].nunique() == 3
