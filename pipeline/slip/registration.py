"""Sub-pixel registration of texture windows: band-pass, coarse template matching, upsampled DFT.

:func:`prepare_texture` band-passes a window (hot pixels, illumination and pixel
noise removed, outliers clipped, Hann taper); :func:`shift_scores` finds the
integer shift of a before-window inside a wider after-strip by normalised
template matching; :func:`texture_shift` refines it to sub-pixel by an upsampled
DFT of the cross-power spectrum (Guizar-Sicairos et al. 2008, as in
``skimage.registration``). The ``*_stack`` forms do the same on stacks of
equal-shaped windows in a few OpenCV/FFT calls, with the same results as window
by window (hand-written for speed: thousands of small windows per recording).

The upsampled DFT is a few small matrix products per stack: run them with
OpenBLAS on one thread (:func:`pipeline.parallel.single_threaded`, as
:func:`pipeline.measure.measure_recording` does), multi-threaded OpenBLAS is
slower on such small products on a busy machine.
"""
from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np
from scipy import fft as sfft

from .._stats import MAD_TO_SIGMA, mad, median_1d, median_rows
from ..masks import smooth

__all__ = ["prepare_texture", "prepare_texture_stack", "hann_taper", "shift_scores", "shift_scores_stack", "robust_z",
           "texture_shift", "texture_shift_stack"]


def prepare_texture(img: np.ndarray, valid: np.ndarray | None = None, *, taper: bool = True) -> np.ndarray:
    """Band-pass a texture window for registration.

    A 3 x 3 median removes isolated hot pixels (static: they would pin the
    registration to zero shift); the smooth illumination is subtracted, pixel
    noise damped, outliers clipped at 4 robust sigmas, and the window tapered.

    Parameters
    ----------
    img : ndarray (h, w)
        The window (flicker-corrected intensity).
    valid : ndarray (h, w) bool, optional
        Pixels to use (the others are set to 0 after the filters).
    taper : bool
        Apply the Hann taper (:func:`hann_taper`).

    Returns
    -------
    ndarray (h, w) float32

    Examples
    --------
    >>> import numpy as np
    >>> img = 1000 + np.arange(40.0)[None, :] * np.ones((20, 1))      # a smooth ramp ...
    >>> img[10, 20] = 5000.0                                          # ... and a hot pixel
    >>> bp = prepare_texture(img)
    >>> bp.dtype, bool(np.abs(bp).max() < 1.0)                         # both removed
    (dtype('float32'), True)
    """
    img = np.asarray(img, np.float32)
    if min(img.shape) >= 3:
        img = cv2.medianBlur(np.ascontiguousarray(img), 3)
    hp = img - smooth(img, 6.0, 6.0)
    bp = smooth(hp, 0.8, 0.8)
    if valid is not None:
        bp = np.where(valid, bp, 0.0)
    flat = bp.ravel()
    s = MAD_TO_SIGMA * float(median_rows(np.abs(flat - median_rows(flat)))) + 1e-12
    bp = np.clip(bp, -4 * s, 4 * s).astype(np.float32)
    return hann_taper(bp) if taper else bp


def hann_taper(bp: np.ndarray) -> np.ndarray:
    """The Hann taper of :func:`prepare_texture` applied to an untapered result.

    Examples
    --------
    >>> import numpy as np
    >>> a = np.random.default_rng(0).normal(size=(12, 20)).astype(np.float32)
    >>> bool(np.array_equal(hann_taper(prepare_texture(a, taper=False)), prepare_texture(a)))
    True
    """
    wy = np.hanning(bp.shape[0] + 2)[1:-1]
    wx = np.hanning(bp.shape[1] + 2)[1:-1]
    return (bp * wy[:, None] * wx[None, :]).astype(np.float32)


def _ksize(sigma: float) -> int:
    # the kernel size of masks.smooth
    return 2 * int(np.ceil(3 * max(sigma, 0.3))) + 1


