"""Unit slip Δx of each wave from the shift of the material texture, and slip profiles u_x(t).

Points of the interface are stationary before and after a detachment wave and
have moved by the unit slip Δx once it has passed. For windows along x that the
wave fully crossed, we average a few *clean* frames (no dark zone in the window)
just before the zone reaches the window, and a few just after it (and its wake)
has left, and measure the texture's displacement between the two by sub-pixel
cross-correlation (skimage's upsampled DFT registration, after a band-pass that
removes illumination and pixel noise). The displacement is projected on the
strip's axis (the strip may be tilted). Δx is the median over windows, its
standard error from their scatter (with a floor for the registration's own
precision).

Cost: the frames around a wave are read back into a small cache of raw channel
rows (:class:`FrameCache`, flicker gains from the streaming pass); the per-frame
work of a slip profile or a marker (band-pass, template matching, sub-pixel
registration) runs on stacks of equal-shaped windows in a few OpenCV/FFT calls
(:func:`prepare_texture_stack`, :func:`shift_scores_stack`,
:func:`texture_shift_stack`), with the same results as window by window.
The coarse shift search of :func:`measure_slip` covers the whole range only in a
few windows and near their common shift in the others, falling back to the
whole range wherever the windows do not agree.
"""
from __future__ import annotations

from collections import OrderedDict
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
import pandas as pd

from .masks import MaskModel, smooth
from .spacetime import read_rows

__all__ = ["WaveGeometry", "FrameCache", "single_threaded", "texture_shift", "texture_shift_stack", "shift_scores", "shift_scores_stack",
           "prepare_texture", "prepare_texture_stack", "clean_frames", "coverage", "window_plan", "measure_slip",
           "slip_profile"]


@dataclass
class WaveGeometry:
    """Where a wave is: centre ``x(t) = x0 + v (t - t_ref)`` (px, px/s), half-width (px),
    and the range of centre positions where it was observed."""

    x0: float
    v: float
    t_ref: float
    half_width: float
    x_seen_min: float
    x_seen_max: float
    frame_first: int
    frame_last: int

    @classmethod
    def from_track(cls, tr) -> "WaveGeometry":
        """From a :class:`pipeline.waves.WaveTrack` (its centre fit, width and frames)."""
        f = tr.fits["centre"]
        xs_seen = f.x(tr.times)
        hw = 0.5 * (tr.width_px if np.isfinite(tr.width_px) else 4.0)
        return cls(f.x0, f.v, f.t_ref, hw, float(np.min(xs_seen)), float(np.max(xs_seen)),
                   int(tr.frames.min()), int(tr.frames.max()))

    def x(self, t):
        return self.x0 + self.v * (np.asarray(t, float) - self.t_ref)

    def t_at(self, x):
        return self.t_ref + (np.asarray(x, float) - self.x0) / self.v


