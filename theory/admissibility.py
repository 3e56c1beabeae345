r"""Admissibility of detachment waves: where u̇_x/V0 >= 0 (and the zone is open) holds.

A wave is physically admissible when every point of the detached zone moves
along the imposed sliding velocity, ``u̇_x / V0 >= 0`` (the paper's Eq. slipBC).
With ``u̇_x = c (1 + a² p²) Ψ(p)`` the exact solution of the singular integral
equations gives, for every Poisson ratio ν (derivation in ``docs/theory.md``, sections 3 and 9)

.. math::

    \frac{\dot u_x}{c} = \frac{2\cosh(\pi\omega)}{\sqrt{1-p^2}}
        \,\mathrm{Re}\!\left[e^{i\omega L(p)}\,(\beta_0 + \beta_1 p)\right],
    \qquad L(p) = \ln\frac{1+p}{1-p},

with two complex constants ``β0, β1`` that are linear in ``V0/c``, ``τ_r/G``,
``σ_r/G`` at fixed ``a = tan(α/2)``:

.. math::

    \beta_1 = \tfrac{\sqrt{1+a^2}}{2}\left[A_0\cosh\omega\alpha
              + i\,\tfrac{V_0}{c}\sinh\omega\alpha\right],\quad
    \beta_0 = \tfrac{\sqrt{1+a^2}}{2}\left[\tfrac{V_0}{ac}\cosh\omega\alpha
              - i A_0 \tfrac{\sinh\omega\alpha}{a}\right],

    A_0 = \frac{-\tau_r/G + i\sigma_r/G - 2 i k_2 V_0/c}{2k_1}.

**Incompressible case (ν = 0.5, ω = 0).** ``Re[β0 + β1 p]`` is linear in ``p``,
so the condition only has to hold at ``p = ±1`` and reduces to
``tan(x)/x <= 4G/(π τ_r)``, ``x = π|V0/c|/2``. The paper prints ``>=``
(Eq. incomp_bifDig); that contradicts its own Ψ and the description of
Fig. bifDig (erratum, see ``docs/theory.md``).

**Compressible case (ν < 0.5): the tip-zone rule.** ``e^{iωL(p)}`` rotates
infinitely often as ``p → ±1`` (the oscillatory interface-crack singularity),
so ``u̇_x`` changes sign infinitely often in a tiny zone at each edge (first
sign change near ``1 − |p| ≈ 2 exp(−π/(2ω))``, i.e. 1e-9 of the zone at
ν = 0.35). Strictly, no wave would then be admissible, which is an artefact of
linear elasticity (as for Comninou contact zones at interface cracks). We judge
admissibility as follows:

* in the interior ``|p| <= 1 − δ`` the sign of ``u̇_x/V0`` is checked
  directly (on a fixed grid clustered towards the edges, plus ``±(1 − δ)``);
* in each tip zone ``1 − δ < |p| < 1`` the oscillating factor is frozen at its
  value at ``|p| = 1 − δ``: the *coefficient of the leading singular term*,
  ``Re[e^{±iωL(1−δ)} (β0 ± β1)]``, must have the sign of ``V0/c``. This is the
  sign of the edge's mode-II-like stress intensity measured with the
  reference length ``r* ≈ δ Δx/2`` (see :mod:`theory.sif`).

The default ``δ = TIP_ZONE = 1e-2`` (tip zones of 1 % of the half-width, i.e.
``r* ≈ 0.005 Δx``). The rule is continuous in ν and at ν = 0.5 it *is* the
exact closed-interval condition (ω = 0 makes the frozen phase irrelevant), so
the ν = 0.5 boundary is recovered exactly for any δ.

**Margin.** :func:`margin` is ``max_abs_v0_over_c(τ_r; branch of V0/c) − |V0/c|``:
positive inside the existence domain, zero on its boundary, negative outside
(it is ``−|V0/c|`` where no wave exists). ``max_abs_v0_over_c`` is the end of
the admissible interval of ``|V0/c|`` that starts at ``|V0/c| → 0``.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from ._validate import (CONDITIONS, check_branch, check_condition, check_finite, check_nu, check_tip_zone,
                        check_v0_over_c)
from . import gap as _gap
from .coefficients import betas, constants

__all__ = [
    "TIP_ZONE",
    "CONDITIONS",
    "DEFAULT_CONDITION",
    "is_admissible",
    "tau_range",
    "max_abs_v0_over_c",
    "v0_over_c_interval",
    "tau_max_over_g",
    "margin",
    "boundary",
    "admissibility_grid",
    "incompressible_max_abs_v0_over_c",
]

#: Default relative size δ of the tip zones (in p, on each edge) excluded from
#: the pointwise sign check for ν < 0.5.
TIP_ZONE = 1e-2

_N_P = 801  # interior check points (Chebyshev-clustered towards the edges)
_S_MIN = 1e-6  # smallest |V0/c| used for the "c → ∞" end of the boundary
# rows may be this far below 0 (relative to their scale) and still pass: rounding only (~1e-16). At
# ν = 0.5, τ_r = 4G/π the slip row deviates from 0 by (π|V0/c|/2)²/3 = 8e-13 at |V0/c| = 1e-6,
# which must count as a failure for the boundary to close exactly at 4/π
_REL_TOL = 1e-14
_S_TOP = float(np.nextafter(1.0, 0.0))  # largest |V0/c| < 1
_N_S = 400  # coarse |V0/c| grid used to bracket the boundary
_N_EXACT = 64  # margin: up to this many distinct τ_r per branch are solved exactly
_N_CHEB, _N_PROBE = 33, 8  # otherwise: Chebyshev nodes of the interpolant, exact probes verifying it
_CHEB_TOL = 1e-7  # accepted interpolation error in |V0/c| (far below any measured uncertainty)

#: Default condition of the low-level functions: the paper's slip rule (see docs/theory.md §10a).
DEFAULT_CONDITION = "slip"


# --------------------------------------------------------------------------- #
# the admissibility check, vectorised
# --------------------------------------------------------------------------- #
@lru_cache(maxsize=64)
def _check_matrix(nu: float, tip_zone: float) -> np.ndarray:
    """M (N, 4) with Re[e^{iωL_clip(p)} (β0 + β1 p)] = M @ [Reβ0, Imβ0, Reβ1, Imβ1]."""
    _, _, _, om = constants(nu)
    edge = 1.0 - tip_zone
    p = edge * np.cos(np.linspace(0.0, np.pi, _N_P))  # includes ±(1 − δ)
    p = np.concatenate([[-1.0], p, [1.0]])
    lclip = np.log((1.0 + edge) / (1.0 - edge))
    with np.errstate(divide="ignore"):
        lp = np.log((1.0 + p) / (1.0 - p))
    lp = np.clip(lp, -lclip, lclip)  # phase frozen inside the tip zones
    c, s = np.cos(om * lp), np.sin(om * lp)
    m = np.stack([c, -s, p * c, -p * s], axis=1)
    m.setflags(write=False)
    return m


def _rows(b0, b1, s, sgn, nu, tip_zone, condition, refine=False):
    """Groups ``(rows (n, N), scale (n,))``: the condition holds iff every ``rows >= −_REL_TOL·scale``.

    Linear in (β0, β1). Slip rows: ``sign(V0/c)·Re[e^{iωL}(β0 + β1 p)]`` at the check
    points (phase frozen in the tip zones); gap rows: ``g/Δx`` at
    :func:`theory.gap.check_points`, and the two frozen leading opening terms;
    with ``refine`` also the interior minimum of g refined by a parabola
    through the smallest check value and its neighbours (not linear in β: the
    pointwise checks only).
    """
    groups = []
    if condition in ("slip", "both"):
        m = _check_matrix(nu, tip_zone)
        # elementwise in a fixed order, not BLAS: the same rounding whatever the batch size
        # (callers compare batched and one-by-one results exactly)
        q = (b0.real[:, None] * m[:, 0] + b0.imag[:, None] * m[:, 1]) + (b1.real[:, None] * m[:, 2]
                                                                          + b1.imag[:, None] * m[:, 3])
        groups.append((sgn[:, None] * q, np.abs(b0) + np.abs(b1)))
    if condition in ("gap", "both"):
        u0, u1 = _gap.opening_basis(s, nu, tip_zone)
        g = _gap.opening_from_basis(b0, b1, u0, u1, s, nu)
        fac = 2.0 * np.tan(0.5 * np.pi * s) * np.cosh(np.pi * constants(nu)[3]) / (np.pi * s)
        gs = fac * (np.abs(b0) * np.max(np.abs(u0), axis=1) + np.abs(b1) * np.max(np.abs(u1), axis=1))
        ep, em = _gap.edge_rows(nu, tip_zone)
        e = np.stack([np.imag(ep * (b0 + b1)), np.imag(em * (b0 - b1))], axis=1)
        groups += [(g, gs), (e, (np.abs(b0) + np.abs(b1)) * max(abs(ep), abs(em)))]
        if refine:
            dg = _gap.opening_slope(b0, b1, s, nu, tip_zone)
            groups.append((_gap.refined_minimum(g, dg, tip_zone)[:, None], gs))
    return groups


def _tau_interval_var(s, b, sig, nu, tip_zone, condition="slip"):
    """Admissible τ_r/G interval [lo, hi] at |V0/c| = s (array), branch b, σ_r/G = sig (scalar or like s).

    The check rows are linear in (V0/c, τ_r, σ_r) at fixed a, so the set of
    admissible τ_r is an intersection of half-lines: an interval.
    """
    s = np.asarray(s, float)
    sig = np.broadcast_to(np.asarray(sig, float), s.shape)
    sgn = np.full(s.shape, float(b))
    b0v, b1v = betas(b * s, 0.0, sig, nu)
    b0t, b1t = betas(b * s, 1.0, sig, nu)
    g_fixed = _rows(b0v, b1v, s, sgn, nu, tip_zone, condition)
    g_slope = _rows(b0t - b0v, b1t - b1v, s, sgn, nu, tip_zone, condition)
    fixed = np.concatenate([r for r, _ in g_fixed], axis=1)
    slope = np.concatenate([r for r, _ in g_slope], axis=1)
    tol = np.concatenate([_REL_TOL * (sf[:, None] + np.max(np.abs(rs), axis=1, keepdims=True)) + 0 * rs
                          for (_, sf), (rs, _) in zip(g_fixed, g_slope)], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = -(fixed + tol) / slope
    hi = np.min(np.where(slope < 0, ratio, np.inf), axis=1)
    lo = np.max(np.where(slope > 0, ratio, -np.inf), axis=1)
    dead = np.any((slope == 0) & (fixed < -tol), axis=1)
    return np.where(dead, np.inf, lo), np.where(dead, -np.inf, hi)


def tau_range(v0_over_c, nu: float = 0.5, sigma_r_over_g=0.0, *, tip_zone: float = TIP_ZONE,
              condition: str = DEFAULT_CONDITION):
    """Admissible interval of ``τ_r/G`` at a given signed ``V0/c``.

    Because ``u̇_x`` and the opening are linear in ``τ_r`` at fixed ``V0/c`` and
    ``σ_r``, the set of admissible ``τ_r/G`` is an interval (empty when
    ``lo > hi``). At ν = 0.5 the slip interval is ``|τ_r/G| <= 2|V0/c| / tan(π|V0/c|/2)``;
    ``condition`` as in :func:`is_admissible`.

    Returns
    -------
    lo, hi : ndarray (shape of ``v0_over_c``)

    Examples
    --------
    >>> lo, hi = tau_range(0.1)
    >>> bool(abs(hi - 0.2 / np.tan(np.pi * 0.05)) < 1e-9)
    True
    """
    v = check_v0_over_c(v0_over_c)
    nu = check_nu(nu)
    tip_zone = check_tip_zone(tip_zone)
    condition = check_condition(condition)
    sig = check_finite("sigma_r_over_g", sigma_r_over_g)
    shape = np.broadcast_shapes(v.shape, sig.shape)
    vb = np.broadcast_to(v, shape).ravel()
    sb = np.broadcast_to(sig, shape).ravel()
    lo = np.empty(vb.shape)
    hi = np.empty(vb.shape)
    for b in (1, -1):
        sel = np.sign(vb) == b
        if np.any(sel):
            lo[sel], hi[sel] = _tau_interval_var(np.abs(vb[sel]), b, sb[sel], nu, tip_zone, condition)
    return lo.reshape(shape), hi.reshape(shape)


def is_admissible(v0_over_c, tau_r_over_g, nu: float = 0.5, sigma_r_over_g=0.0, *,
                  tip_zone: float = TIP_ZONE, condition: str = DEFAULT_CONDITION):
    """Whether a wave with signed ``V0/c`` is admissible (tip-zone rule), by condition.

    Parameters
    ----------
    v0_over_c : float or array
        Signed V0/c; its sign is the branch (> 0: '+', < 0: '−').
    tau_r_over_g, sigma_r_over_g : float or array
        Remote stresses over G.
    nu : float
        Poisson ratio in [0, 0.5].
    tip_zone : float
        Relative size δ of the edge zones where only the leading singular
        coefficient is judged (irrelevant at ν = 0.5). See the module notes.
    condition : {"slip", "gap", "both"}
        ``"slip"``: ``u̇_x/V0 >= 0`` in the zone (the paper's rule, the default);
        ``"gap"``: the zone is open, ``g = −u_z >= 0`` (:mod:`theory.gap`);
        ``"both"``: both (the physically complete verdict, see :func:`classify`).

    Returns
    -------
    bool, or bool ndarray for array input (broadcast shape).

    Examples
    --------
    >>> is_admissible(0.1, 0.5), is_admissible(0.9, 0.5), is_admissible(-0.1, 1.3)
    (True, False, False)
    >>> is_admissible(-0.1, 0.5, 0.46, condition="gap")   # this pulse would overlap the indenter
    False
    """
    v = check_v0_over_c(v0_over_c)
    tau = check_finite("tau_r_over_g", tau_r_over_g)
    sig = check_finite("sigma_r_over_g", sigma_r_over_g)
    nu = check_nu(nu)
    tip_zone = check_tip_zone(tip_zone)
    condition = check_condition(condition)
    shape = np.broadcast_shapes(v.shape, tau.shape, sig.shape)
    ok = _admissible_pointwise(*(np.broadcast_to(x, shape).ravel() for x in (v, tau, sig)), nu, tip_zone,
                               condition)
    ok = ok.reshape(shape)
    return bool(ok) if ok.ndim == 0 else ok


def _admissible_pointwise(v, tau, sig, nu, tip_zone, condition="slip"):
    """Admissibility for equal-length arrays (no checks)."""
    b0, b1 = betas(v, tau, sig, nu)
    ok = np.ones(np.shape(v), dtype=bool)
    for r, scale in _rows(b0, b1, np.abs(v), np.sign(v), nu, tip_zone, condition, refine=True):
        ok &= np.all(r >= -_REL_TOL * scale[:, None], axis=1)
    return ok


@lru_cache(maxsize=64)
def _bracket_grid(b, sig, nu, tip_zone, condition):
    """The coarse |V0/c| grid of _s_interval and its admissible τ_r/G intervals.

    They do not depend on τ_r/G, so one computation serves every call with the
    same (branch, σ_r, ν, δ): the existence figure and the per-wave verdicts
    call _s_interval many times with these fixed.
    """
    # geometric below 1/N_S (measured waves have |V0/c| << 1), uniform above
    s_grid = np.concatenate([np.geomspace(_S_MIN, 1.0 / _N_S, 40)[:-1], np.linspace(0.0, 1.0, _N_S + 1)[1:-1],
                             [1.0 - _S_MIN]])
    lo, hi = _tau_interval_var(s_grid, b, sig, nu, tip_zone, condition)
    for a in (s_grid, lo, hi):
        a.setflags(write=False)
    return s_grid, lo, hi


def _s_interval(tau, b, sig, nu, tip_zone, condition="slip"):
    """Vectorised admissible interval [s1, s2] of |V0/c| for one branch.

    Brackets on a coarse |V0/c| grid, then bisects both ends. ``s1 = 0`` when the
    interval reaches ``|V0/c| → 0``; ``s1 = s2 = 0`` marks "no admissible |V0/c|".
    """
    tau = np.asarray(tau, float)
    s_grid, lo, hi = _bracket_grid(b, float(sig), float(nu), float(tip_zone), condition)
    ok = (lo[None, :] <= tau[:, None]) & (tau[:, None] <= hi[None, :])  # (n_tau, n_s)
    anyok = ok.any(axis=1)
    n = len(s_grid)
    first = np.where(anyok, ok.argmax(axis=1), 0)
    last = np.where(anyok, n - 1 - ok[:, ::-1].argmax(axis=1), 0)

    def bisect(s_good, s_bad, t, keep_good=False):
        for _ in range(40):
            s_m = np.minimum(0.5 * (s_good + s_bad), _S_TOP)
            good = _admissible_pointwise(b * s_m, t, np.full(t.shape, sig), nu, tip_zone, condition)
            s_good = np.where(good, s_m, s_good)
            s_bad = np.where(good, s_bad, s_m)
        # the last admissible point when the interval runs into |V0/c| -> 1 (the result must stay < 1)
        return s_good if keep_good else 0.5 * (s_good + s_bad)

    s2 = np.zeros(tau.shape)
    top = anyok & (last == n - 1)
    if np.any(top):
        s2[top] = bisect(np.full(top.sum(), s_grid[-1]), np.ones(top.sum()), tau[top], keep_good=True)
    sel = anyok & ~top
    if np.any(sel):
        s2[sel] = bisect(s_grid[last[sel]], s_grid[last[sel] + 1], tau[sel])
    s1 = np.zeros(tau.shape)
    sel = anyok & (first > 0)
    if np.any(sel):
        s1[sel] = bisect(s_grid[first[sel]], s_grid[first[sel] - 1], tau[sel])
    return s1, s2


def _s_interval_many(tau, b, sig, nu, tip_zone, condition):
    """_s_interval for many τ_r (samples of one wave): exact, or a verified Chebyshev interpolant."""
    uniq, inv = np.unique(tau, return_inverse=True)
    if len(uniq) <= _N_EXACT:
        return tuple(x[inv] for x in _s_interval(uniq, b, sig, nu, tip_zone, condition))
    t0, t1 = uniq[0], uniq[-1]
    k = np.arange(_N_CHEB)
    nodes = 0.5 * (t0 + t1) + 0.5 * (t1 - t0) * np.cos(np.pi * (k + 0.5) / _N_CHEB)
    probe = np.linspace(t0, t1, _N_PROBE + 2)[1:-1]
    s1, s2 = _s_interval(np.concatenate([nodes, probe]), b, sig, nu, tip_zone, condition)
    smooth = np.all(s1 == 0.0) and np.all(s2 > 0.0) and np.all(s2 < 1.0)
    if smooth:
        x = (nodes - 0.5 * (t0 + t1)) / (0.5 * (t1 - t0))
        fit = np.polynomial.chebyshev.Chebyshev.fit(x, s2[:_N_CHEB], _N_CHEB - 1, domain=[-1, 1])
        xp = (probe - 0.5 * (t0 + t1)) / (0.5 * (t1 - t0))
        if np.max(np.abs(fit(xp) - s2[_N_CHEB:])) < _CHEB_TOL:
            xu = (uniq - 0.5 * (t0 + t1)) / (0.5 * (t1 - t0))
            return np.zeros(len(tau)), np.clip(fit(xu), 0.0, 1.0)[inv]
    return tuple(x[inv] for x in _s_interval(uniq, b, sig, nu, tip_zone, condition))


def _max_abs_branch(tau, b, sig, nu, tip_zone, condition):
    return _s_interval(tau, b, sig, nu, tip_zone, condition)[1]


def v0_over_c_interval(tau_r_over_g, nu: float = 0.5, sigma_r_over_g: float = 0.0, *,
                       branch="+", tip_zone: float = TIP_ZONE, condition: str = DEFAULT_CONDITION):
    """Admissible interval ``[min, max]`` of ``|V0/c|`` for one branch at given ``τ_r/G``.

    At ν = 0.5 the interval is ``(0, max]`` (``min = 0``). For ν < 0.5 the
    largest admissible ``τ_r`` (the nose of the existence domain) is reached at
    a finite ``|V0/c|``, so just below the nose ``min > 0``: fast waves
    (``|V0/c| → 0``) are excluded there. ``min = max = 0`` where no wave exists.

    Returns
    -------
    s_min, s_max : ndarray (shape of ``tau_r_over_g``)

    Examples
    --------
    >>> s1, s2 = v0_over_c_interval(0.5)
    >>> float(s1), round(float(s2), 6)
    (0.0, 0.809252)
    """
    tau = check_finite("tau_r_over_g", tau_r_over_g)
    sig = float(check_finite("sigma_r_over_g", sigma_r_over_g))
    s1, s2 = _s_interval(tau.ravel(), check_branch(branch), sig, check_nu(nu), check_tip_zone(tip_zone),
                         check_condition(condition))
    return s1.reshape(tau.shape), s2.reshape(tau.shape)


def tau_max_over_g(v0_over_c, nu: float = 0.5, sigma_r_over_g=0.0, *, tip_zone: float = TIP_ZONE,
                   condition: str = DEFAULT_CONDITION):
    """The existence boundary as a function of signed ``V0/c``: largest admissible ``τ_r/G``.

    ν = 0.5: ``2|V0/c| / tan(π|V0/c|/2)`` (→ 4/π as ``|V0/c| → 0``). Returns
    ``-inf`` where no ``τ_r`` is admissible.

    Examples
    --------
    >>> bool(abs(tau_max_over_g(1e-6) - 4 / np.pi) < 1e-9)
    True
    """
    return tau_range(v0_over_c, nu, sigma_r_over_g, tip_zone=tip_zone, condition=condition)[1]


def max_abs_v0_over_c(tau_r_over_g, nu: float = 0.5, sigma_r_over_g: float = 0.0, *,
                      branch=None, tip_zone: float = TIP_ZONE, condition: str = DEFAULT_CONDITION):
    """Largest admissible ``|V0/c|`` (the existence boundary), 0.0 where no wave exists.

    The minimum wave speed is ``V0 / max_abs``. For ν < 0.5 near the nose of
    the existence domain there is also a smallest admissible ``|V0/c|``, see
    :func:`v0_over_c_interval`.

    Parameters
    ----------
    tau_r_over_g : float or array
        Remote shear stress over G (vectorised).
    nu : float
        Poisson ratio in [0, 0.5].
    sigma_r_over_g : float
        Remote normal stress over G (it matters only for ν < 0.5).
    branch : {None, '+', '-'}
        The branch; ``None`` (default) gives the smaller of the two bounds, the
        range of |V0/c| in which both branches exist. The branches are mirror
        images, ``max(+, σ_r) = max(−, −σ_r)``, so they coincide when
        ``σ_r = 0`` or ν = 0.5.
    tip_zone : float
        See :func:`is_admissible`.

    Returns
    -------
    float or ndarray (shape of ``tau_r_over_g``), in [0, 1].

    Examples
    --------
    >>> x = np.pi * max_abs_v0_over_c(0.5) / 2        # ν = 0.5: tan x / x = 4G/(π τ_r)
    >>> bool(abs(np.tan(x) / x - 4 / (np.pi * 0.5)) < 1e-9)
    True
    >>> max_abs_v0_over_c(2.0)                          # beyond τ_r/G = 4/π: no wave
    0.0
    """
    tau = check_finite("tau_r_over_g", tau_r_over_g)
    sig = float(check_finite("sigma_r_over_g", sigma_r_over_g))
    nu = check_nu(nu)
    tip_zone = check_tip_zone(tip_zone)
    condition = check_condition(condition)
    flat = tau.ravel()
    if branch is None:
        out = np.minimum(_max_abs_branch(flat, 1, sig, nu, tip_zone, condition),
                         _max_abs_branch(flat, -1, sig, nu, tip_zone, condition))
    else:
        out = _max_abs_branch(flat, check_branch(branch), sig, nu, tip_zone, condition)
    out = out.reshape(tau.shape)
    return float(out) if out.ndim == 0 else out


def margin(v0_over_c, tau_r_over_g, nu: float = 0.5, sigma_r_over_g: float = 0.0, *,
           tip_zone: float = TIP_ZONE, condition: str = DEFAULT_CONDITION):
    """Signed distance (in units of ``V0/c``) to the existence boundary along ``|V0/c|``.

    With ``[s_min, s_max]`` the admissible interval of ``|V0/c|`` of the wave's
    branch at this ``τ_r`` (:func:`v0_over_c_interval`), the margin is
    ``s_max − |V0/c|`` when ``s_min = 0`` (the usual case; always at ν = 0.5) and
    ``min(s_max − |V0/c|, |V0/c| − s_min)`` otherwise: positive inside the domain
    of existence, zero on its boundary, negative outside (the distance to the
    nearest end). Where no wave of that branch exists at this ``τ_r`` it is
    ``−|V0/c|``. Its sign agrees with :func:`is_admissible` away from the
    boundary. ``condition`` as in :func:`is_admissible`.

    Vectorised over ``v0_over_c`` and ``tau_r_over_g`` (broadcast). With more
    than 64 distinct ``τ_r`` per branch (Monte-Carlo samples of one wave) the
    interval ends are computed exactly at 33 Chebyshev nodes spanning the
    samples and interpolated; the interpolant is checked against 8 further
    exact values and used only if it agrees to 1e-7 (otherwise every value is
    computed exactly).

    Examples
    --------
    >>> margin(0.1, 0.5) > 0, margin(-0.9, 0.5) < 0
    (True, True)
    """
    v = check_v0_over_c(v0_over_c)
    tau = check_finite("tau_r_over_g", tau_r_over_g)
    sig = float(check_finite("sigma_r_over_g", sigma_r_over_g))
    nu = check_nu(nu)
    tip_zone = check_tip_zone(tip_zone)
    condition = check_condition(condition)
    shape = np.broadcast_shapes(v.shape, tau.shape)
    vb = np.broadcast_to(v, shape).ravel()
    tb = np.broadcast_to(tau, shape).ravel()
    out = np.empty(vb.shape)
    for b in (1, -1):
        sel = np.sign(vb) == b
        if np.any(sel):
            s = np.abs(vb[sel])
            s1, s2 = _s_interval_many(tb[sel], b, sig, nu, tip_zone, condition)
            m = np.where(s1 > 0, np.minimum(s2 - s, s - s1), s2 - s)
            out[sel] = np.where(s2 == 0.0, -s, m)
    out = out.reshape(shape)
    return float(out) if out.ndim == 0 else out


def boundary(tau_r_over_g=None, nu: float = 0.5, sigma_r_over_g: float = 0.0, *,
             tip_zone: float = TIP_ZONE, condition: str = DEFAULT_CONDITION):
    """The existence boundary of both branches as a table (one row per ``τ_r/G``).

    Parameters
    ----------
    tau_r_over_g : array, optional
        Default: 200 values from 0 to 1.3 (just beyond 4/π).
    condition : {"slip", "gap", "both"}
        Which boundary (see :func:`is_admissible`).

    Returns
    -------
    pandas.DataFrame
        ``tau_r_over_g``; ``v0_over_c_plus`` (= +max|V0/c| of the '+' branch)
        and ``v0_over_c_plus_inner`` (= +min|V0/c|, 0 unless near the nose for
        ν < 0.5); ``v0_over_c_minus`` (= −max|V0/c|) and
        ``v0_over_c_minus_inner``; ``c_min_over_v0_plus`` / ``_minus``: signed
        minimum wave speed over V0 (±inf where no wave exists).

    Examples
    --------
    >>> df = boundary(np.array([0.0, 0.5, 1.3]))
    >>> bool(df.v0_over_c_plus.iloc[2] == 0.0 and df.v0_over_c_minus.iloc[1] < 0)
    True
    """
    import pandas as pd

    if tau_r_over_g is None:
        tau_r_over_g = np.linspace(0.0, 1.3, 200)
    tau = check_finite("tau_r_over_g", tau_r_over_g).ravel()
    sig = float(check_finite("sigma_r_over_g", sigma_r_over_g))
    nu = check_nu(nu)
    tip_zone = check_tip_zone(tip_zone)
    condition = check_condition(condition)
    p1, p2 = _s_interval(tau, 1, sig, nu, tip_zone, condition)
    m1, m2 = _s_interval(tau, -1, sig, nu, tip_zone, condition)
    with np.errstate(divide="ignore"):
        return pd.DataFrame({
            "tau_r_over_g": tau,
            "v0_over_c_plus": p2,
            "v0_over_c_plus_inner": p1,
            "v0_over_c_minus": -m2,
            "v0_over_c_minus_inner": 0.0 - m1,
            "c_min_over_v0_plus": 1.0 / p2,
            "c_min_over_v0_minus": -1.0 / m2,
        })


def admissibility_grid(tau_r_over_g, v0_over_c, nu: float = 0.5, sigma_r_over_g: float = 0.0, *,
                       tip_zone: float = TIP_ZONE, condition: str = DEFAULT_CONDITION) -> np.ndarray:
    """Admissibility on a (V0/c, τ_r/G) grid for the existence diagram.

    Parameters
    ----------
    tau_r_over_g : 1-D array (n_tau,)
    v0_over_c : 1-D array (n_v,), signed, nonzero, |V0/c| < 1

    Returns
    -------
    bool ndarray (n_v, n_tau)

    Examples
    --------
    >>> g = admissibility_grid(np.linspace(0, 1.5, 4), np.array([-0.5, 0.1, 0.5]))
    >>> g.shape, bool(g[1, 0]), bool(g[1, 3])
    ((3, 4), True, False)
    """
    tau = check_finite("tau_r_over_g", tau_r_over_g).ravel()
    v = check_v0_over_c(v0_over_c).ravel()
    lo, hi = tau_range(v, nu, sigma_r_over_g, tip_zone=tip_zone, condition=condition)
    return (lo[:, None] <= tau[None, :]) & (tau[None, :] <= hi[:, None])


def incompressible_max_abs_v0_over_c(tau_r_over_g):
    """ν = 0.5 boundary from ``tan(x)/x = 4G/(π τ_r)``, ``x = π|V0/c|/2`` (root solve).

    An independent route to the ν = 0.5 boundary (used in the tests). Values
    ``|τ_r|/G >= 4/π`` give 0.0; τ_r = 0 gives 1.0.

    Examples
    --------
    >>> round(incompressible_max_abs_v0_over_c(0.5), 6)
    0.809252
    """
    from scipy.optimize import brentq

    tau = np.abs(check_finite("tau_r_over_g", tau_r_over_g))
    flat = tau.ravel()
    out = np.empty(flat.shape)
    for i, t in enumerate(flat):
        if t == 0.0:
            out[i] = 1.0
        elif t >= 4.0 / np.pi:
            out[i] = 0.0
        else:
            rhs = 4.0 / (np.pi * t)
            x = brentq(lambda x: np.tan(x) / x - rhs, 1e-12, np.pi / 2 - 1e-15, xtol=1e-15, rtol=1e-15)
            out[i] = 2.0 * x / np.pi
    out = out.reshape(tau.shape)
    return float(out) if out.ndim == 0 else out