def _tiled(stack: np.ndarray, pad: int, mode: str) -> np.ndarray:
    """Slices of ``stack`` (n, h, w) one above the other, each padded by ``pad`` rows
    (numpy ``mode``): a 2-D filter of this image equals, on the unpadded rows, the
    filter of every slice alone (the pad plays the border)."""
    n, h, w = stack.shape
    if pad > h:
        return np.pad(stack, ((0, 0), (pad, pad), (0, 0)), mode=mode).reshape(n * (h + 2 * pad), w)
    out = np.empty((n, h + 2 * pad, w), stack.dtype)
    out[:, pad:pad + h] = stack
    if pad:
        if mode == "edge":
            out[:, :pad] = stack[:, :1]
            out[:, pad + h:] = stack[:, -1:]
        else:                        # "symmetric": the edge row repeated, then inwards
            out[:, :pad] = stack[:, pad - 1::-1] if pad < h else stack[:, ::-1]
            out[:, pad + h:] = stack[:, :h - pad - 1:-1] if pad < h else stack[:, ::-1]
    return out.reshape(n * (h + 2 * pad), w)


def _untiled(img: np.ndarray, n: int, h: int, pad: int) -> np.ndarray:
    return img.reshape(n, h + 2 * pad, -1)[:, pad:pad + h]


@lru_cache(maxsize=64)
def _gauss_matrix(length: int, sigma: float) -> np.ndarray:
    """(length, length) float32 matrix of OpenCV's Gaussian filter along one axis with its
    BORDER_REFLECT border folded in: ``M @ v`` is ``masks.smooth`` of the vector ``v``."""
    k = _ksize(sigma)
    r = k // 2
    kern = cv2.getGaussianKernel(k, max(sigma, 1e-3), cv2.CV_32F).ravel().astype(np.float64)
    M = np.zeros((length, length))
    for i in range(length):
        for t in range(-r, r + 1):
            j = i + t
            while not 0 <= j < length:        # OpenCV's borderInterpolate for BORDER_REFLECT
                j = -j - 1 if j < 0 else 2 * length - 1 - j
            M[i, j] += kern[t + r]
    return M.astype(np.float32)


def _smooth_stack_dense(stack: np.ndarray, sigma: float) -> np.ndarray:
    """:func:`_smooth_stack` for small slices: both passes as one matrix product each
    (fewer operations than the padded tiles when the slices are smaller than the kernel)."""
    n, h, w = stack.shape
    c = stack.reshape(n, -1).mean(axis=1, dtype=np.float64).astype(np.float32)[:, None, None]
    x = stack - c                     # the filter keeps constants: smaller numbers, less rounding
    gy, gx = _gauss_matrix(h, float(sigma)), _gauss_matrix(w, float(sigma))
    x = (x.reshape(n * h, w) @ gx.T).reshape(n, h, w)
    x = (gy @ x.transpose(1, 0, 2).reshape(h, n * w)).reshape(h, n, w).transpose(1, 0, 2)
    return x + c


def _smooth_stack(stack: np.ndarray, sigma: float) -> np.ndarray:
    """``masks.smooth(s, sigma, sigma)`` of every slice, in one OpenCV call."""
    n, h, w = stack.shape
    k = _ksize(sigma)
    r = k // 2
    if h <= 48 and w <= 48 and k > h:
        return _smooth_stack_dense(stack, sigma)
    # numpy 'symmetric' is OpenCV's BORDER_REFLECT (also when the pad exceeds the slice)
    img = cv2.GaussianBlur(_tiled(stack, r, "symmetric"), (k, k), sigmaX=max(sigma, 1e-3),
                           sigmaY=max(sigma, 1e-3), borderType=cv2.BORDER_REFLECT)
    return _untiled(img, n, h, r)


