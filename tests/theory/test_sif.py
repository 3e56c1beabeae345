"""Stress intensity factors, theory.sif.

Compared with: the limit √(2πr)(σ + iτ)(r/ℓ)^{−iε} → K of THEORY-A's exact
tractions (``theory.solve``, independent code) as r → 0; the paper's ν = 0.5
K_I^LE = σ_r √(2π tan(α/2)/k); and the small-a forms of Eq. SIE_small_a.
"""
import numpy as np
import pytest

from theory import sif, solve


def limit_from_tractions(nu, v, tau, sig, e, r=1e-9, ell=1.0):
    """K/(G√(πΔx/2)) from the traction field at distance r (units of Δx) from edge e."""
    sol = solve(nu, v, tau, sig)
    a, al = sol.params.a, sol.params.alpha
    eta = e * (al + 2 * al * r)  # k Δx = 2α
    p = np.tan(eta / 2) / a
    eps = -e * sol.params.omega
    z = (sol.sigma_over_g(p) + 1j * sol.tau_over_g(p)) * np.sqrt(2 * np.pi * r) * (r / ell) ** (-1j * eps)
    return complex(z) / np.sqrt(np.pi / 2)


@pytest.mark.parametrize("nu, v, tau, sig", [
    (0.5, 0.1, 0.5, 0.1), (0.35, 0.1, 0.5, 0.1), (0.2, -0.3, 0.8, 0.05), (0.0, -0.4, 0.3, -0.2),
    (0.45, 0.7, 0.1, 0.3),
])
def test_exact_sif_is_the_limit_of_the_traction_field(nu, v, tau, sig):
    for e, name in ((1, "right"), (-1, "left")):
        k = sif.stress_intensity(v, tau, nu, sig, edge=name)
        assert abs(k - limit_from_tractions(nu, v, tau, sig, e)) < 1e-6 * max(1.0, abs(k))
        # another reference length only rotates K by (ℓ'/ℓ)^{iε}
        k2 = sif.stress_intensity(v, tau, nu, sig, edge=name, length_over_dx=0.01)
        assert abs(k2 - limit_from_tractions(nu, v, tau, sig, e, ell=0.01)) < 1e-6 * max(1.0, abs(k))
        assert abs(abs(k2) - abs(k)) < 1e-12


def test_incompressible_mode_one_equals_paper_k_le():
    """ν = 0.5: K_I = σ_r √(2π tan(α/2)/k) (paper's K_I^LE), same at both edges, k = 2α/Δx."""
    for v in (0.05, -0.2, 0.6):
        alpha = np.pi * abs(v)
        k_le = 0.1 * np.sqrt(2 * np.pi * np.tan(alpha / 2) / (2 * alpha))  # Δx = 1, G = 1
        for edge in ("leading", "trailing"):
            kh = sif.stress_intensity(v, 0.4, 0.5, 0.1, edge=edge)
            assert abs(kh.real * np.sqrt(np.pi / 2) - k_le) < 1e-13


@pytest.mark.parametrize("v", [1e-5, -1e-5])
def test_small_a_limits_and_which_edge_carries_plus_4g_over_pi(v):
    """a → 0: leading edge K_II = τ_r − 4G/π, trailing τ_r + 4G/π, on both branches."""
    tau, sig = 0.5, 0.1
    lead = sif.stress_intensity(v, tau, 0.5, sig, edge="leading")
    trail = sif.stress_intensity(v, tau, 0.5, sig, edge="trailing")
    assert abs(lead - sif.small_a_stress_intensity(tau, sig, "leading")) < 1e-8
    assert abs(trail - sif.small_a_stress_intensity(tau, sig, "trailing")) < 1e-8
    assert abs(lead.imag - (tau - 4 / np.pi)) < 1e-8 and abs(trail.imag - (tau + 4 / np.pi)) < 1e-8
    # the paper's K_II (τ_r + 4/π, G omitted) is the trailing-edge value, not the leading one
    assert abs(lead.imag - (tau + 4 / np.pi)) > 2.0


def test_leading_edge_magnitude_same_for_both_branches():
    """Paper: 'the magnitude of the leading edge stresses will remain the same for both ± waves'."""
    for nu, sig in ((0.5, 0.1), (0.35, 0.0), (0.0, 0.0)):
        kp = sif.stress_intensity(0.2, 0.5, nu, sig, edge="leading")
        km = sif.stress_intensity(-0.2, 0.5, nu, sig, edge="leading")
        assert abs(abs(kp) - abs(km)) < 1e-12
    # with σ_r ≠ 0 and ν < 0.5 the mirror symmetry needs σ_r → −σ_r
    kp = sif.stress_intensity(0.2, 0.5, 0.2, 0.1, edge="leading")
    km = sif.stress_intensity(-0.2, 0.5, 0.2, -0.1, edge="leading")
    assert abs(abs(kp) - abs(km)) < 1e-12


