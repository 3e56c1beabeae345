"""The per-wave verdict (theory.verdict) against independent routes.

References:
* THEORY-A's ``theory.solve`` (separate code): the first sign change of u̇_x
  near the tip (oscillation zone) on a logarithmic grid, and the minimum
  opening −u_z on a dense grid;
* theory.admissibility's verdicts on either side of the flip length (the
  definition of :func:`flip_tip_length`), and δ = 2ℓ/Δx.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from theory import verdict, solve

def test_oscillation_zone_first_sign_change_location():
    """Ψ changes sign infinitely often at the tips; first change near 1−p ≈ 2 exp(−(π/2−φ)/ω).

    φ = arg of the leading coefficient; with φ ≈ 0 this is the brief's 2 exp(−π/(2ω)).
    Checked on THEORY-A's solution on a logarithmic grid towards p = 1 at ν = 0.
    """
    from theory.exact import solution_coefficients

    nu, v, tau, sig = 0.0, 0.1, 0.0, 0.0
    sol = solve(nu, v, tau, sig)
    kk, b0, b1 = solution_coefficients(sol.params)
    lead = kk * (b0 + b1) / 1j  # u̇_x/c ∝ Re[e^{iωL} lead]/√(1−p²) ·const
    phi = np.angle(lead)
    om = sol.params.omega
    d = np.logspace(-1, -14, 20000)
    ux = sol.ux_velocity_over_v0(1 - d)
    first = d[np.argmax(ux < 0)]
    predicted = 2 * np.exp(-(np.pi / 2 - phi) / om)
    assert np.all(ux[d > 10 * predicted] > 0)
    assert 0.98 < first / predicted < 1.02
    # and there are more sign changes closer to the tip (infinitely many)
    assert np.count_nonzero(np.diff(np.sign(ux)) != 0) >= 2


def test_classify_fields():
    w = verdict.classify(0.1, 0.5, nu=0.46, tip_length_over_dx=0.005)
    assert w.admissible and w.slip_ok and w.gap_ok and w.binding in ("slip", "gap")
    assert w.margin == pytest.approx(min(w.margin_slip, w.margin_gap), abs=1e-9)
    assert w.delta == 0.01 and w.min_gap_over_dx > 0 and w.oscillation_resolved
    ref = (-solve(0.46, 0.1, 0.5).uz_over_dx(np.linspace(-0.99, 0.99, 20001))).min()
    assert w.min_gap_over_dx == pytest.approx(ref, rel=1e-6)  # the grid minimum is at the end p = ±0.99
    with pytest.raises(ValueError, match="^tip_length_over_dx"):
        verdict.classify(0.1, 0.5, nu=0.46, tip_length_over_dx=0.3)
    with pytest.raises(ValueError, match="^v0_over_c"):
        verdict.classify(1.5, 0.5, nu=0.46)


def test_tip_zone_is_twice_the_tip_length_over_the_slip():
    assert verdict.tip_zone_from_length(0.005) == 0.01
    assert verdict.classify(0.1, 0.5, nu=0.46).delta == pytest.approx(0.01, rel=1e-15)   # TIP_ZONE by default
    for bad in (0.25, 0.0, float("nan"), "x"):
        with pytest.raises(ValueError, match="^tip_length_over_dx"):
            verdict.tip_zone_from_length(bad)


def test_flip_length_is_where_the_verdict_changes():
    """On either side of the flip length (±1e-4 relative, > the 1e-6 bisection) the gap verdicts differ."""
    from theory import admissibility

    for v, tau, sig, cond in [(0.1, 1.2, 0.0, "gap"), (-0.1, 1.0, 0.1, "slip")]:   # ν = 0.35, near the boundary
        ell = verdict.flip_tip_length(v, tau, nu=0.35, sigma_r_over_g=sig, tip_length_over_dx=0.005, condition=cond)
        assert 0.0005 <= ell <= 0.05   # within the factor 10 searched
        below, above = (admissibility.is_admissible(v, tau, 0.35, sig, tip_zone=2 * ell * f, condition=cond)
                        for f in (1 - 1e-4, 1 + 1e-4))
        assert below != above


def test_oscillation_zone_vanishes_at_half_and_follows_omega():
    """0 at ν = 0.5; 2 exp(−π/(2ω)) with ω = ln(3−4ν)/(2π) below."""
    assert verdict.oscillation_zone(0.5) == 0.0
    om = math.log(3 - 4 * 0.35) / (2 * math.pi)
    assert verdict.oscillation_zone(0.35) == pytest.approx(2 * math.exp(-math.pi / (2 * om)), rel=1e-12)