def prepare_texture_stack(stack: np.ndarray, valid: np.ndarray | None = None, *,
                          taper: bool = True) -> np.ndarray:
    """:func:`prepare_texture` of every slice of a (n, h, w) stack (same result, a few
    OpenCV calls instead of a few per slice: the slices are filtered as one tiled image
    and the robust scale is one median over the stacked axis).

    Examples
    --------
    >>> import numpy as np
    >>> s = np.random.default_rng(0).normal(size=(3, 20, 30)).astype(np.float32)
    >>> ref = np.stack([prepare_texture(x) for x in s])
    >>> bool(np.allclose(prepare_texture_stack(s), ref, atol=1e-5))
    True
    """
    stack = np.asarray(stack, np.float32)
    n, h, w = stack.shape
    if n == 0:
        return stack.copy()
    if min(h, w) >= 3:
        # OpenCV's 3x3 median replicates the border: a replicated pad row per slice
        stack = _untiled(cv2.medianBlur(np.ascontiguousarray(_tiled(stack, 1, "edge")), 3), n, h, 1)
    hp = stack - _smooth_stack(stack, 6.0)
    bp = _smooth_stack(hp, 0.8)
    if valid is not None:
        # one mask for every slice (h, w), or one per slice (n, h, w)
        bp = np.where(valid if valid.ndim == 3 else valid[None], bp, np.float32(0.0))
    flat = bp.reshape(n, -1)
    med = median_rows(flat)
    s = MAD_TO_SIGMA * median_rows(np.abs(flat - med[:, None])).astype(np.float64) + 1e-12
    lim = (4 * s).astype(np.float32)[:, None, None]
    bp = np.clip(bp, -lim, lim)
    if not taper:
        return bp.astype(np.float32)
    wy = np.hanning(h + 2)[1:-1]
    wx = np.hanning(w + 2)[1:-1]
    return (bp * (wy[:, None] * wx[None, :])[None]).astype(np.float32)


