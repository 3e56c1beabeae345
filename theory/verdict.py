r"""Per-wave verdict of the theory: slip and gap conditions, margins, tip length.

:func:`classify` is the single call the analysis pipeline makes per wave (it is
re-exported as ``theory.existence.classify``). Its fields are stable.

**Tip length.** The tip zones excluded from the pointwise checks
(``1 − δ < |p| < 1``, :mod:`theory.admissibility`) stand for the cohesive (process)
zone of the edges, a material length ``ℓ``: ``δ = 2ℓ/Δx`` for a wave of unit
slip Δx (the zone's half-width is Δx/2 in the small-zone limit). The linear
solution is trusted outside ``ℓ`` only if its oscillation zone (first sign
change at ``1 − |p| ≈ 2e^{−π/(2ω)}``, :func:`oscillation_zone`) is much smaller
than δ; :func:`flip_tip_length` gives the ``ℓ/Δx`` at which a verdict would flip.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._validate import check_tip_length_over_dx
from . import admissibility as adm
from . import gap
from .coefficients import constants, edge_coefficients

__all__ = ["WaveVerdict", "classify", "oscillation_zone", "tip_zone_from_length", "flip_tip_length",
           "DEFAULT_TIP_LENGTH_M"]

#: Default physical tip (cohesive-zone) length ℓ in metres (docs/theory.md §10c).
DEFAULT_TIP_LENGTH_M = 1e-7


@dataclass(frozen=True)
class WaveVerdict:
    """The theory's verdict on one wave (``theory.existence.classify``).

    Attributes
    ----------
    slip_ok, gap_ok : bool
        ``u̇_x/V0 >= 0`` in the zone; the zone is open (``g = −u_z >= 0``).
    admissible : bool
        Both.
    binding : str
        ``"slip"``, ``"gap"`` or ``"both"``: the condition(s) that fail; if
        admitted, the one closer to failing (``"none"`` if the two margins are equal).
    margin_slip, margin_gap, margin : float
        Signed distance in ``|V0/c|`` to the slip, gap and combined boundary
        (``existence.margin`` with ``condition="slip"``, ``"gap"``, ``"both"``; > 0 inside).
    min_gap_over_dx : float
        Minimum opening ``g/Δx`` over ``|p| <= 1 − δ`` (>= 0: open everywhere).
    delta : float
        Tip zone δ used (``2ℓ/Δx``).
    oscillation_zone : float
        ``1 − |p|`` of the first sign change of the oscillatory fields (0 at ν = 0.5).
    oscillation_resolved : bool
        ``oscillation_zone <= 0.1 δ``: the tip zone covers the oscillations
        with a factor 10 to spare (a caller should warn otherwise).
    sentence : str
        The verdict in words.
    """

    slip_ok: bool
    gap_ok: bool
    admissible: bool
    binding: str
    margin_slip: float
    margin_gap: float
    margin: float
    min_gap_over_dx: float
    delta: float
    oscillation_zone: float
    oscillation_resolved: bool
    sentence: str


def oscillation_zone(nu: float) -> float:
    """Relative size ``1 − |p| ≈ 2 e^{−π/(2ω)}`` of the oscillation zone at each edge (0 at ν = 0.5).

    In physical units the zone extends ``≈ oscillation_zone · Δx/2`` from the edge.

    Examples
    --------
    >>> oscillation_zone(0.5)
    0.0
    >>> 1e-10 < oscillation_zone(0.35) < 1e-8
    True
    """
    om = constants(nu)[3]
    return 0.0 if om == 0.0 else float(2.0 * math.exp(-math.pi / (2.0 * om)))


def tip_zone_from_length(tip_length_over_dx) -> float:
    """``δ = 2ℓ/Δx``, with a ValueError naming ``tip_length_over_dx`` outside ``(5e-16, 0.25)``.

    Examples
    --------
    >>> tip_zone_from_length(0.005)
    0.01
    """
    return 2.0 * check_tip_length_over_dx(tip_length_over_dx)


def _delta(tip_length_over_dx):
    return adm.TIP_ZONE if tip_length_over_dx is None else tip_zone_from_length(tip_length_over_dx)


def _sentence(slip_ok, gap_ok, margin, nu, sig):
    if slip_ok and gap_ok:
        return f"admissible: the zone slips along V0 and stays open (margin {margin:.3g} in |V0/c|)"
    if slip_ok:
        return (f"the slip condition admits this wave, but its zone would have to overlap the indenter "
                f"(u_z towards it) at nu = {nu:g}, sigma_r/G = {sig:g}: not admissible")
    if gap_ok:
        return "not admissible: part of the zone would slip against V0 (the zone stays open)"
    return "not admissible: the zone would slip against V0 and overlap the indenter"


def classify(v0_over_c, tau_r_over_g, *, nu, sigma_r_over_g=0.0, tip_length_over_dx=None) -> WaveVerdict:
    """The theory's verdict on one wave: slip and gap conditions, margins and the minimum opening.

    Parameters
    ----------
    v0_over_c : float
        Signed V0/c (its sign is the branch), 0 < |V0/c| < 1.
    tau_r_over_g : float
        Remote shear stress over G.
    nu : float
        Poisson ratio in [0, 0.5].
    sigma_r_over_g : float
        Remote normal stress over G, **tension positive**.
    tip_length_over_dx : float, optional
        Tip (cohesive-zone) length over the unit slip, ``δ = 2ℓ/Δx``; default
        ``δ = existence.TIP_ZONE`` (0.01).

    Returns
    -------
    WaveVerdict

    Examples
    --------
    >>> w = classify(-0.1, 0.5, nu=0.46)          # a separation pulse without tension
    >>> w.slip_ok, w.gap_ok, w.binding
    (True, False, 'gap')
    >>> classify(0.1, 0.5, nu=0.46).admissible
    True
    """
    delta = _delta(tip_length_over_dx)
    b0, b1 = edge_coefficients(v0_over_c, tau_r_over_g, nu, sigma_r_over_g)  # validates the input
    v = float(v0_over_c)
    kw = dict(nu=nu, sigma_r_over_g=sigma_r_over_g, tip_zone=delta)
    slip_ok = bool(adm.is_admissible(v, tau_r_over_g, condition="slip", **kw))
    gap_ok = bool(adm.is_admissible(v, tau_r_over_g, condition="gap", **kw))
    m_slip = float(adm.margin(v, tau_r_over_g, condition="slip", **kw))
    m_gap = float(adm.margin(v, tau_r_over_g, condition="gap", **kw))
    m_both = float(adm.margin(v, tau_r_over_g, condition="both", **kw))
    if slip_ok and gap_ok:
        binding = "none" if m_slip == m_gap else ("slip" if m_slip < m_gap else "gap")
    else:
        binding = "both" if not (slip_ok or gap_ok) else ("slip" if not slip_ok else "gap")
    s = np.array([abs(v)])
    b0, b1 = np.atleast_1d(b0), np.atleast_1d(b1)
    u0, u1 = gap.opening_basis(s, nu, delta)
    g = gap.opening_from_basis(b0, b1, u0, u1, s, nu)
    g_min = float(gap.refined_minimum(g, gap.opening_slope(b0, b1, s, nu, delta), delta)[0])
    osc = oscillation_zone(nu)
    return WaveVerdict(slip_ok=slip_ok, gap_ok=gap_ok, admissible=slip_ok and gap_ok, binding=binding,
                       margin_slip=m_slip, margin_gap=m_gap, margin=m_both, min_gap_over_dx=g_min,
                       delta=delta, oscillation_zone=osc, oscillation_resolved=osc <= 0.1 * delta,
                       sentence=_sentence(slip_ok, gap_ok, m_both, nu, float(sigma_r_over_g)))


def flip_tip_length(v0_over_c, tau_r_over_g, *, nu, sigma_r_over_g=0.0, tip_length_over_dx=None,
                    condition="both", factor=10.0) -> float:
    """The ``ℓ/Δx`` within a factor ``factor`` of the given one at which the verdict flips (NaN if none).

    The verdict ``existence.is_admissible(..., condition)`` is evaluated on a
    logarithmic grid of ℓ from ``ℓ/factor`` to ``ℓ·factor`` (capped below
    ``Δx/4``); the flip nearest to ℓ (in log ℓ) is then bisected to 1e-6 relative.

    Examples
    --------
    >>> bool(np.isnan(flip_tip_length(0.1, 0.5, nu=0.5)))   # ν = 0.5: δ does not matter
    True
    """
    l0 = _delta(tip_length_over_dx) / 2.0
    grid = np.geomspace(l0 / factor, min(l0 * factor, 0.2499), 41)
    kw = dict(nu=nu, sigma_r_over_g=sigma_r_over_g, condition=condition)
    ok = np.array([bool(adm.is_admissible(v0_over_c, tau_r_over_g, tip_zone=2 * x, **kw)) for x in grid])
    flips = np.flatnonzero(ok[1:] != ok[:-1])
    if len(flips) == 0:
        return float("nan")
    k = flips[np.argmin(np.abs(np.log(np.sqrt(grid[flips] * grid[flips + 1]) / l0)))]
    lo, hi, ok_lo = grid[k], grid[k + 1], ok[k]
    while hi / lo > 1 + 1e-6:
        mid = math.sqrt(lo * hi)
        if bool(adm.is_admissible(v0_over_c, tau_r_over_g, tip_zone=2 * mid, **kw)) == ok_lo:
            lo = mid
        else:
            hi = mid
    return float(math.sqrt(lo * hi))
