r"""Phase diagram of stick–slip by detachment waves versus steady sliding (Fig. phaseDig).

Nondimensional variables: ``T = τ_r/G`` and ``D = Δx (G/Γ)²``, with ``Γ`` the
interface toughness expressed as a critical stress intensity (Pa·√m; the
paper's Eqs. pd1, pd2 equate it to ``τ √(πΔx/2)``), assumed independent of
mode mixity as in the paper.

* wave threshold (Eq. pd1, orange curve): ``(τ_r + 4G/π)√(πΔx/2) = Γ`` →
  ``T_wave(D) = 1/√(πD/2) − 4/π``;
* crack threshold (Eq. pd2, blue curve): ``τ_r √(πΔx/2) = Γ`` →
  ``T_crack(D) = 1/√(πD/2)``;
* existence limit of waves (Fig. bifDig, ν = 0.5): ``T < 4/π``.

``Δx_C`` is where the wave threshold meets the existence limit,
``T_wave(D_C) = 4/π``: ``D_C = π/32`` (``Δx_C = πΓ²/(32G²)``). For
``D > D_C`` waves start at ``T_wave < min(4/π, T_crack)`` as the remote shear
grows (stick–slip); for ``D < D_C`` the wave threshold lies beyond the existence
limit, nothing moves until the crack threshold, and sliding is steady. This is
the reading of the paper's text consistent with its equations (the text does
not give ``Δx_C`` explicitly).

Note (see ``docs/theory.md``): the exact edge fields (:mod:`theory.sif`)
put ``τ_r + 4G/π`` at the *trailing* edge and ``τ_r − 4G/π`` at the leading
edge, so Eq. pd1 is the trailing-edge condition; the diagram here follows the
paper's equations as printed.
"""
from __future__ import annotations

import numpy as np

from ._validate import check_finite, check_positive

__all__ = ["EXISTENCE_LIMIT", "critical_slip", "critical_slip_m", "thresholds", "classify",
           "onset_mode"]

#: τ_r/G beyond which no wave exists (ν = 0.5)
EXISTENCE_LIMIT = 4.0 / np.pi


def _check_d(d):
    return check_positive("dx_scaled", d, "Δx (G/Γ)²")


def thresholds(dx_scaled):
    """``(T_wave, T_crack)``: τ_r/G at which waves resp. cracks start, for ``D = Δx (G/Γ)²``.

    Examples
    --------
    >>> tw, tc = thresholds(np.pi / 32)
    >>> bool(abs(tw - 4 / np.pi) < 1e-12), bool(abs(tc - 8 / np.pi) < 1e-12)
    (True, True)
    """
    d = _check_d(dx_scaled)
    t_crack = 1.0 / np.sqrt(np.pi * d / 2.0)
    t_wave = t_crack - EXISTENCE_LIMIT
    if t_crack.ndim == 0:
        return float(t_wave), float(t_crack)
    return t_wave, t_crack


def critical_slip() -> float:
    """``D_C = Δx_C (G/Γ)² = π/32``: where the wave threshold (pd1) meets τ_r = 4G/π.

    Examples
    --------
    >>> round(critical_slip(), 6)
    0.098175
    """
    return np.pi / 32.0


def critical_slip_m(shear_modulus_pa: float, toughness_pa_sqrt_m: float) -> float:
    """Dimensional ``Δx_C = π Γ² / (32 G²)`` in metres.

    Examples
    --------
    >>> round(critical_slip_m(1e6, 1e3) * 1e9, 3)   # G = 1 MPa, Γ = 1 kPa√m
    98.175
    """
    g = float(check_positive("shear_modulus_pa", shear_modulus_pa))
    k = float(check_positive("toughness_pa_sqrt_m", toughness_pa_sqrt_m))
    return critical_slip() * k * k / (g * g)


def classify(tau_r_over_g, dx_scaled):
    """Label points of the (D, τ_r/G) plane: 'stick', 'waves' or 'sliding'.

    'sliding': ``T >= T_crack`` (rupture, steady sliding); 'waves':
    ``T_wave <= T < min(T_crack, 4/π)`` (stick–slip by ± detachment waves);
    'stick': otherwise (no motion of the interface).

    Examples
    --------
    >>> list(classify([0.1, 0.6, 2.0], [0.2, 0.2, 0.2]))
    ['stick', 'waves', 'sliding']
    """
    t = check_finite("tau_r_over_g", tau_r_over_g)
    d = _check_d(dx_scaled)
    t, d = np.broadcast_arrays(t, d)
    tw, tc = thresholds(d)
    out = np.full(t.shape, "stick", dtype=object)
    out[(t >= tw) & (t < np.minimum(tc, EXISTENCE_LIMIT))] = "waves"
    out[t >= tc] = "sliding"
    return out


def onset_mode(dx_scaled):
    """What happens first as τ_r grows at fixed Δx: 'stick-slip' (D > D_C) or 'steady sliding'.

    Examples
    --------
    >>> list(onset_mode([0.05, 0.2]))
    ['steady sliding', 'stick-slip']
    """
    d = _check_d(dx_scaled)
    tw, tc = thresholds(d)
    ok = (np.asarray(tw) < EXISTENCE_LIMIT) & (np.asarray(tw) < np.asarray(tc))
    return np.where(ok, "stick-slip", "steady sliding").astype(object)
