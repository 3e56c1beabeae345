"""Texture registration (pipeline/slip/registration.py) against known shifts and independent methods.

Known shifts: a texture moved by a spline shift or a roll. Independent methods: the
per-window functions for their stacked forms, and the registration written out as a
full-spectrum upsampled DFT (explicit sums over every frequency).
"""
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter, shift as nd_shift

from pipeline.slip import (prepare_texture, prepare_texture_stack, shift_scores, shift_scores_stack, texture_shift,
                           texture_shift_stack)


def _texture(h, w, seed, scale=2.0):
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


@pytest.mark.parametrize("shape", [(5, 20, 27), (3, 190, 60), (4, 3, 3), (2, 9, 200), (3, 2, 5), (1, 40, 41)])
def test_prepare_texture_stack_equals_per_slice(shape):
    # reference: prepare_texture called on each slice alone (its own borders, its own robust scale)
    rng = np.random.default_rng(sum(shape))
    stack = (rng.normal(size=shape) * 50 + 2000).astype(np.float32)
    stack[0, 0, 0] = 60000.0            # an outlier: the 4-sigma clip must act per slice
    valid = rng.random(shape[1:]) > 0.1
    for v in (None, valid):
        for taper in (True, False):
            ref = np.stack([prepare_texture(x, v, taper=taper) for x in stack])
            new = prepare_texture_stack(stack, v, taper=taper)
            assert new.dtype == np.float32
            # float32 rounding: relative to the result, and to the input's magnitude (the
            # high-pass subtracts two numbers of the input's size)
            np.testing.assert_allclose(new, ref, rtol=0, atol=1e-5 * np.abs(ref).max() + 1e-8 * np.abs(stack).max())


def test_shift_scores_stack_equals_per_strip():
    # reference: shift_scores on each after-strip alone
    rng = np.random.default_rng(5)
    big = _texture(40, 300, 1)
    afters = np.stack([np.roll(big, int(rng.integers(-30, 30)), axis=1)
                       + rng.normal(0, 0.05, big.shape).astype(np.float32) for _ in range(7)])
    before = prepare_texture(big[4:36, 100:160], taper=False)
    wide = prepare_texture_stack(afters[:, 2:38, 40:280], taper=False)
    sc, dys = shift_scores_stack(before, wide, 60, 2, 80)
    for k in range(len(afters)):
        s1, d1 = shift_scores(before, wide[k], 60, 2, 80)
        np.testing.assert_allclose(sc[k], s1, atol=1e-6)
        assert np.array_equal(np.isnan(sc[k]), np.isnan(s1))
        assert np.array_equal(dys[k], d1)
        assert np.nanargmax(sc[k]) == np.nanargmax(s1)


def _reference_shift(before, after, upsample=20):
    """The straightforward registration: full complex spectrum, the upsampled DFT by
    explicit sums over every frequency (no half-spectrum, no batching)."""
    A = np.fft.fft2(before.astype(np.float64))
    B = np.fft.fft2(after.astype(np.float64))
    X = B * np.conj(A)
    cc = np.fft.ifft2(X).real
    H, W = cc.shape
    iy, ix = np.unravel_index(int(np.argmax(cc)), cc.shape)
    y0 = iy if iy <= H // 2 else iy - H
    x0 = ix if ix <= W // 2 else ix - W
    n = 2 * upsample + 1
    oy = y0 + (np.arange(n) - (n - 1) / 2) / upsample
    ox = x0 + (np.arange(n) - (n - 1) / 2) / upsample
    ky, kx = np.fft.fftfreq(H), np.fft.fftfreq(W)
    C = np.einsum("ah,hw,wb->ab", np.exp(2j * np.pi * oy[:, None] * ky[None]), X,
                  np.exp(2j * np.pi * kx[:, None] * ox[None])).real
    a, b = np.unravel_index(int(np.argmax(C)), C.shape)

    def para(p, q, r):
        d = p - 2 * q + r
        return 0.0 if d >= 0 else 0.5 * (p - r) / d
    fy = para(C[a - 1, b], C[a, b], C[a + 1, b]) if 0 < a < n - 1 else 0.0
    fx = para(C[a, b - 1], C[a, b], C[a, b + 1]) if 0 < b < n - 1 else 0.0
    q = C[a, b] / (np.sqrt(np.sum(before.astype(float) ** 2) * np.sum(after.astype(float) ** 2)) * H * W)
    return oy[a] + fy / upsample, ox[b] + fx / upsample, q


@pytest.mark.parametrize("shape", [(40, 64), (41, 63), (186, 96), (186, 40), (31, 40), (40, 33)])
def test_texture_shift_stack_equals_full_spectrum_reference(shape):
    # even and odd sizes (the Nyquist row and column of the half spectrum)
    H, W = shape
    rng = np.random.default_rng(H * W)
    big = _texture(H, W + 100, H)
    before = prepare_texture(big[:, 50:50 + W])
    afters = np.stack([prepare_texture(nd_shift(big, (rng.uniform(-2, 2), rng.uniform(-3, 3)), order=3,
                                                mode="nearest")[:, 50:50 + W]
                                       + rng.normal(0, 0.3, (H, W)).astype(np.float32)) for _ in range(5)])
    res = texture_shift_stack(before, afters)
    for k in range(len(afters)):
        ref = _reference_shift(before, afters[k])
        np.testing.assert_allclose(res[k], ref, atol=1e-9)
        np.testing.assert_allclose(texture_shift(before, afters[k]), ref, atol=1e-9)


def test_texture_shift_finds_known_subpixel_shift():
    # compared with the imposed shift (independent of any implementation detail)
    big = _texture(48, 200, 9)
    for d in (-0.7, 0.25, 0.9):
        moved = nd_shift(big, (0.3, d), order=3, mode="nearest")
        dy, dx, q = texture_shift(prepare_texture(big[:, 60:124]), prepare_texture(moved[:, 60:124]))
        assert abs(dx - d) < 0.06 and abs(dy - 0.3) < 0.06 and q > 0.8
