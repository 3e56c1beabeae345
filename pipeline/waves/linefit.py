"""The robust straight-line fit x(t) of a track's positions, with an honest standard error.

The soft-L1 minimum is found by damped Newton steps (a 2 x 2 closed form), the
minimum ``scipy.optimize.least_squares(loss="soft_l1")`` converges to, hand-written
because it runs for every candidate track (tests/pipeline/waves/test_linefit.py
compares the two).
"""
from __future__ import annotations

import functools
import math

import numpy as np
from scipy.special import stdtrit

from .._stats import mad
from .types import LineFit

__all__ = ["fit_line"]


@functools.lru_cache(maxsize=None)
def _t_corr(dof: int) -> float:
    """Student's t 97.5 % quantile over the normal one.

    ``scipy.special.stdtrit`` equals ``scipy.stats.t.ppf`` (bit-identical for
    1-2000 degrees of freedom) without importing scipy.stats (slow to import).
    """
    return float(stdtrit(dof, 0.975) / 1.959964)


def _soft_l1_line(tt: np.ndarray, x: np.ndarray, a: float, v: float, scale: float,
                  max_iter: int = 60) -> tuple[float, float]:
    """Minimise sum(sqrt(1 + r^2 / scale^2)), r = a + v tt - x (soft-L1 / pseudo-Huber).

    The loss is strictly convex, so the minimum is unique: damped Newton steps (closed
    form 2 x 2) from the least-squares start converge to it in a few iterations. It is
    the same minimum ``scipy.optimize.least_squares(loss="soft_l1", f_scale=scale)``
    converges to (to its tolerance), at a fraction of the cost.
    """
    inv = 1.0 / (scale * scale)
    r = a + v * tt - x
    s = np.sqrt(1.0 + r * r * inv)
    f = float(s.sum())
    span = float(np.max(np.abs(tt))) or 1.0
    for _ in range(max_iter):
        q = 1.0 / s                               # d(loss)/dr / r
        rq = r * q
        g0, g1 = float(rq.sum()), float(rq @ tt)
        h = q * q * q                             # d2(loss)/dr2
        ht = h * tt
        h00, h01, h11 = float(h.sum()), float(ht.sum()), float(ht @ tt)
        det = h00 * h11 - h01 * h01
        if not det > 0:
            break
        da = -(h11 * g0 - h01 * g1) / det
        dv = -(h00 * g1 - h01 * g0) / det
        step = 1.0
        while True:
            rn = r + step * (da + dv * tt)
            sn = np.sqrt(1.0 + rn * rn * inv)
            fn = float(sn.sum())
            if fn <= f or step < 1e-8:
                break
            step *= 0.5
        if fn > f:
            break
        a, v = a + step * da, v + step * dv
        r, s, f = rn, sn, fn
        if abs(step * da) + abs(step * dv) * span <= 1e-11 * scale:
            break
    return a, v


def fit_line(t: np.ndarray, x: np.ndarray, *, point_floor_px: float = 0.15) -> LineFit | None:
    """Robust (soft-L1) fit of x(t) = x0 + v (t - t_ref), with an honest standard error.

    The standard error uses the robust residual scale (at least ``point_floor_px``,
    the quantisation floor of a sub-pixel edge) and is inflated by
    ``(1 + rho) / (1 - rho)`` for a lag-1 autocorrelation ``rho`` of the residuals.

    Parameters
    ----------
    t, x : ndarray (n,)
        Times (s) and positions (px); non-finite pairs are left out.
    point_floor_px : float
        Smallest residual scale (px) the error is computed with.

    Returns
    -------
    LineFit or None
        None with fewer than 3 points or no time span.

    Examples
    --------
    >>> t = np.arange(10) * 1e-3
    >>> f = fit_line(t, 5.0 + 2000.0 * t)
    >>> round(f.v, 6), f.n
    (2000.0, 10)
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    ok = np.isfinite(t + x)
    if not ok.all():
        t, x = t[ok], x[ok]
    if t.size < 3:
        return None
    if not float(t.max()) - float(t.min()) > 0:
        return None
    t_ref = float(t.mean())
    tt = t - t_ref
    # least-squares start (closed form of np.polyfit(tt, x, 1))
    tc = tt - tt.mean()
    stt = float(tc @ tc)
    v0 = float(tc @ x) / stt
    a0 = float(x.mean()) - v0 * float(tt.mean())
    r0 = x - (a0 + v0 * tt)
    scale = max(float(mad(r0)), point_floor_px)
    a, v = _soft_l1_line(tt, x, a0, v0, scale)
    r = x - (a + v * tt)
    s = max(float(mad(r)), point_floor_px)
    # robust scale can under-state with few points: use the larger of MAD and a trimmed rms
    if r.size >= 4:
        q = np.sort(np.abs(r))[: max(3, int(0.9 * r.size))]
        s = max(s, math.sqrt(float(q @ q) / q.size))
    rho = 0.0
    if r.size >= 6:
        rr = r - r.mean()
        den = float(rr @ rr)
        rho = float(rr[1:] @ rr[:-1]) / den if den > 0 else 0.0
    infl = (1 + rho) / (1 - rho) if rho > 0 else 1.0
    infl = min(infl, float(r.size))
    dof = max(r.size - 2, 1)
    dof_corr = math.sqrt(r.size / dof)
    # few points: the residual scale is itself uncertain; widen to Student's t
    se = s * dof_corr * _t_corr(dof) * math.sqrt(infl / stt)
    return LineFit(float(v), float(a), t_ref, float(se), int(r.size), float(s), rho)