def test_existence_boundary_is_where_leading_edge_k_ii_vanishes_at_half():
    """ν = 0.5 identity: on the existence boundary the leading-edge K_II = 0."""
    from theory import existence

    for tau in (0.2, 0.7, 1.1):
        s = existence.max_abs_v0_over_c(tau)
        for b in (1, -1):
            k = sif.stress_intensity(b * s, tau, 0.5, 0.3, edge="leading")
            assert abs(k.imag) < 1e-8


def test_dimensional_helper_and_table():
    k = sif.stress_intensity_pa_sqrt_m(0.1, 5e4, 1e4, 1e5, 2e-4, 0.35)
    kh = sif.stress_intensity(0.1, 0.5, 0.35, 0.1)
    assert abs(k - kh * 1e5 * np.sqrt(np.pi * 2e-4 / 2)) < 1e-9 * abs(k)
    t = sif.edges_table(-0.1, 0.5, 0.35, 0.1)
    assert list(t.role) == ["trailing", "leading"]
    assert np.allclose(t.epsilon, [-t.epsilon[1], t.epsilon[1]])
    with pytest.raises(ValueError, match="edge"):
        sif.stress_intensity(0.1, 0.5, edge="front")
    with pytest.raises(ValueError, match="dx_m"):
        sif.stress_intensity_pa_sqrt_m(0.1, 1, 1, 1, -1.0)


# --------------------------------------------------------------------------- paper claims
def test_claim_rewritten_normal_stress_identity():
    """σ = σ_r|tan η/2| sec(α/2)/√(tan²η/2 − tan²α/2) equals Eq. incomp_stresses (ν = 0.5)."""
    from theory import existence

    v = 0.1
    alpha = np.pi * v
    a = np.tan(alpha / 2)
    eta = np.concatenate([np.linspace(alpha * 1.001, np.pi * 0.999, 50), -np.linspace(alpha * 1.001, np.pi * 0.999, 50)])
    paper = np.abs(np.tan(eta / 2)) / np.cos(alpha / 2) / np.sqrt(np.tan(eta / 2) ** 2 - a * a)
    s, _ = existence.tractions_over_g(np.tan(eta / 2) / a, v, 0.5, 0.5, 1.0)
    np.testing.assert_allclose(s, paper, rtol=1e-12)


def test_claim_erratum_near_tip_sigma_has_extra_sqrt2():
    """Paper: σ → σ_r √(2 tan α/2)/(√k √r); the exact near-tip field is σ_r √(tan(α/2)/(k r)),
    consistent with the paper's own K_I^LE = σ_r √(2π tan α/2)/√k (= σ √(2πr))."""
    for v in (0.05, 0.2):
        sol = solve(0.5, v, 0.5, 0.1)
        alpha, a = sol.params.alpha, sol.params.a
        k = 2 * alpha  # Δx = 1
        r = 1e-9
        p = np.tan((alpha + k * r) / 2) / a
        sig = sol.sigma_over_g(p) / 0.1
        assert abs(sig / np.sqrt(a / (k * r)) - 1) < 1e-6
        assert abs(sig / np.sqrt(2 * a / (k * r)) - 1 / np.sqrt(2)) < 1e-6


def test_claim_k_one_symmetric_only_at_half():
    """'normal stress symmetric so both edges have the same K_I' — ν = 0.5 yes, ν < 0.5 no."""
    k = [sif.stress_intensity(0.1, 0.5, 0.5, 0.1, edge=e).real for e in ("leading", "trailing")]
    assert abs(k[0] - k[1]) < 1e-14
    k = [sif.stress_intensity(0.1, 0.5, 0.35, 0.1, edge=e).real for e in ("leading", "trailing")]
    assert abs(k[0] - k[1]) > 0.1


def test_claim_oscillation_index_is_rigid_substrate_bimaterial_constant():
    """ω = ln((1+m)/(1−m))/(2π) with m = (1−2ν)/(2(1−ν)) equals ε = ln(3−4ν)/(2π) (Rice 1988,
    μ_substrate → ∞), and m is the second Dundurs parameter of that pair."""
    for nu in (0.0, 0.2, 0.35, 0.49):
        m = (1 - 2 * nu) / (2 * (1 - nu))
        om = np.log((1 + m) / (1 - m)) / (2 * np.pi)
        assert abs(om - np.log(3 - 4 * nu) / (2 * np.pi)) < 1e-15
        assert abs(sif.oscillation_index(nu, -1) - om) < 1e-15


def test_claim_2v0_over_a_tends_to_4_over_pi():
    """The paper's '2V0/a → 4/π' holds for 2(V0/c)/a, a = tan(π|V0/c|/2)."""
    v = 1e-6
    assert abs(2 * v / np.tan(np.pi * v / 2) - 4 / np.pi) < 1e-10


def test_claim_leading_magnitude_needs_mirrored_sigma_for_compressible():
    kp = sif.stress_intensity(0.2, 0.5, 0.2, 0.1, edge="leading")
    km = sif.stress_intensity(-0.2, 0.5, 0.2, 0.1, edge="leading")
    assert abs(abs(kp) - abs(km)) > 1e-3