class FrameCache:
    """Channel rows ``r0:r1`` of single frames, read through ``rec.rows`` on demand.

    The last ``max_frames`` frames are kept as stored (uint16 for a camera: half
    the memory of float32); :meth:`crop` and :meth:`mean` hand out
    flicker-corrected float32 sub-images ``raw / gain`` of only the rows and
    columns asked for. The per-frame flicker gains are those of the streaming
    pass when given (``gains``, one per frame of the recording), otherwise
    computed here once per frame with :meth:`MaskModel.gain`.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.measure import ArrayRecording
    >>> from pipeline.masks import build_mask_model
    >>> img = np.full((6, 40, 64), 200, np.uint16); img[:, 12:28] = 2000
    >>> rec = ArrayRecording(img, pixel_size_m=2.8e-6, frame_interval_s=1e-3)
    >>> cache = FrameCache(rec, build_mask_model(rec), 10, 30, gains=np.ones(6))
    >>> cache.crop([0, 1], (2, 6), (5, 9)).shape, float(cache.mean([2, 3], (4, 5), (0, 1))[0, 0])
    ((2, 4, 4), 2000.0)
    """

    def __init__(self, rec, mm: MaskModel, r0: int, r1: int, max_frames: int = 64,
                 gains: np.ndarray | None = None):
        self.rec, self.mm, self.r0, self.r1 = rec, mm, r0, r1
        self.max_frames = int(max_frames)
        self.gains = None if gains is None else np.asarray(gains, float)
        self._raw: OrderedDict[int, np.ndarray] = OrderedDict()
        self._gain: dict[int, float] = {}
        self._pool: list[np.ndarray] = []      # buffers of frames let go, for the next reads
        self.frames_read = 0

    def _load(self, frames: list[int], later=()) -> None:
        """Have ``frames`` in the cache. ``later``: frames the caller will ask for next, in
        ascending order (kept, if room allows, over the frames nobody asked for)."""
        want = set(frames)
        missing = sorted(f for f in want if f not in self._raw)
        keep = max(self.max_frames, len(want))
        # make room first: never more than ``keep`` frames held, not even while reading.
        # Let go of the least recently used frames not asked for, then of the frames asked
        # for later, the last needed first; the memory of the frames let go is reused for
        # the frames read next (already-touched pages: no page faults)
        n_out = len(self._raw) + len(missing) - keep
        if n_out > 0:
            later = set(later)
            free = [f for f in self._raw if f not in want and f not in later]
            if len(free) < n_out:
                free += sorted((f for f in self._raw if f not in want and f in later), reverse=True)
            for f in free[:n_out]:
                self._pool.append(self._raw.pop(f))
        for i in range(0, len(missing), 16):          # bounded read blocks
            chunk = missing[i:i + 16]
            block = read_rows(self.rec, self.r0, self.r1, chunk)
            self.frames_read += len(chunk)
            for f, img in zip(chunk, block):
                buf = self._pool.pop() if self._pool else None
                if buf is None or buf.shape != img.shape or buf.dtype != img.dtype:
                    buf = np.empty(img.shape, img.dtype)
                np.copyto(buf, img)          # own copy: the block is not kept
                if f not in self._gain:
                    if self.gains is not None:
                        g = float(self.gains[f])
                        g = g if np.isfinite(g) and g > 0 else 1.0
                    else:
                        g = self.mm.gain(smooth(np.asarray(buf, np.float32), *self.mm.sigma_px), self.r0,
                                         presmoothed=True)
                    self._gain[f] = float(g)
                self._raw[f] = buf
        # the spare buffers and the frames held stay within the cache's size
        del self._pool[max(0, self.max_frames - len(self._raw)):]
        for f in frames:
            self._raw.move_to_end(f)

    def gain(self, f: int) -> float:
        """Flicker gain of frame ``f``."""
        self._load([int(f)])
        return self._gain[int(f)]

    def crop(self, frames, rows=(0, None), cols=(0, None)) -> np.ndarray:
        """(n, rows, cols) float32 flicker-corrected sub-images; ``rows`` relative to ``r0``."""
        frames = [int(f) for f in frames]
        self._load(frames)
        ys, xs = slice(*rows), slice(*cols)
        first = self._raw[frames[0]][ys, xs]
        out = np.empty((len(frames),) + first.shape, np.float32)
        for i, f in enumerate(frames):
            # float32(raw) / g exactly as a whole frame would be corrected, only on the crop
            np.divide(self._raw[f][ys, xs], self._gain[f], out=out[i], dtype=np.float32, casting="unsafe")
        return out

    def mean(self, frames, rows=(0, None), cols=(0, None)) -> np.ndarray:
        """Mean of :meth:`crop` over the frames (the same float32 sums, without the stack)."""
        frames = [int(f) for f in frames]
        self._load(frames)
        ys, xs = slice(*rows), slice(*cols)
        acc = np.divide(self._raw[frames[0]][ys, xs], self._gain[frames[0]], dtype=np.float32, casting="unsafe")
        if len(frames) > 1:
            tmp = np.empty_like(acc)
            for f in frames[1:]:
                np.divide(self._raw[f][ys, xs], self._gain[f], out=tmp, dtype=np.float32, casting="unsafe")
                acc += tmp
        # np.mean's float32 sum over the frame axis, then the division by their number
        return np.true_divide(acc, len(frames), dtype=np.float32)

    def means(self, requests) -> list[np.ndarray]:
        """:meth:`mean` of several ``(frames, rows, cols)`` requests, each frame read once:
        the frames are visited in ascending order and added to every request that
        uses them (the same float32 sums, in the same order, as :meth:`mean`)."""
        need: dict[int, list[int]] = {}
        for k, (frames, _, _) in enumerate(requests):
            for f in frames:
                need.setdefault(int(f), []).append(k)
        acc: list = [None] * len(requests)
        tmps: dict = {}
        order = sorted(need)
        for i in range(0, len(order), 16):
            chunk = order[i:i + 16]
            self._load(chunk, later=order[i + 16:])
            for f in chunk:
                raw, g = self._raw[f], self._gain[f]
                for k in need[f]:
                    _, rows, cols = requests[k]
                    src = raw[slice(*rows), slice(*cols)]
                    if acc[k] is None:
                        acc[k] = np.divide(src, g, dtype=np.float32, casting="unsafe")
                    else:
                        # the same float32 quotient, added in place (no temporary per frame)
                        tmp = tmps.get(acc[k].shape)
                        if tmp is None:
                            tmp = tmps[acc[k].shape] = np.empty(acc[k].shape, np.float32)
                        np.divide(src, g, out=tmp, dtype=np.float32, casting="unsafe")
                        acc[k] += tmp
        return [np.true_divide(a, len(req[0]), dtype=np.float32) for a, req in zip(acc, requests)]

    def get(self, frames) -> np.ndarray:
        """(n, r1 - r0, width) float32: the whole channel rows of the frames."""
        return self.crop(frames)


def _median_rows(a: np.ndarray) -> np.ndarray:
    """``np.median(a, axis=-1)`` (same values) by one single-kth partition: for an even
    count the lower middle element is the largest of the partition's left part."""
    a = np.asarray(a)
    n = a.shape[-1]
    k = n // 2
    p = np.partition(a, k, axis=-1)
    hi = p[..., k]
    if n % 2:
        return hi
    lo = p[..., :k].max(axis=-1)
    return (lo + hi) / 2


def prepare_texture(img: np.ndarray, valid: np.ndarray | None = None, taper: bool = True) -> np.ndarray:
    """Band-pass a texture window for registration.

    A 3 x 3 median removes isolated hot pixels (static: they would pin the
    registration to zero shift); the smooth illumination is subtracted, pixel
    noise damped, outliers clipped at 4 robust sigmas, and the window tapered.
    """
    img = np.asarray(img, np.float32)
    if min(img.shape) >= 3:
        img = cv2.medianBlur(np.ascontiguousarray(img), 3)
    hp = img - smooth(img, 6.0, 6.0)
    bp = smooth(hp, 0.8, 0.8)
    if valid is not None:
        bp = np.where(valid, bp, 0.0)
    flat = bp.ravel()
    s = 1.4826 * float(_median_rows(np.abs(flat - _median_rows(flat)))) + 1e-12
    bp = np.clip(bp, -4 * s, 4 * s).astype(np.float32)
    return _taper(bp) if taper else bp


