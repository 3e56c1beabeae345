"""Smooth level surfaces of an image: robust low-order polynomials in x and y.

The mask model (:func:`pipeline.masks.build_mask_model`) describes the
illumination by two such surfaces fitted to the temporal median frame: the
contact level ``C(x, y)`` and the background level ``B(x, y)``.
"""
from __future__ import annotations

import numpy as np

from ._stats import mad, median_1d

__all__ = ["fit_surface"]


def _poly_basis(x: np.ndarray, y: np.ndarray, deg_x: int, deg_y: int) -> np.ndarray:
    cols = [x ** i * y ** j for i in range(deg_x + 1) for j in range(deg_y + 1)]
    return np.stack(cols, axis=-1)


def fit_surface(img: np.ndarray, select: np.ndarray, *, deg_x: int = 4, deg_y: int = 2,
                max_points: int = 12000) -> np.ndarray | None:
    """Robust least-squares polynomial surface through the selected pixels of an image.

    A polynomial of degree ``deg_x`` in x and ``deg_y`` in y (coordinates scaled to
    [-1, 1]) is fitted to at most ``max_points`` of the selected pixels (a fixed
    random subset), three times, each time without the points beyond 3 robust
    sigmas of the last fit (texture, dirt).

    Parameters
    ----------
    img : ndarray (h, w)
    select : ndarray (h, w) of bool
    deg_x, deg_y : int
    max_points : int

    Returns
    -------
    ndarray (h, w) of float32, or None
        The surface on the whole pixel grid; None for fewer than 50 selected pixels.

    Examples
    --------
    >>> import numpy as np
    >>> y, x = np.mgrid[0:40, 0:60]
    >>> img = 100 + 0.5 * x + 0.02 * y ** 2; img[5, 5] = 1e4     # one outlier
    >>> s = fit_surface(img, np.ones(img.shape, bool), deg_x=1, deg_y=2)
    >>> float(np.abs(s - (100 + 0.5 * x + 0.02 * y ** 2)).max()) < 1e-3
    True
    """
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
    for _ in range(3):  # reject texture / dirt outliers (3 MAD) and refit
        # normal equations with einsum: a 15 x 15 solve, no multi-threaded BLAS call
        Ak = A[ok]
        ata = np.einsum("ni,nj->ij", Ak, Ak) + 1e-9 * np.eye(A.shape[1])
        coef = np.linalg.solve(ata, np.einsum("ni,n->i", Ak, z[ok]))
        r = z - A @ coef
        sigma = mad(r[ok]) + 1e-3 * abs(float(median_1d(z))) + 1e-9
        ok = np.abs(r) < 3 * sigma
        if ok.sum() < A.shape[1] * 3:
            break
    return _eval_surface(coef, h, w, deg_x, deg_y)


def _eval_surface(coef: np.ndarray, h: int, w: int, deg_x: int, deg_y: int) -> np.ndarray:
    """The polynomial surface on the (h, w) pixel grid, as float32.

    ``sum_ij c_ij x^i y^j = sum_j y^j P_j(x)``: a sum of deg_y + 1 outer products of
    a column and a row (the (h, w, terms) basis is never formed).
    """
    xg = 2.0 * np.arange(w) / max(w - 1, 1) - 1.0
    yg = 2.0 * np.arange(h) / max(h - 1, 1) - 1.0
    c = np.asarray(coef, float).reshape(deg_x + 1, deg_y + 1)      # basis order: i outer, j inner
    px = np.stack([xg ** i for i in range(deg_x + 1)])              # (deg_x + 1, w)
    rows = c.T @ px                                                  # (deg_y + 1, w): P_j(x)
    out = np.multiply.outer(yg ** 0, rows[0])
    for j in range(1, deg_y + 1):
        out += np.multiply.outer(yg ** j, rows[j])
    return out.astype(np.float32)