def shift_scores(before: np.ndarray, after_wide: np.ndarray, x_off: int, y_off: int, search: int, *,
                 y_trim: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Normalised correlation of a before-window with an after-strip for every integer x-shift.

    The before-window, less ``y_trim`` rows at top and bottom, is matched
    (OpenCV's normalised cross-correlation) at every placement inside the
    after-strip; per x-shift, the best row shift of up to ``y_trim`` is kept.

    Parameters
    ----------
    before : ndarray (h, w)
        The band-passed before-window (untapered).
    after_wide : ndarray (H, W)
        The band-passed after-strip, wider than the window by the shifts searched.
    x_off, y_off : int
        Column and row of the window's origin inside ``after_wide`` (zero shift).
    search : int
        Largest x-shift (px).
    y_trim : int
        Largest row shift (px).

    Returns
    -------
    scores : ndarray (2 search + 1,)
        Correlation per x-shift ``-search..search``; NaN where the shifted window
        leaves the strip.
    dys : ndarray (2 search + 1,) int
        The row shift of the best match per x-shift.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.ndimage import gaussian_filter
    >>> tex = gaussian_filter(np.random.default_rng(7).normal(size=(30, 300)), 2.0)
    >>> moved = np.roll(tex, 57, axis=1)                       # the texture moved by +57 px
    >>> sc, dys = shift_scores(prepare_texture(tex[:, 100:160], taper=False),
    ...                        prepare_texture(moved[:, 40:280], taper=False), 60, 0, 80)
    >>> int(np.nanargmax(sc)) - 80, int(dys[57 + 80])
    (57, 0)
    """
    y_pad = y_trim
    tpl = np.ascontiguousarray(before[y_trim:before.shape[0] - y_trim], np.float32)
    img = np.ascontiguousarray(after_wide, np.float32)
    scores = np.full(2 * search + 1, np.nan)
    dys = np.zeros(2 * search + 1, int)
    if tpl.shape[0] < 3 or img.shape[1] < tpl.shape[1] or img.shape[0] < tpl.shape[0]:
        return scores, dys
    res = cv2.matchTemplate(img, tpl, cv2.TM_CCORR_NORMED)     # (ny, nx)
    kx = np.arange(res.shape[1]) - x_off
    ok = np.abs(kx) <= search
    scores[kx[ok] + search] = res.max(axis=0)[ok]
    # template row 0 is window row y_trim, i.e. strip row y_off + y_trim at zero shift
    dys[kx[ok] + search] = res.argmax(axis=0)[ok] - (y_off + y_pad)
    return scores, dys


def shift_scores_stack(before: np.ndarray, after_stack: np.ndarray, x_off: int, y_off: int, search: int, *,
                       y_trim: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """:func:`shift_scores` of one before-window against every strip of a (n, H, W) stack.

    One template matching over the strips stacked one above the other (only
    placements inside one strip are kept): the same scores as strip by strip.

    Returns
    -------
    scores, dys : ndarray (n, 2 search + 1)
        Per strip, as :func:`shift_scores`.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.ndimage import gaussian_filter
    >>> tex = gaussian_filter(np.random.default_rng(7).normal(size=(30, 300)), 2.0)
    >>> strips = prepare_texture_stack(np.stack([np.roll(tex, k, axis=1)[:, 40:280] for k in (-20, 33)]),
    ...                                taper=False)
    >>> sc, _ = shift_scores_stack(prepare_texture(tex[:, 100:160], taper=False), strips, 60, 0, 80)
    >>> (np.nanargmax(sc, axis=1) - 80).tolist()
    [-20, 33]
    """
    after_stack = np.asarray(after_stack, np.float32)
    n, H, W = after_stack.shape
    tpl = np.ascontiguousarray(before[y_trim:before.shape[0] - y_trim], np.float32)
    scores = np.full((n, 2 * search + 1), np.nan)
    dys = np.zeros((n, 2 * search + 1), int)
    th = tpl.shape[0]
    if n == 0 or th < 3 or W < tpl.shape[1] or H < th:
        return scores, dys
    res = cv2.matchTemplate(np.ascontiguousarray(after_stack.reshape(n * H, W)), tpl, cv2.TM_CCORR_NORMED)
    ny = H - th + 1
    rows = (np.arange(n)[:, None] * H + np.arange(ny)[None, :]).ravel()
    res = res[rows].reshape(n, ny, -1)                                   # (n, ny, nx)
    kx = np.arange(res.shape[2]) - x_off
    ok = np.abs(kx) <= search
    scores[:, kx[ok] + search] = res.max(axis=1)[:, ok]
    dys[:, kx[ok] + search] = res.argmax(axis=1)[:, ok] - (y_off + y_trim)
    return scores, dys


def robust_z(scores: np.ndarray) -> np.ndarray | None:
    """Coarse scores in robust z-units (median 0, normal-consistent MAD 1; NaN shifts
    get 0), the vote of one window for a common shift; None with fewer than 5
    finite scores.

    Examples
    --------
    >>> robust_z(np.array([0.0, 1.0, 5.0, 1.0, 0.0, np.nan])).round(2).tolist()
    [-0.67, 0.0, 2.7, 0.0, -0.67, 0.0]
    """
    f = np.isfinite(scores)
    if f.sum() < 5:
        return None
    med = median_1d(scores[f])
    scale = mad(scores[f], centre=med) + 1e-6
    return np.where(f, (scores - med) / scale, 0.0)


def _para(a, b, c):
    """Vertex offset of the parabola through (-1, a), (0, b), (1, c); 0 unless a maximum."""
    d = a - 2 * b + c
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(d < 0, 0.5 * (a - c) / np.where(d < 0, d, -1.0), 0.0)

@lru_cache(maxsize=32)
def _grid_dft(n_freq: int, length: int, m: int, upsample: int, start: int = 0, stop: int | None = None):
    """exp(2 pi i g k) for the fine grid g (m points, step 1/upsample, centred on 0) and
    the DFT frequencies k = fftfreq(length)[start:stop]: (m, K) complex."""
    k = np.fft.fftfreq(length)[start:stop]
    g = (np.arange(m) - (m - 1) / 2) / upsample
    return np.exp(2j * np.pi * g[:, None] * k[None, :])


def texture_shift_stack(before: np.ndarray, afters: np.ndarray, *, upsample: int = 20) -> np.ndarray:
    """:func:`texture_shift` of a before-window against every window of a stack.

    Batched FFTs; the cross-power spectrum of real images is Hermitian, so only its
    half (real FFTs) enters the upsampled DFT, whose grid part is one matrix product
    for the whole stack; the result equals the full-spectrum sum.

    Parameters
    ----------
    before : ndarray (h, w) or (n, h, w)
        One before-window for all, or one per after-window (band-passed, tapered).
    afters : ndarray (n, h, w)
        The after-windows (band-passed, tapered).
    upsample : int
        Fine-grid points per pixel of the upsampled DFT.

    Returns
    -------
    ndarray (n, 3)
        Per after-window (dy, dx, quality), as :func:`texture_shift`.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.ndimage import gaussian_filter, shift
    >>> tex = gaussian_filter(np.random.default_rng(9).normal(size=(48, 200)), 2.0)
    >>> afters = np.stack([prepare_texture(shift(tex, (0, d), order=3, mode="nearest")[:, 60:124])
    ...                    for d in (-0.5, 0.8)])
    >>> texture_shift_stack(prepare_texture(tex[:, 60:124]), afters)[:, 1].round(1).tolist()
    [-0.5, 0.8]
    """
    afters = np.asarray(afters)
    n, H, W = afters.shape
    out = np.full((n, 3), np.nan)
    if n == 0:
        return out
    before = np.asarray(before)
    A = sfft.rfft2(np.asarray(before, np.float64), axes=(-2, -1))
    B = sfft.rfft2(np.asarray(afters, np.float64), axes=(-2, -1))
    X = B * np.conj(A if A.ndim == 3 else A[None])                       # (n, H, Wh)
    cc = sfft.irfft2(X, s=(H, W), axes=(-2, -1))
    idx = cc.reshape(n, -1).argmax(axis=1)
    iy, ix = np.unravel_index(idx, (H, W))
    y0 = np.where(iy <= H // 2, iy, iy - H).astype(float)
    x0 = np.where(ix <= W // 2, ix, ix - W).astype(float)
    m = int(round(2 * 1.0 * upsample)) + 1
    grid = (np.arange(m) - (m - 1) / 2) / upsample
    oy = y0[:, None] + grid[None]                                        # (n, m)
    ox = x0[:, None] + grid[None]
    C = _upsampled_cc(X, H, W, y0, x0, m, upsample)
    j = C.reshape(n, -1).argmax(axis=1)
    jy, jx = np.unravel_index(j, (m, m))
    r = np.arange(n)
    inner_y = (jy > 0) & (jy < m - 1)
    inner_x = (jx > 0) & (jx < m - 1)
    jy1, jy2 = np.clip(jy - 1, 0, m - 1), np.clip(jy + 1, 0, m - 1)
    jx1, jx2 = np.clip(jx - 1, 0, m - 1), np.clip(jx + 1, 0, m - 1)
    peak = C[r, jy, jx]
    fy = np.where(inner_y, _para(C[r, jy1, jx], peak, C[r, jy2, jx]), 0.0)
    fx = np.where(inner_x, _para(C[r, jy, jx1], peak, C[r, jy, jx2]), 0.0)
    out[:, 0] = oy[r, jy] + fy / upsample
    out[:, 1] = ox[r, jx] + fx / upsample
    e_b = (np.sum(before.reshape(n, -1) ** 2, axis=1).astype(float) if before.ndim == 3
           else float(np.sum(before ** 2)))
    e_a = np.sum(afters.reshape(n, -1) ** 2, axis=1).astype(float)
    norm = np.sqrt(e_b * e_a) * H * W
    with np.errstate(invalid="ignore", divide="ignore"):
        out[:, 2] = np.where(norm > 0, peak / np.where(norm > 0, norm, 1.0), np.nan)
    return out


def _upsampled_cc(X: np.ndarray, H: int, W: int, y0: np.ndarray, x0: np.ndarray, m: int,
                  upsample: int) -> np.ndarray:
    """(n, m, m) real cross-correlation on the fine grid around each window's integer
    peak (y0, x0), from the half cross-power spectrum ``X`` (n, H, W // 2 + 1)."""
    n, _, Wh = X.shape
    ky = np.fft.fftfreq(H)
    kx_all = np.fft.fftfreq(W)
    kx = kx_all[:Wh]                      # the Nyquist column keeps fftfreq's -1/2
    # exp(2 pi i (y0 + g) ky) = exp(2 pi i y0 ky) exp(2 pi i g ky): a phase per window
    # times a grid matrix shared by all windows
    Gy = _grid_dft(H, H, m, upsample)                                    # (m, H)
    Gx = _grid_dft(W, W, m, upsample, 0, Wh).T                           # (Wh, m)
    py = np.exp(2j * np.pi * y0[:, None] * ky[None])                     # (n, H)
    px = np.exp(2j * np.pi * x0[:, None] * kx[None])                     # (n, Wh)
    # columns 1..W/2-1 stand for themselves and their conjugate partners (w -> W - w)
    cw = np.full(Wh, 2.0)
    cw[0] = 1.0
    if W % 2 == 0:
        cw[-1] = 1.0
    Xp = (X * py[:, :, None]).transpose(1, 0, 2).reshape(H, n * Wh)
    Y = (Gy @ Xp).reshape(m, n, Wh).transpose(1, 0, 2)                   # (n, m, Wh)
    Y = Y * (px * cw[None])[:, None, :]
    C = (Y.reshape(n * m, Wh) @ Gx).real.reshape(n, m, m)                # (n, m, m)
    if H % 2 == 0:
        # the Nyquist row (ky = -1/2 for h and for its partner H - h = h) does not pair:
        # replace its half-spectrum term by the full sum over its columns
        hN = H // 2
        full_x = np.conj(X[:, hN, 1:W - Wh + 1][:, ::-1])                # X[hN, W - w], w = Wh..W-1
        Gx_rest = _grid_dft(W, W, m, upsample, Wh, None).T               # (W - Wh, m)
        px_rest = np.exp(2j * np.pi * x0[:, None] * kx_all[None, Wh:])
        xr = X[:, hN] * px
        row_full = xr @ Gx + (full_x * px_rest) @ Gx_rest
        row_half = (xr * cw[None]) @ Gx
        e_hn = py[:, hN][:, None] * Gy[None, :, hN]                       # (n, m)
        C += (e_hn[:, :, None] * (row_full - row_half)[:, None, :]).real
    return C


def texture_shift(before: np.ndarray, after: np.ndarray, *, upsample: int = 20) -> tuple[float, float, float]:
    """Displacement (dy, dx) of the texture from ``before`` to ``after`` (px), and a quality.

    ``after(x) ≈ before(x - d)`` gives ``d``. Plain (not phase-normalised)
    cross-correlation — with a weak texture in noise it is the more robust —
    located to the pixel by FFT, then refined by an upsampled DFT (Guizar-Sicairos
    et al. 2008, as in ``skimage.registration``) and a parabola on the fine grid.
    The quality is the normalised correlation at the peak (1 = identical).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> a = rng.normal(size=(40, 80)).astype(np.float32)
    >>> from scipy.ndimage import shift
    >>> b = shift(a, (0, 3.3), order=3, mode="wrap")
    >>> dy, dx, q = texture_shift(prepare_texture(a), prepare_texture(b))
    >>> round(dx, 1)
    3.3
    """
    dy, dx, q = texture_shift_stack(before, np.asarray(after)[None], upsample=upsample)[0]
    return float(dy), float(dx), float(q)
