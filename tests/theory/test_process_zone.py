"""Process zone r_c(ν, ξ), theory.process_zone.

Compared with: the ν = 0.5 closed form of σ/σ_r (paper Eq. incomp_stresses, typed
in here) solved for the crossing by brentq; THEORY-A's exact tractions
(``theory.solve``) for ν < 0.5; and the K-field limit Δx/(4ξ²) for a → 0.
"""
import numpy as np
import pytest
from scipy.optimize import brentq

from theory import process_zone as pz
from theory import solve


def rc_from_closed_form(xi, v):
    alpha = np.pi * v
    a = np.tan(alpha / 2)
    sig = lambda eta: (abs(np.tan(eta / 2) / a) * np.sqrt(1 + a * a)
                       / np.sqrt((np.tan(eta / 2) / a) ** 2 - 1))  # Eq. incomp_stresses
    eta = brentq(lambda e: sig(e) - xi, alpha * (1 + 1e-12), np.pi - 1e-9, xtol=1e-15)
    return (eta - alpha) / (2 * alpha)


@pytest.mark.parametrize("xi", [1.5, 2.0, 3.0, 10.0])
@pytest.mark.parametrize("v", [0.1, -0.1, 0.4])
def test_incompressible_rc_matches_closed_form_crossing(xi, v):
    r = pz.process_zone_size(xi, 0.5, v, 0.5, 0.1)
    assert abs(r - rc_from_closed_form(xi, abs(v))) < 1e-10
    assert abs(r - pz.incompressible_process_zone_size(xi, v)) < 1e-10


def test_small_a_tends_to_k_field_estimate():
    """a → 0, large ξ: r_c → K_I²/(2π ξ² σ_r²) = Δx/(4ξ²)."""
    for xi in (30.0, 100.0):
        r = pz.process_zone_size(xi, 0.5, 1e-4, 0.0, 0.1)
        assert abs(r * 4 * xi ** 2 - 1) < 2e-3


def test_compressible_rc_is_crossing_of_exact_normal_stress():
    """ν < 0.5: σ/σ_r from solve() equals ξ at r_c and stays below it farther out."""
    nu, v, tau, sig = 0.2, 0.1, 0.5, 0.1
    sol = solve(nu, v, tau, sig)
    a, al = sol.params.a, sol.params.alpha
    for xi in (1.5, 2.0, 3.0):
        r = pz.process_zone_size(xi, nu, v, tau, sig)
        p = lambda rr: np.tan((al + 2 * al * rr) / 2) / a
        assert abs(sol.sigma_over_g(p(r)) / sig - xi) < 1e-9
        farther = np.linspace(r * 1.0001, (np.pi - al) / (2 * al) * 0.999, 2000)
        assert np.all(sol.sigma_over_g(p(farther)) / sig < xi)


def test_rc_decreases_with_cutoff_and_special_values():
    """Paper claim 'r_c decreases for any ν if ξ is raised'; inf when ξ <= √(1+a²) at ν = 0.5."""
    t = pz.process_zone_table(nus=[0.0, 0.2, 0.35, 0.5], xis=(1.5, 2.0, 3.0))
    assert np.all(t["rc_xi_1.5"] > t.rc_xi_2)
    assert np.all(t.rc_xi_2 > t.rc_xi_3)
    a = np.tan(np.pi * 0.05)
    assert pz.process_zone_size(np.sqrt(1 + a * a) * 0.999, 0.5) == np.inf
    # trailing edge has the same r_c at ν = 0.5 (σ is symmetric)
    assert abs(pz.process_zone_size(2.0, 0.5, edge="trailing") - pz.process_zone_size(2.0, 0.5)) < 1e-10


def test_spread_over_cutoffs_grows_as_nu_decreases():
    """Paper: 'large discrepancy in process zone size for ν = 0.2'; spread r_c(1.5) − r_c(3) vs ν."""
    t = pz.process_zone_table(nus=[0.2, 0.35, 0.5], xis=(1.5, 3.0))
    spread = t["rc_xi_1.5"].values - t["rc_xi_3"].values
    assert spread[0] > spread[1] > spread[2]


def test_bad_input():
    with pytest.raises(ValueError, match="sigma_r_over_g"):
        pz.process_zone_size(2.0, 0.5, 0.1, 0.5, 0.0)
    with pytest.raises(ValueError, match="r_over_dx"):
        pz.normal_stress_ahead(-1.0, 0.1, 0.5)


def test_claim_rc_larger_for_smaller_nu():
    """Gradual decay of σ at small ν gives a larger process zone: r_c decreases with ν."""
    t = pz.process_zone_table(nus=np.linspace(0.0, 0.5, 6), xis=(2.0,))
    assert np.all(np.diff(t.rc_xi_2.values) < 0)
