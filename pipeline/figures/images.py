"""Images reduced to about a figure's own pixels, block by block.

A full-length space–time diagram is never copied at full size: it is read a
block of rows at a time and reduced by bins (the minimum by default, so that
the dark bands and particle traces stay visible).
"""
from __future__ import annotations

import numpy as np

__all__ = ["MAX_IMAGE_ROWS", "decimate_image", "decimate_rows", "bin_mean"]

#: space-time images are drawn with at most this many time rows (by default)
MAX_IMAGE_ROWS = 1000


def decimate_image(img, max_rows: int | None = MAX_IMAGE_ROWS, max_cols: int | None = None,
                   reduce=np.minimum, block_bytes: int = 1 << 22) -> np.ndarray:
    """Bin an image (rows: time, columns: x) by the smallest integer factors giving at
    most ``max_rows`` rows and ``max_cols`` columns, keeping per bin the ``reduce``
    (default the minimum: the dark bands and particle traces of intensity diagrams
    stay visible); float32.

    The image is read block by block (about ``block_bytes`` of float32 at a
    time), so a full-length diagram of any dtype (float16, float32...) is never
    copied at full size. The last bin of each axis may be partial.

    Examples
    --------
    >>> a = np.arange(20.0).reshape(10, 2)
    >>> decimate_image(a, 4, 1)[:, 0]
    array([ 0.,  6., 12., 18.], dtype=float32)
    """
    a = img if hasattr(img, "shape") and hasattr(img, "__getitem__") else np.asarray(img)
    n, n_x = a.shape[0], (a.shape[1] if len(a.shape) > 1 else 1)
    kr = -(-n // max_rows) if (max_rows and n > max_rows) else 1
    kc = -(-n_x // max_cols) if (max_cols and len(a.shape) > 1 and n_x > max_cols) else 1
    if kr == 1 and kc == 1:
        return np.asarray(a, np.float32)
    nb = -(-n // kr)
    nbc = -(-n_x // kc)
    out = np.empty((nb, nbc) + tuple(a.shape[2:]), np.float32)
    # whole bins per block, at least one
    per_block = max(1, block_bytes // max(1, 4 * kr * n_x))
    for j0 in range(0, nb, per_block):
        j1 = min(nb, j0 + per_block)
        block = np.asarray(a[j0 * kr:min(n, j1 * kr)], np.float32)
        rows = _reduce_axis(block, kr, 0, reduce)
        out[j0:j1] = _reduce_axis(rows, kc, 1, reduce)
    return out


def _reduce_axis(a: np.ndarray, k: int, axis: int, reduce) -> np.ndarray:
    """``reduce`` over consecutive groups of ``k`` along ``axis`` (the last group may be partial)."""
    if k <= 1:
        return a
    n = a.shape[axis]
    full = (n // k) * k
    a = np.moveaxis(a, axis, 0)
    parts = []
    if full:
        parts.append(reduce.reduce(a[:full].reshape((full // k, k) + a.shape[1:]), axis=1))
    if full < n:
        parts.append(reduce.reduce(a[full:], axis=0, keepdims=True))
    return np.moveaxis(np.concatenate(parts, axis=0) if len(parts) > 1 else parts[0], 0, axis)


def decimate_rows(img, max_rows: int = MAX_IMAGE_ROWS, reduce=np.minimum) -> np.ndarray:
    """Bin the rows (time) of an image by the smallest integer factor giving at most
    ``max_rows`` rows, keeping per bin the ``reduce`` (default the minimum: the dark
    bands of intensity diagrams stay visible); float32. See :func:`decimate_image`.

    Examples
    --------
    >>> a = np.arange(10.0)[:, None] * np.ones((1, 2))
    >>> decimate_rows(a, 4)[:, 0]
    array([0., 3., 6., 9.], dtype=float32)
    """
    return decimate_image(img, max_rows, None, reduce=reduce)


def bin_mean(img: np.ndarray, k: int) -> np.ndarray:
    """Mean over k x k blocks (float32); the last partial row/column of blocks is dropped.

    Examples
    --------
    >>> bin_mean(np.arange(16.0).reshape(4, 4), 2)
    array([[ 2.5,  4.5],
           [10.5, 12.5]], dtype=float32)
    """
    if k <= 1:
        return np.asarray(img, np.float32)
    h, w = (img.shape[0] // k) * k, (img.shape[1] // k) * k
    return np.asarray(img[:h, :w], np.float32).reshape(h // k, k, w // k, k).mean(axis=(1, 3))