def _taper(bp: np.ndarray) -> np.ndarray:
    """The Hann taper of :func:`prepare_texture` applied to an untapered result."""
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


def prepare_texture_stack(stack: np.ndarray, valid: np.ndarray | None = None, taper: bool = True) -> np.ndarray:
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
    med = _median_rows(flat)
    s = 1.4826 * _median_rows(np.abs(flat - med[:, None])).astype(np.float64) + 1e-12
    lim = (4 * s).astype(np.float32)[:, None, None]
    bp = np.clip(bp, -lim, lim)
    if not taper:
        return bp.astype(np.float32)
    wy = np.hanning(h + 2)[1:-1]
    wx = np.hanning(w + 2)[1:-1]
    return (bp * (wy[:, None] * wx[None, :])[None]).astype(np.float32)


def shift_scores(before: np.ndarray, after_wide: np.ndarray, x_off: int, y_off: int, search: int,
                 y_trim: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Normalised correlation of a before-window with an after-strip for every integer
    x-shift in ``[-search, search]`` (NaN where the shifted window leaves the strip),
    maximised over row shifts of up to ``y_trim``; returns (scores, row shift per x-shift).

    ``x_off``/``y_off``: column/row of the window's origin inside ``after_wide``.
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


def shift_scores_stack(before: np.ndarray, after_stack: np.ndarray, x_off: int, y_off: int, search: int,
                       y_trim: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """:func:`shift_scores` of one before-window against every strip of a (n, H, W) stack:
    (n, 2 search + 1) scores and row shifts. One template matching over the strips
    stacked one above the other (only placements inside one strip are kept)."""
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


def _para(a, b, c):
    """Vertex offset of the parabola through (-1, a), (0, b), (1, c); 0 unless a maximum."""
    d = a - 2 * b + c
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(d < 0, 0.5 * (a - c) / np.where(d < 0, d, -1.0), 0.0)


def _openblas_thread_calls():
    """(get, set) of the OpenBLAS thread count of the libraries numpy loaded, or None."""
    import ctypes

    try:
        with open("/proc/self/maps") as fh:
            paths = {ln.split()[-1] for ln in fh if "openblas" in ln.lower() and ".so" in ln}
    except OSError:
        return None
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, put in (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                         ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
                         ("openblas_get_num_threads", "openblas_set_num_threads")):
            if hasattr(lib, get) and hasattr(lib, put):
                return getattr(lib, get), getattr(lib, put)
    return None


def _blas_threads() -> int:
    """OpenBLAS's current thread count (0 when unknown)."""
    global _BLAS_CALLS
    if _BLAS_CALLS is None:
        _BLAS_CALLS = _openblas_thread_calls() or False
    if not _BLAS_CALLS:
        return 0
    try:
        return int(_BLAS_CALLS[0]())
    except Exception:
        return 0


_BLAS_CALLS = None


@contextmanager
def single_threaded():
    """Run the block with OpenBLAS and OpenCV on one thread each, then restore them.

    The per-wave stage makes thousands of small matrix products (upsampled DFTs)
    and small filters; multi-threaded OpenBLAS makes each product 10-50x slower
    on a busy machine (its threads wait for each other and spin), and OpenCV's
    threads cost ~10 % more CPU than they save on such small images. OpenBLAS
    is left alone where numpy does not use it.
    """
    n_cv = cv2.getNumThreads()
    cv2.setNumThreads(1)
    calls = _openblas_thread_calls()
    old = None
    if calls is not None:
        try:
            old = int(calls[0]())
            calls[1](1)
        except Exception:       # an unexpected ABI: leave BLAS alone
            old = None
    try:
        yield
    finally:
        if old is not None:
            calls[1](old)
        cv2.setNumThreads(n_cv)


def _rows_matmul(E: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``E @ X`` ((n,) m, k) @ ((n,) k, q) in slabs of rows small enough that OpenBLAS
    runs each on one thread: on a busy machine its threads wait for each other (and
    burn CPU) on such small products."""
    m, k, q = E.shape[-2], E.shape[-1], X.shape[-1]
    step = max(1, 40_000 // max(k * q, 1))
    if step >= m or _blas_threads() == 1:
        return E @ X
    return np.concatenate([E[..., a:a + step, :] @ X for a in range(0, m, step)], axis=-2)


@lru_cache(maxsize=32)
def _grid_dft(n_freq: int, length: int, m: int, upsample: int, start: int = 0, stop: int | None = None):
    """exp(2 pi i g k) for the fine grid g (m points, step 1/upsample, centred on 0) and
    the DFT frequencies k = fftfreq(length)[start:stop]: (m, K) complex."""
    k = np.fft.fftfreq(length)[start:stop]
    g = (np.arange(m) - (m - 1) / 2) / upsample
    return np.exp(2j * np.pi * g[:, None] * k[None, :])


def texture_shift_stack(before: np.ndarray, afters: np.ndarray, upsample: int = 20) -> np.ndarray:
    """:func:`texture_shift` of a before-window (h, w) — or one before-window per after-window,
    (n, h, w) — against every window of a (n, h, w) stack: (n, 3) array of (dy, dx, quality).

    Batched FFTs; the cross-power spectrum of real images is Hermitian, so only its
    half (real FFTs) enters the upsampled DFT, whose grid part is one matrix product
    for the whole stack; the result equals the full-spectrum sum.
    """
    from scipy import fft as sfft

    afters = np.asarray(afters)
    n, H, W = afters.shape
    out = np.full((n, 3), np.nan)
    if n == 0:
        return out
    before = np.asarray(before)
    A = sfft.rfft2(np.asarray(before, np.float64), axes=(-2, -1))
    B = sfft.rfft2(np.asarray(afters, np.float64), axes=(-2, -1))
    X = B * np.conj(A if A.ndim == 3 else A[None])                       # (n, H, Wh)
    Wh = X.shape[2]
    cc = sfft.irfft2(X, s=(H, W), axes=(-2, -1))
    idx = cc.reshape(n, -1).argmax(axis=1)
    iy, ix = np.unravel_index(idx, (H, W))
    y0 = np.where(iy <= H // 2, iy, iy - H).astype(float)
    x0 = np.where(ix <= W // 2, ix, ix - W).astype(float)
    m = int(round(2 * 1.0 * upsample)) + 1
    grid = (np.arange(m) - (m - 1) / 2) / upsample
    oy = y0[:, None] + grid[None]                                        # (n, m)
    ox = x0[:, None] + grid[None]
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
    Y = _rows_matmul(Gy, Xp).reshape(m, n, Wh).transpose(1, 0, 2)       # (n, m, Wh)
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


def texture_shift(before: np.ndarray, after: np.ndarray, upsample: int = 20) -> tuple[float, float, float]:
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
    dy, dx, q = texture_shift_stack(before, np.asarray(after)[None], upsample)[0]
    return float(dy), float(dx), float(q)


def clean_frames(covered: np.ndarray, x0: int, x1: int) -> np.ndarray:
    """Per frame, True when no wave zone (nor its guard / wake) covers columns ``x0:x1``."""
    sub = covered[:, max(x0, 0):max(x1, x0 + 1)]
    return ~sub.any(axis=1)


def coverage(geoms: list["WaveGeometry"], times: np.ndarray, width: int, guard_px: float = 4.0,
             wake_px: float | None = None, exposure_s: float = 0.0) -> np.ndarray:
    """(n_frames, width) bool: columns covered by some wave's zone (blurred extent, guard,
    and a wake behind it) in each frame, from the fitted laws of the waves."""
    cov = np.zeros((times.size, width), bool)
    xs = np.arange(width)
    increasing = bool(np.all(np.diff(times) > 0))
    for g in geoms:
        wake = max(2.0 * g.half_width, 12.0) if wake_px is None else wake_px
        f0 = max(g.frame_first - 2, 0)
        # the wake lingers after the zone has left the view: extend by the time it needs
        # (a zone stops existing after its last sighting plus the time to cross the wake:
        # the frames after that are not covered, and not computed — times increase)
        t_end = times[min(g.frame_last, times.size - 1)] + (wake + 2 * g.half_width) / max(abs(g.v), 1e-12)
        f1 = times.size - 1
        if increasing:
            f1 = min(f1, int(np.searchsorted(times, t_end, side="right")) - 1)
        if f1 < f0:
            continue
        t = times[f0:f1 + 1]
        xc = g.x(t)
        blur = abs(g.v) * exposure_s / 2
        lo = xc - g.half_width - guard_px - blur
        hi = xc + g.half_width + guard_px + blur
        if g.v > 0:
            lo = lo - wake
        else:
            hi = hi + wake
        # a zone only exists from its first sighting (it may nucleate in view)
        m = (xs[None, :] >= lo[:, None]) & (xs[None, :] <= hi[:, None])
        m[t > t_end] = False          # (none left when the times increase)
        cov[f0:f1 + 1] |= m
    return cov


def _pick(clean: np.ndarray, start: int, step: int, k: int) -> list[int]:
    """Up to ``k`` contiguous clean frames from ``start`` walking by ``step``."""
    out = []
    i = start
    n = clean.size
    while 0 <= i < n and len(out) < k:
        if not clean[i]:
            if out:
                break
        else:
            out.append(i)
        i += step
        if not out and abs(i - start) > 3 * k + 10:
            break
    return sorted(out)


def window_plan(geom: WaveGeometry, times: np.ndarray, width: int, win: int,
                guard_px: float, wake_px: float, guard_frames: int = 2) -> list[dict]:
    """Windows [xa, xb) the wave fully crossed, with the frame index just before the zone
    reaches each and just after it (and its wake) left."""
    lo = max(geom.x_seen_min, 0.0)
    hi = min(geom.x_seen_max, width)
    plans = []
    if hi - lo < win:
        # narrow crossing: one window centred on it (if it fits in the image)
        c = 0.5 * (lo + hi)
        starts = [int(round(c - win / 2))]
    else:
        starts = list(range(int(np.ceil(lo)), int(hi - win) + 1, max(win // 2, 1)))
    for xa in starts:
        xb = xa + win
        if xa < 0 or xb > width:
            continue
        if geom.v > 0:
            t_in = geom.t_at(xa - geom.half_width - guard_px)
            t_out = geom.t_at(xb + geom.half_width + wake_px)
        else:
            t_in = geom.t_at(xb + geom.half_width + guard_px)
            t_out = geom.t_at(xa - geom.half_width - wake_px)
        i_in = int(np.searchsorted(times, t_in)) - 1 - guard_frames
        i_out = int(np.searchsorted(times, t_out)) + guard_frames
        if i_in < 0 or i_out >= times.size:
            continue
        plans.append({"xa": xa, "xb": xb, "i_before": i_in, "i_after": i_out})
    return plans


def measure_slip(rec, mm: MaskModel, geom: WaveGeometry, times: np.ndarray,
                 covered: np.ndarray, cache: FrameCache, *,
                 win: int | None = None, n_avg: int = 8, rows_frac=(0.12, 0.88),
                 two_stage: bool = True, refine_px: int = 8) -> dict:
    """Unit slip of one wave from texture shifts in windows it crossed.

    For each window: the mean of up to ``n_avg`` clean frames just before the
    zone arrives and just after it (and its wake) left; a coarse integer shift
    by template matching of the before-window in a wider after-strip; windows
    disagreeing with the best-matching window, or whose displaced window would
    leave the image, are dropped; the rest are refined to sub-pixel precision.

    With ``two_stage`` the full shift range is searched only in a few windows spread
    along the crossing; when they agree on a common shift, the other windows are
    searched within ``refine_px`` of it. Whenever that shortcut is not trustworthy
    (the first windows disagree, a refined window's best match is not the common
    shift or correlates much worse than the first windows' matches, the final vote
    moves away) the windows concerned, or all, are searched over the full range:
    the result is that of the full search (``two_stage=False``) unless the
    band-pass of a narrower strip moves a window's integer match.

    Returns
    -------
    dict
        ``dx_px`` (along the strip, signed along +x), ``dx_stderr_px``, ``n_windows``,
        ``windows`` (list of per-window dicts: frames, shifts, the before/after
        mean images used by :func:`pipeline.tracks.particle_step`).
    """
    ch = mm.channel
    w = ch.width
    hw = geom.half_width
    if win is None:
        win = int(np.clip(w // 5, 48, 96))
        win = min(win, w)
    # the slip is of the order of the zone width (paper); search generously
    search = int(max(3 * 2 * hw, 40))
    guard = max(4.0, 0.5 * hw)
    wake = max(2.0 * hw, 12.0)
    plans = window_plan(geom, times, w, win, guard, wake)
    slope = ch.slope
    cos = ch.cos_tilt
    y_pad = 2
    cands = []
    for p in plans:
        clean = clean_frames(covered, p["xa"] - 2, p["xb"] + 2)
        fb = _pick(clean, p["i_before"], -1, n_avg)
        fa = _pick(clean, p["i_after"], +1, n_avg)
        if not fb or not fa:
            continue
        xa, xb = p["xa"], p["xb"]
        xs = np.array([xa, xb - 1], float)
        ra = int(np.ceil(max(ch.line_rows(rows_frac[0], xs)))) - cache.r0
        rb = int(np.floor(min(ch.line_rows(rows_frac[1], xs)))) + 1 - cache.r0
        if rb - ra < 4:
            ra = int(np.ceil(max(ch.top(xs)))) - cache.r0
            rb = int(np.floor(min(ch.bottom(xs)))) + 1 - cache.r0
        if rb - ra < 3:
            continue
        hc = cache.r1 - cache.r0
        r_lo, r_hi = max(ra - y_pad, 0), min(rb + y_pad, hc)
        s0, s1 = max(0, xa - search), min(w, xb + search)
        a0, a1 = max(r_lo - y_pad, 0), min(r_hi + y_pad, hc)
        valid = mm.valid_mask[cache.r0 + ra:cache.r0 + rb, xa:xb]
        cands.append(dict(p, fb=fb, fa=fa, ra=ra, rb=rb, a0=a0, a1=a1, s0=s0, s1=s1, valid=valid,
                          r_lo=r_lo, r_hi=r_hi))
    # the mean images, only the rows/columns used: the before-window, and the after-strip
    # searched (with the rows a row shift of the match may reach); every frame of one
    # request batch read once. The after-strips are read as the search needs them: whole
    # for the full range, only the columns near the common shift (and the window's own,
    # for the particles) for the refined windows
    def load(idx, k_lo=None, k_hi=None):
        # the before-windows of these windows (of all, with no windows given: the last call)
        # along with their after-strips, the frames of both read in one pass: the windows of
        # the first search stage, then the others, each frame read (about) once
        need_b = [i for i in (idx if len(idx) else range(len(cands))) if "ib" not in cands[i]]
        reqs = [(cands[i]["fb"], (cands[i]["ra"], cands[i]["rb"]), (cands[i]["xa"], cands[i]["xb"]))
                for i in need_b]
        todo = []
        for i in idx:
            c = cands[i]
            xa, xb = c["xa"], c["xb"]
            if k_lo is None:
                s0, s1 = max(0, xa - search), min(w, xb + search)
            else:
                s0, s1 = max(0, xa + min(k_lo, 0)), min(w, xb + max(k_hi, 0))
            if "stack_a" in c and c["s0"] <= s0 and s1 <= c["s1"]:
                continue
            c["s0"], c["s1"] = s0, s1
            todo.append(i)
            reqs.append((c["fa"], (c["a0"], c["a1"]), (s0, s1)))
        if not reqs:
            return
        means = cache.means(reqs)
        n_b = len(need_b)
        if n_b:
            for i, m in zip(need_b, means[:n_b]):
                cands[i]["ib"] = m
            # band-pass the before-windows of equal shape together (the same as one by one)
            _prep_batched(cands, [(i, cands[i]["ib"]) for i in need_b], "pb", with_valid=True)
        for i, m in zip(todo, means[n_b:]):
            cands[i]["stack_a"] = m

    # coarse integer shift: the before-window searched in a wider after-strip (the slip may
    # be comparable to the window: a windowed correlation alone fails)
    _coarse_search(cands, search, y_pad, two_stage, refine_px, load)
    load([])
    k_ref = None
    if cands:
        # the common slip: the shift all windows agree on (mean correlation over windows;
        # a window whose true match would leave the image only adds noise there)
        # each window votes with its correlation in robust z-units (a window whose true
        # match would leave the image has NaN there and does not vote)
        k_ref = _vote(cands, search)
        for c in cands:
            sc = c["scores"]
            if k_ref is None:
                c["kx"], c["ky"], c["cq"] = 0, 0, np.nan
                continue
            lo, hi = k_ref - 2 + search, k_ref + 2 + search + 1
            loc = sc[max(lo, 0):min(hi, sc.size)]
            if not np.isfinite(loc).any():
                c["kx"], c["ky"], c["cq"] = 10 ** 6, 0, np.nan
                continue
            j = max(lo, 0) + int(np.nanargmax(loc))
            c["kx"], c["ky"], c["cq"] = j - search, int(c["dys"][j]), float(sc[j])
            # this window's own best match should be (close to) the common one
            c["own_best"] = int(np.nanargmax(sc)) - search if np.isfinite(sc).any() else None
    results = []
    why = {"plans": len(plans), "with_clean_frames": len(cands), "not_common_slip": 0,
           "leaves_image": 0, "refine_failed": 0}
    if cands and k_ref is not None:
        fine = []
        for c in cands:
            xa, xb, ra, rb, ky, kx = c["xa"], c["xb"], c["ra"], c["rb"], c["ky"], c["kx"]
            if abs(kx - k_ref) > 3:
                why["not_common_slip"] += 1
                continue   # the match in this window is not the common slip
            stack_a, a0, s0 = c["stack_a"], c["a0"], c["s0"]
            if not (0 <= xa + kx and xb + kx <= w and 0 <= ra + ky and rb + ky <= cache.r1 - cache.r0):
                why["leaves_image"] += 1
                continue   # the displaced window leaves the image
            # sub-pixel: the after-window taken where the texture went, so both overlap
            ia = stack_a[ra + ky - a0:rb + ky - a0, xa + kx - s0:xb + kx - s0]
            va = mm.valid_mask[cache.r0 + ra + ky:cache.r0 + rb + ky, xa + kx:xb + kx]
            fine.append((c, ia, c["valid"] & va))
        # the sub-pixel registrations, windows of equal shape in one batch
        reg = {}
        groups: dict = {}
        for j, (c, ia, v) in enumerate(fine):
            groups.setdefault(ia.shape, []).append(j)
        for members in groups.values():
            ias = prepare_texture_stack(np.stack([fine[j][1] for j in members]),
                                        np.stack([fine[j][2] for j in members]))
            pbs = np.stack([_taper(fine[j][0]["pb"]) for j in members])
            for j, r in zip(members, texture_shift_stack(pbs, ias)):
                reg[j] = r
        for j, (c, ia, v) in enumerate(fine):
            xa, xb, ra, rb, ky, kx = c["xa"], c["xb"], c["ra"], c["rb"], c["ky"], c["kx"]
            stack_a, a0, s0 = c["stack_a"], c["a0"], c["s0"]
            ry, rx, q = (float(t) for t in reg[j])
            if abs(rx) > 2 or abs(ry) > 2:
                why["refine_failed"] += 1
                continue  # inconsistent: registration failed in this window
            dy, dx = ky + ry, kx + rx
            s_along = (dx + dy * slope) * cos     # projection on the strip's axis
            results.append({"xa": xa, "xb": xb, "i_before": c["i_before"], "i_after": c["i_after"],
                            "frames_before": c["fb"], "frames_after": c["fa"], "dy_px": dy, "dx_px": dx,
                            "s_px": s_along, "quality": q, "coarse_quality": c["cq"],
                            "rows": (cache.r0 + ra, cache.r0 + rb),
                            "before": c["ib"], "after": stack_a[ra - a0:rb - a0, xa - s0:xb - s0].copy()})
    if not results:
        return {"dx_px": np.nan, "dx_stderr_px": np.nan, "n_windows": 0, "windows": [], "why": why}
    s = np.array([r["s_px"] for r in results])
    med = float(np.median(s))
    # drop windows whose registration failed (far from the others)
    mad = 1.4826 * np.median(np.abs(s - med)) if s.size >= 3 else 0.0
    keep = np.abs(s - med) <= max(4 * mad, 0.5) if s.size >= 3 else np.ones(s.size, bool)
    sk = s[keep]
    med = float(np.median(sk))
    if sk.size >= 3:
        se = 1.2533 * float(np.std(sk, ddof=1)) / np.sqrt(sk.size)
    elif sk.size == 2:
        se = abs(sk[0] - sk[1]) / 2
    else:
        se = 0.15
    se = float(np.hypot(se, 0.03))   # floor: registration precision of the upsampled DFT
    return {"dx_px": med, "dx_stderr_px": se, "n_windows": int(sk.size), "windows": results, "why": why}


def _prep_batched(cands: list[dict], items: list, dst: str, with_valid: bool) -> None:
    """``cands[i][dst] = prepare_texture(img)`` (untapered) for ``(i, img)`` items, the
    images of equal shape band-passed a few at a time in one stack (same result)."""
    groups: dict = {}
    for i, img in items:
        groups.setdefault(img.shape, []).append((i, img))
    for group in groups.values():
        for k in range(0, len(group), 4):        # a few at a time: bounded temporaries
            members = group[k:k + 4]
            stack = np.stack([img for _, img in members])
            valid = np.stack([cands[i]["valid"] for i, _ in members]) if with_valid else None
            prep = prepare_texture_stack(stack, valid, taper=False)
            for (i, _), pr in zip(members, prep):
                cands[i][dst] = pr


def _scores_in(cands: list[dict], idx: list[int], search: int, y_pad: int, k_lo: int | None = None,
               k_hi: int | None = None) -> None:
    """Coarse scores of the windows ``idx`` for x-shifts ``k_lo..k_hi`` (all of
    ``±search`` when None): the after-strip's columns those shifts reach, band-passed,
    then :func:`shift_scores` (NaN at the shifts not searched)."""
    items, cols = [], {}
    for i in idx:
        c = cands[i]
        strip = c["stack_a"][c["r_lo"] - c["a0"]:c["r_hi"] - c["a0"]]
        n0, n1 = 0, strip.shape[1]
        if k_lo is not None:
            n0 = max(n0, c["xa"] + k_lo - c["s0"])
            n1 = min(n1, c["xb"] + k_hi - c["s0"])
            if n1 - n0 < c["xb"] - c["xa"]:
                n0, n1 = 0, strip.shape[1]   # the range leaves the strip: search it all
        cols[i] = n0
        items.append((i, strip[:, n0:n1]))
    _prep_batched(cands, items, "wide", with_valid=False)
    for i in idx:
        c = cands[i]
        c["scores"], c["dys"] = shift_scores(c["pb"], c.pop("wide"), c["xa"] - c["s0"] - cols[i],
                                             c["ra"] - c["r_lo"], search, y_pad)


def _vote(cands: list[dict], search: int) -> int | None:
    """The common integer shift: each window votes with its correlation in robust z-units
    (NaN shifts — not searched, or the match would leave the image — do not vote)."""
    Z = []
    for c in cands:
        sc = c["scores"]
        f = np.isfinite(sc)
        if f.sum() < 5:
            continue
        med = np.median(sc[f])
        mad = 1.4826 * np.median(np.abs(sc[f] - med)) + 1e-6
        Z.append(np.where(f, (sc - med) / mad, 0.0))
    total = np.sum(Z, axis=0) if Z else np.full(2 * search + 1, np.nan)
    return int(np.nanargmax(total)) - search if np.isfinite(total).any() else None


def _own_best(c: dict, search: int):
    """(shift, score) of a window's own best coarse match, or (None, nan)."""
    sc = c["scores"]
    if not np.isfinite(sc).any():
        return None, np.nan
    j = int(np.nanargmax(sc))
    return j - search, float(sc[j])


def _coarse_search(cands: list[dict], search: int, y_pad: int, two_stage: bool, refine_px: int,
                   load=None, n_first: int = 4, tol: int = 2) -> None:
    """``scores``/``dys`` of every window: the full range, or (``two_stage``) the full
    range in ``n_first`` windows spread along the crossing and ``±refine_px`` around
    their common shift in the others, with a fall back to the full range wherever the
    common shift is not trustworthy (see :func:`measure_slip`). ``load(idx, k_lo, k_hi)``
    (None: the windows are loaded) reads the windows' after-strips for those shifts
    (all of ``±search`` when ``k_lo`` is None)."""
    def scores_in(cands, idx, search, y_pad, k_lo=None, k_hi=None):
        if load is not None:
            load(idx, k_lo, k_hi)
        _scores_in(cands, idx, search, y_pad, k_lo, k_hi)

    n = len(cands)
    if not two_stage or n < n_first + 3 or refine_px >= search:
        scores_in(cands, list(range(n)), search, y_pad)
        return
    first = sorted({int(round(q * (n - 1))) for q in np.linspace(0, 1, n_first)})
    scores_in(cands, first, search, y_pad)
    k1 = _vote([cands[i] for i in first], search)
    rest = [i for i in range(n) if i not in first]
    if k1 is None:
        scores_in(cands, rest, search, y_pad)
        return
    bests = [_own_best(cands[i], search) for i in first]
    agree = [q for k, q in bests if k is not None and abs(k - k1) <= tol]
    if len(agree) < max(3, int(np.ceil(2 * len(first) / 3))):
        scores_in(cands, rest, search, y_pad)        # the first windows disagree
        return
    q_ref = float(np.median(agree))
    scores_in(cands, rest, search, y_pad, k1 - refine_px, k1 + refine_px)
    # a refined window whose best match (in its range) is not the common shift, or that
    # correlates much worse than the first windows: its true match may lie outside
    doubt = []
    for i in rest:
        k, q = _own_best(cands[i], search)
        if k is None or abs(k - k1) > tol or not q >= 0.5 * q_ref:
            doubt.append(i)
    if len(doubt) > max(1, len(rest) // 4):
        scores_in(cands, rest, search, y_pad)        # not one common shift: full search
        return
    if doubt:
        scores_in(cands, doubt, search, y_pad)
    k_ref = _vote(cands, search)
    if k_ref is None or abs(k_ref - k1) > tol:
        scores_in(cands, [i for i in rest if i not in doubt], search, y_pad)


def slip_profile(mm: MaskModel, geom: WaveGeometry, times: np.ndarray,
                 cache: FrameCache, window: dict, pixel_size_m: float,
                 max_frames: int = 60, win: int = 40, min_quality: float = 0.5,
                 through_zone: bool = False) -> pd.DataFrame:
    """u_x(t) of the material at one window during a wave's passage.

    Each frame between the window's before- and after-frames is registered
    against the before-image (coarse integer shift within the range
    ``[0, Δx]`` of that window, ± 3 px, then sub-pixel); frames where the zone
    covers the window are registered too when ``through_zone`` (the texture may
    show, weakly, through a detached zone) and kept only when the correlation
    quality reaches ``min_quality``; the column ``in_zone`` flags them.
    """
    ch = mm.channel
    w = ch.width
    xc = 0.5 * (window["xa"] + window["xb"])
    xa = int(max(0, round(xc - win / 2)))
    xb = min(w, xa + win)
    ra, rb = window["rows"][0] - cache.r0, window["rows"][1] - cache.r0
    f0 = window["frames_before"][-1]
    f1 = window["frames_after"][0]
    frames = np.unique(np.round(np.linspace(f0, f1, min(max_frames, f1 - f0 + 1))).astype(int))
    ref = cache.mean(window["frames_before"], (ra, rb), (xa, xb))
    valid = mm.valid_mask[cache.r0 + ra:cache.r0 + rb, xa:xb]
    pref_flat = prepare_texture(ref, valid, taper=False)
    pref = _taper(pref_flat)                 # prepare_texture(ref, valid), without doing it twice
    d_hint = float(window.get("dx_px", 0.0))
    k_lo, k_hi = int(np.floor(min(0.0, d_hint))) - 3, int(np.ceil(max(0.0, d_hint))) + 3
    search = max(abs(k_lo), abs(k_hi))
    xc_t = geom.x(times)
    g = geom.half_width + max(4.0, 0.5 * geom.half_width)   # zone, chevron arms, blur
    hidden = ~((xc_t + g < xa - 1) | (xc_t - g > xb + 1))
    y_pad = 2
    hc = cache.r1 - cache.r0
    # only the columns the searched shifts k_lo..k_hi reach (the material moves one way)
    s0, s1 = max(0, xa + k_lo), min(w, xb + k_hi)
    r_lo, r_hi = max(ra - y_pad, 0), min(rb + y_pad, hc)
    a0, a1 = max(r_lo - y_pad, 0), min(r_hi + y_pad, hc)     # rows a row shift may reach
    u_px = {int(f): np.nan for f in frames}
    todo = [int(f) for f in frames if through_zone or not hidden[f]]
    if todo:
        # every frame's after-strip at once: one band-pass, one template matching,
        # one batch of sub-pixel registrations
        crops = cache.crop(todo, (a0, a1), (s0, s1))
        sc, dys = shift_scores_stack(pref_flat, prepare_texture_stack(crops[:, r_lo - a0:r_hi - a0], None, taper=False),
                                     xa - s0, ra - r_lo, search, y_pad)
        ks = np.arange(-search, search + 1)
        sc = np.where(((ks >= k_lo) & (ks <= k_hi))[None], sc, np.nan)
        sel, kxy = [], []
        for i, f in enumerate(todo):
            if not np.isfinite(sc[i]).any():
                continue
            j = int(np.nanargmax(sc[i]))
            kx, ky = int(ks[j]), int(dys[i, j])
            if not (0 <= xa + kx and xb + kx <= w and 0 <= ra + ky and rb + ky <= hc):
                continue
            sel.append(i)
            kxy.append((kx, ky))
        if sel:
            wins = np.stack([crops[i, ra + ky - a0:rb + ky - a0, xa + kx - s0:xb + kx - s0]
                             for i, (kx, ky) in zip(sel, kxy)])
            reg = texture_shift_stack(pref, prepare_texture_stack(wins, valid))
            for i, (kx, ky), (ry, rx, q) in zip(sel, kxy, reg):
                f = todo[i]
                if abs(rx) > 2 or abs(ry) > 2 or (hidden[f] and not q >= min_quality):
                    continue
                dx, dy = kx + rx, ky + ry
                u = (dx + dy * ch.slope) * ch.cos_tilt
                if not (min(0.0, d_hint) - 1.5 <= u <= max(0.0, d_hint) + 1.5):
                    u = np.nan     # the material only moves between 0 and the unit slip
                u_px[f] = u
    return _profile_frame(times, frames, u_px, hidden, xc, pixel_size_m)


def _profile_frame(times, frames, u_px: dict, hidden, xc: float, pixel_size_m: float) -> pd.DataFrame:
    """The table of :func:`slip_profile` (t_s, x_m, ux_m, frame, in_zone), built column by
    column (the same values and dtypes as from its rows)."""
    frames = np.asarray(frames, int)
    ux = np.array([u_px[int(f)] for f in frames], float)
    return pd.DataFrame({"t_s": np.asarray(times)[frames],
                         "x_m": np.full(frames.size, xc * pixel_size_m),
                         "ux_m": ux * pixel_size_m,
                         "frame": frames.astype(np.int64),
                         "in_zone": np.asarray(hidden, bool)[frames]})
