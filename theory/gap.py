r"""Normal opening (the gap) of the detached zone: the non-interpenetration condition.

**Sign convention** (derived in ``docs/theory.md`` §10a). The paper's SIE,
written for a Fourier mode of the interface displacement, is exactly the
plane-strain traction–displacement relation of an elastic half-space occupying
``z < 0`` with the usual tensor signs: ``σ = σ_zz`` (**tension positive**),
``τ = σ_xz`` and ``u_z`` the displacement along ``+z``, i.e. **towards the
indenter** (the paper's text puts the polymer in ``z > 0``; its equations
put it below the interface). The opening is therefore

.. math::  g(p) = -u_z(p) \ge 0 \quad\text{(open)}, \qquad g < 0: \text{overlap with the indenter.}

At ν = 0.5, ``g/Δx = (σ_r/G) atanh(a√(1−p²)/√(1+a²)) / (2π|V0/c|)``: a remote
tension opens the zone (like a crack), a compression closes it.

**Exact opening.** With ``(1 + a²p²)χ = 2i cosh(πω) w(p)(β0 + β1 p)``
(:mod:`theory.existence`) and ``U_j(p) = ∫_{−1}^p w(t) t^j/(1 + a²t²) dt``,

.. math::  \frac{g}{\Delta x} = -\frac{2a\cosh\pi\omega}{\pi|V_0/c|}\,
           \mathrm{Im}\left[\beta_0 U_0(p) + \beta_1 U_1(p)\right].

``U_j`` are computed here by Gauss–Legendre quadrature in ``u = 2 atanh t``
on sub-intervals refined until each is at least 2.4 half-lengths away from the
nearest complex singularity of the integrand (``u = ±i(π − α)``, and
``±iπ``), which makes every panel converge like ``ρ^{−2n}``, ρ >= 5 (n chosen for 1e-15)
for any ``|V0/c| < 1``; the panels grade geometrically towards ``u = 0`` when
the poles approach the axis (``|V0/c| → 1``), so the cost grows only like
``log(1/(1 − |V0/c|))``.

**Tip zones.** For ν < 0.5 the opening oscillates in sign infinitely often as
``|p| → 1`` (the Comninou contact zones of an interface crack). As for the
slip condition, ``g ≥ 0`` is checked pointwise on ``|p| ≤ 1 − δ`` and, in the
tip zones, the coefficient of the leading term ``g ∝ Re[C (1∓p)^{1/2∓iω}]`` with
its phase frozen at ``1 − |p| = δ`` must be ``≥ 0``.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .params import elastic_constants

__all__ = ["OPENING_SIGN", "check_points", "opening_basis", "edge_rows", "opening_from_basis",
           "opening_slope", "refined_minimum"]

#: The opening is ``g = OPENING_SIGN * u_z``: ``u_z`` points towards the indenter.
OPENING_SIGN = -1.0

_N_INT = 160  # check intervals, uniform in u on [−U_δ, U_δ] (g varies on scales ≳ 1 in u)
_RHO_HALF = 2.4  # panel half-length <= distance to the nearest pole / 2.4  =>  ρ >= 5
_CHUNK = 256  # |V0/c| values per quadrature batch (bounded memory)
_U_TAIL = 40.0  # beyond, tanh(u/2) = −1 to double precision and the integral is analytic


@lru_cache(maxsize=32)
def check_points(tip_zone: float) -> np.ndarray:
    """The points ``p`` (in ``|p| ≤ 1 − δ``, uniform in ``u = 2 atanh p``, including 0) where g is checked.

    Examples
    --------
    >>> p = check_points(0.01)
    >>> bool(abs(p[0] + 0.99) < 1e-12 and abs(p[-1] - 0.99) < 1e-12 and 0.0 in p)
    True
    """
    u_d = 2.0 * math.atanh(1.0 - tip_zone)
    p = np.tanh(np.linspace(-u_d, u_d, _N_INT + 1) / 2.0)
    p[_N_INT // 2] = 0.0
    p.setflags(write=False)
    return p


@lru_cache(maxsize=256)
def _panels(tip_zone: float, strip: float):
    """GL nodes and weights, and the owner (check interval; 0 = left tail) of each node.

    Each panel is refined until the nearest pole of the integrand is at least
    2.4 half-lengths away (Bernstein ellipse ρ >= 5), then gets the number of
    Gauss–Legendre nodes that makes ρ^{−2n} <= 1e-15.
    """
    u_d = 2.0 * math.atanh(1.0 - tip_zone)
    edges = np.concatenate([[-_U_TAIL], np.linspace(-u_d, u_d, _N_INT + 1)])
    lo, hi, own = edges[:-1], edges[1:], np.arange(len(edges) - 1)

    def distance(lo, hi):
        # poles at Re u = 0, Im u = ±strip (those of 1/(1 + a²t²)) and at Im u = ±π (of sech)
        near = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
        return np.minimum(np.hypot(near, strip), math.pi)

    for _ in range(200):
        bad = 0.5 * (hi - lo) > distance(lo, hi) / _RHO_HALF
        if not bad.any():
            break
        # split at 0 when the interval straddles it (the grading then proceeds towards 0)
        mid = np.where((lo < 0) & (hi > 0), 0.0, 0.5 * (lo + hi))
        lo = np.concatenate([lo[~bad], lo[bad], mid[bad]])
        hi = np.concatenate([hi[~bad], mid[bad], hi[bad]])
        own = np.concatenate([own[~bad], own[bad], own[bad]])
        order = np.argsort(lo, kind="stable")
        lo, hi, own = lo[order], hi[order], own[order]
    r = distance(lo, hi) / (0.5 * (hi - lo))
    n_gl = np.clip(np.ceil(17.3 / np.log(r + np.sqrt(1.0 + r * r))), 3, 12).astype(int)
    us, ws = [], []
    for lo_k, hi_k, n in zip(lo, hi, n_gl):
        x, w = _leggauss(int(n))
        us.append(0.5 * (lo_k + hi_k) + 0.5 * (hi_k - lo_k) * x)
        ws.append(0.5 * (hi_k - lo_k) * w)
    return np.concatenate(us), np.concatenate(ws), np.repeat(own, n_gl), len(edges) - 1


@lru_cache(maxsize=16)
def _leggauss(n):
    return np.polynomial.legendre.leggauss(n)


@lru_cache(maxsize=256)
def _weights(tip_zone: float, strip: float, nu: float):
    """For a panel set: t², the four real weight rows (Re/Im of the j = 0, 1 integrands), run starts."""
    u, wt, own, n_own = _panels(tip_zone, strip)
    om = elastic_constants(nu)[3]
    t = np.tanh(0.5 * u)
    base = wt * np.exp(1j * om * u) / (2.0 * np.cosh(0.5 * u))
    rows = np.stack([base.real, base.imag, (base * t).real, (base * t).imag])
    starts = np.flatnonzero(np.r_[True, own[1:] != own[:-1]])
    return t * t, rows, starts, n_own


def opening_basis(abs_v0_over_c, nu: float, tip_zone: float):
    """``U_0, U_1`` (complex, shape ``(n_s, n_checks)``) at :func:`check_points` for each ``|V0/c|``.

    ``U_j(p) = ∫_{−1}^p w(t) t^j/(1 + a²t²) dt``, ``w = (1−t)^ξ(1+t)^ζ``; vectorised
    over ``|V0/c|`` (batches of similar values share the finest panel set they need).

    Examples
    --------
    >>> u0, u1 = opening_basis(np.array([0.1]), 0.5, 0.01)   # ν = 0.5: U_0 is real
    >>> bool(np.max(np.abs(u0.imag)) < 1e-14)
    True
    """
    s = np.atleast_1d(np.asarray(abs_v0_over_c, dtype=float))
    order = np.argsort(s)
    u0 = np.empty((len(s), _N_INT + 1), dtype=complex)
    u1 = np.empty_like(u0)
    for i in range(0, len(s), _CHUNK):
        sel = order[i:i + _CHUNK]
        u0[sel], u1[sel] = _basis_chunk(s[sel], float(nu), float(tip_zone))
    return u0, u1


def _basis_chunk(s, nu, tip_zone):
    om = elastic_constants(nu)[3]
    strip = math.pi * (1.0 - float(np.max(s)))
    # round the strip down to a power of 2^(1/4) so that batches share cached panel sets
    strip = 2.0 ** (math.floor(4 * math.log2(strip)) / 4)
    t2, rows, starts, n_own = _weights(tip_zone, strip, nu)
    a2 = np.tan(0.5 * math.pi * s) ** 2
    inv = 1.0 / (1.0 + a2[:, None] * t2[None, :])  # (n_s, n_nodes)
    per = np.add.reduceat(inv[:, None, :] * rows[None, :, :], starts, axis=2)  # (n_s, 4, n_own)
    u0 = per[:, 0] + 1j * per[:, 1]
    u1 = per[:, 2] + 1j * per[:, 3]
    # analytic tail u < −40: h(−1) = (−1)^j/(1 + a²), 1/(2cosh(u/2)) = e^{u/2}
    tail = np.exp(complex(0.5, om) * -_U_TAIL) / complex(0.5, om) / (1.0 + a2)
    u0[:, 0] += tail
    u1[:, 0] -= tail
    return np.cumsum(u0, axis=1), np.cumsum(u1, axis=1)


def edge_rows(nu: float, tip_zone: float):
    """Complex factors ``e_+, e_−`` of the frozen leading opening terms at ``p = ±1``.

    The leading term of ``g`` at ``p = +1`` has the sign of
    ``Im[e_+ (β0 + β1)]`` and at ``p = −1`` of ``Im[e_− (β0 − β1)]`` (phase frozen
    at ``1 − |p| = δ``); both must be ``≥ 0``.

    Examples
    --------
    >>> ep, em = edge_rows(0.5, 0.01)     # ν = 0.5: e_± = ±2 (real)
    >>> complex(ep), complex(em)
    ((2+0j), (-2+0j))
    """
    om = elastic_constants(nu)[3]
    d = float(tip_zone)
    # g ≈ −(a/(π s)) Re[2i cosh(πω) 2^{iω} (β0+β1) δ^{1/2−iω} / (√2 (1+a²)(1/2 − iω))] at p = 1 − δ,
    # and −Re[i z] = Im z; likewise at p = −1 + δ with ω → −ω and the opposite overall sign
    ep = (2.0 ** complex(0, om)) * d ** complex(0, -om) / complex(0.5, -om)
    em = -(2.0 ** complex(0, -om)) * d ** complex(0, om) / complex(0.5, om)
    return ep, em


def opening_from_basis(beta0, beta1, u0, u1, abs_v0_over_c, nu: float):
    """``g/Δx`` at the check points from ``β`` (shape ``(n_s,)``) and the basis (``(n_s, n_checks)``).
    """
    s = np.atleast_1d(np.asarray(abs_v0_over_c, dtype=float))
    om = elastic_constants(nu)[3]
    a = np.tan(0.5 * math.pi * s)
    fac = -2.0 * a * math.cosh(math.pi * om) / (math.pi * s)
    val = np.asarray(beta0)[:, None] * u0 + np.asarray(beta1)[:, None] * u1
    return fac[:, None] * val.imag


def opening_slope(beta0, beta1, abs_v0_over_c, nu: float, tip_zone: float):
    """``d(g/Δx)/du`` at :func:`check_points` (closed form: ``dg/dp = (a/(π|V0/c|)) Φ``, ``u = 2 atanh p``).
    """
    s = np.atleast_1d(np.asarray(abs_v0_over_c, dtype=float))
    om = elastic_constants(nu)[3]
    p = check_points(float(tip_zone))
    u = 2.0 * np.arctanh(p)
    a = np.tan(0.5 * math.pi * s)[:, None]
    z = 2j * math.cosh(math.pi * om) * np.exp(1j * om * u) * (np.asarray(beta0)[:, None]
                                                              + np.asarray(beta1)[:, None] * p)
    return (a / (math.pi * s[:, None])) * z.real * np.sqrt((1 - p) * (1 + p)) / (2.0 * (1.0 + a * a * p * p))


def refined_minimum(g, dg=None, tip_zone=None):
    """Minimum of each row of ``g`` (values at :func:`check_points`, uniform in u), refined between them.

    With the slopes ``dg = dg/du`` (:func:`opening_slope`) and ``tip_zone`` (the
    check points' δ) the minimum of the cubic Hermite interpolant on the interval next to the smallest sample
    (error O(Δu⁴)); without, the vertex of the parabola through the smallest
    interior sample and its neighbours. Never above the smallest sample.
    """
    g = np.atleast_2d(g)
    n, m = g.shape
    r = np.arange(n)
    k = np.argmin(g, axis=1)
    if dg is None or tip_zone is None:
        kk = np.clip(k, 1, m - 2)
        gm, g0, gp = g[r, kk - 1], g[r, kk], g[r, kk + 1]
        curv = gp - 2.0 * g0 + gm
        with np.errstate(divide="ignore", invalid="ignore"):
            vertex = np.where(curv > 0, g0 - (gp - gm) ** 2 / (8.0 * curv), g0)
        return np.minimum(np.min(g, axis=1), vertex)
    dg = np.atleast_2d(dg)
    h = 4.0 * math.atanh(1.0 - tip_zone) / (m - 1)  # spacing of the check points in u
    # the interval on the downhill side of the smallest sample
    left = np.clip(np.where(dg[r, k] > 0, k - 1, k), 0, m - 2)
    f0, f1, d0, d1 = g[r, left], g[r, left + 1], dg[r, left] * h, dg[r, left + 1] * h
    # cubic on x in [0, 1]: f0 + d0 x + c2 x² + c3 x³
    c2 = 3.0 * (f1 - f0) - 2.0 * d0 - d1
    c3 = d0 + d1 - 2.0 * (f1 - f0)
    best = np.minimum(f0, f1)
    qa, qb, qc = 3.0 * c3, 2.0 * c2, d0
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(np.maximum(qb * qb - 4.0 * qa * qc, 0.0))
        lin = -qc / qb
        for x in ((-qb + disc) / (2.0 * qa), (-qb - disc) / (2.0 * qa), lin):
            x = np.where(np.isfinite(x) & (x > 0) & (x < 1), x, 0.0)
            best = np.minimum(best, f0 + x * (d0 + x * (c2 + x * c3)))
    return np.minimum(np.min(g, axis=1), best)
