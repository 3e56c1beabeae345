"""Admissibility of detachment waves (theory.admissibility): the sign checks, the boundary, the margin.

References used here, independent of theory.admissibility:
* the paper's ν = 0.5 closed form of Ψ (Eq. incomp_velocities), typed in below;
* a root solve (brentq) of tan(x)/x = 4G/(π τ_r) (the corrected Eq. incomp_bifDig);
* THEORY-A's exact solution ``theory.solve`` (separate implementation), whose
  u̇_x is evaluated on dense p-grids (brute-force sign check);
* limits that must hold: continuity as ν → 0.5, mirror symmetry of the branches,
  no wave beyond τ_r/G = 4/π.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from theory import admissibility as adm
from theory import solve


def psi_closed_form(p, v, tau):
    """Paper Eq. incomp_velocities (ν = 0.5), typed in independently."""
    a = np.tan(np.pi * abs(v) / 2)
    r = np.sqrt(1 + a * a)
    return (v / a * r / (1 + a * a * p * p) - tau / 2 * p * r / (1 + a * a * p * p)) / np.sqrt(1 - p * p)


def root_boundary(tau):
    from scipy.optimize import brentq

    rhs = 4 / (np.pi * tau)
    x = brentq(lambda x: np.tan(x) / x - rhs, 1e-12, np.pi / 2 - 1e-14, xtol=1e-15)
    return 2 * x / np.pi


P_DENSE = np.concatenate([np.linspace(-1, 1, 20001)[1:-1], 1 - np.logspace(-12, -1, 200),
                          -1 + np.logspace(-12, -1, 200)])


@pytest.mark.parametrize("tau", [0.05, 0.3, 0.5, 0.9, 1.2, 1.27])
def test_incompressible_boundary_matches_root_of_corrected_condition(tau):
    """ν = 0.5 boundary equals the root of tan x / x = 4G/(π τ_r) (Eq. incomp_bifDig with ≤)."""
    assert abs(adm.max_abs_v0_over_c(tau) - root_boundary(tau)) < 1e-9
    assert abs(adm.max_abs_v0_over_c(tau, branch="-") - root_boundary(tau)) < 1e-9


def test_erratum_incomp_bifdig_inequality_is_le():
    """Brute force: sign of u̇_x/V0 = (c/V0)(1+a²p²)Ψ on a dense p-grid, both branches.

    Inside (tan x/x <= 4G/(πτ_r)) u̇_x/V0 >= 0 everywhere; outside it is negative
    somewhere. The paper's '>=' would predict the opposite on every point tested.
    """
    rng = np.random.default_rng(1)
    n_checked = 0
    for _ in range(300):
        s = rng.uniform(0.01, 0.99)
        tau = rng.uniform(0.0, 1.5)
        x = np.pi * s / 2
        lhs, rhs = np.tan(x) / x, 4 / (np.pi * tau)
        if abs(lhs - rhs) < 1e-6 * rhs:
            continue
        for b in (1, -1):
            v = b * s
            ux_over_v0 = (1 / v) * (1 + np.tan(x) ** 2 * P_DENSE ** 2) * psi_closed_form(P_DENSE, v, tau)
            positive = bool(np.all(ux_over_v0 >= 0))
            assert positive == (lhs <= rhs)          # the corrected inequality
            assert positive != (lhs >= rhs)          # the printed one fails
            assert adm.is_admissible(v, tau) == positive
            n_checked += 1
    assert n_checked > 500


def test_incompressible_tau_range_closed_form():
    """At ν = 0.5 the admissible τ_r interval is |τ_r/G| <= 2|V0/c|/tan(π|V0/c|/2)."""
    v = np.array([-0.9, -0.3, -1e-3, 1e-3, 0.2, 0.7])
    lo, hi = adm.tau_range(v, 0.5, 0.3)
    ref = 2 * np.abs(v) / np.tan(np.pi * np.abs(v) / 2)
    np.testing.assert_allclose(hi, ref, rtol=1e-10)
    np.testing.assert_allclose(lo, -ref, rtol=1e-10)


def test_branches_merge_at_4_over_pi_for_nu_half():
    """Claim 'branches merge at τ_r/G = 4/π' (ν = 0.5): envelope → 0 there, empty beyond."""
    eps = 1e-4
    assert 0 < adm.max_abs_v0_over_c(4 / np.pi - eps) < 0.03
    assert adm.max_abs_v0_over_c(4 / np.pi + eps) == 0.0
    assert adm.max_abs_v0_over_c(4 / np.pi) == 0.0
    # τ_r = 0: every |V0/c| < 1 is admissible; the result is the largest double below 1, never 1
    assert 0.0 < 1.0 - adm.max_abs_v0_over_c(0.0) < 1e-15


def _brute_admissible(nu, v, tau, sig, delta):
    """Dense-grid sign check of solve()'s u̇_x/V0 on |p| <= 1 − δ plus the frozen-phase tips."""
    sol = solve(nu, v, tau, sig)
    p = (1 - delta) * np.sin(np.linspace(-np.pi / 2, np.pi / 2, 6001))
    interior = sol.ux_velocity_over_v0(p) * np.sqrt(1 - p * p)
    from theory.exact import solution_coefficients

    kk, b0, b1 = solution_coefficients(sol.params)
    om = sol.params.omega
    lclip = np.log((2 - delta) / delta)
    tips = [(np.sign(v) * (kk * np.exp(1j * om * e * lclip) * (b0 + e * b1)).imag) for e in (1, -1)]
    scale = np.max(np.abs(interior))
    return bool(np.all(interior >= -1e-12 * scale) and min(tips) >= -1e-12 * abs(kk * b0))


def test_admissibility_agrees_with_dense_sign_check_for_all_nu():
    """is_admissible == brute-force sign of THEORY-A's u̇_x (interior + leading tip terms)."""
    rng = np.random.default_rng(7)
    agree = n_true = 0
    cases = 0
    for _ in range(120):
        nu = rng.choice([0.0, 0.2, 0.35, 0.45, 0.5])
        v = rng.choice([-1, 1]) * rng.uniform(0.02, 0.95)
        tau = rng.uniform(0.0, 1.3)
        sig = rng.uniform(-0.3, 0.3)
        # skip points within 1e-4 (relative, in τ) of the boundary: grids differ there
        lo, hi = adm.tau_range(v, nu, sig)
        if min(abs(tau - hi), abs(tau - lo)) < 1e-4 * max(1.0, abs(hi)):
            continue
        mine = adm.is_admissible(v, tau, nu, sig)
        agree += mine == _brute_admissible(nu, v, tau, sig, adm.TIP_ZONE)
        n_true += mine
        cases += 1
    assert agree == cases
    assert 20 < n_true < cases - 20  # both outcomes exercised


def test_mirror_symmetry_of_branches():
    """Identity (p → −p mirror): boundary(+, σ_r) = boundary(−, −σ_r); symmetric iff σ_r = 0 (ν < 0.5)."""
    tau = np.linspace(0.0, 1.2, 40)
    for nu in (0.0, 0.35):
        plus = adm.max_abs_v0_over_c(tau, nu, 0.2, branch="+")
        minus_mirror = adm.max_abs_v0_over_c(tau, nu, -0.2, branch="-")
        np.testing.assert_allclose(plus, minus_mirror, atol=1e-12)
        np.testing.assert_allclose(adm.max_abs_v0_over_c(tau, nu, 0.0, branch="+"),
                                   adm.max_abs_v0_over_c(tau, nu, 0.0, branch="-"), atol=1e-12)
        minus = adm.max_abs_v0_over_c(tau, nu, 0.2, branch="-")
        assert np.max(np.abs(plus - minus)) > 1e-2  # σ_r breaks c → −c symmetry for ν < 0.5
    np.testing.assert_allclose(adm.max_abs_v0_over_c(tau, 0.5, 0.2, branch="+"),
                               adm.max_abs_v0_over_c(tau, 0.5, 0.2, branch="-"), atol=1e-12)


def test_continuous_as_nu_tends_to_half():
    """The rule is continuous in ν: boundary at ν = 0.5 − ε → the ν = 0.5 closed form."""
    tau = np.linspace(0.05, 1.2, 30)
    ref = np.array([root_boundary(t) for t in tau])
    prev = np.inf
    for eps in (1e-2, 1e-3, 1e-4, 1e-5):
        err = np.max(np.abs(adm.max_abs_v0_over_c(tau, 0.5 - eps, 0.1, branch="+") - ref))
        assert err < prev
        prev = err
    assert prev < 1e-3


def test_nose_below_4_over_pi_for_compressible():
    """For ν < 0.5 the branches 'merge' below 4/π: the largest admissible τ_r is < 4/π."""
    v = np.linspace(1e-3, 0.99, 500)
    for nu in (0.0, 0.2, 0.35):
        nose = np.max(adm.tau_max_over_g(v, nu, 0.0))
        assert nose < 4 / np.pi - 0.02
        assert adm.max_abs_v0_over_c(nose + 1e-3, nu) == 0.0
    assert abs(np.max(adm.tau_max_over_g(v, 0.5)) - 4 / np.pi) < 1e-4


def test_margin_sign_and_grid_agree_with_is_admissible():
    tau = np.linspace(0.0, 1.3, 41)
    v = np.concatenate([-np.linspace(0.97, 0.03, 20), np.linspace(0.03, 0.97, 20)])
    for nu, sig in [(0.5, 0.0), (0.35, 0.1), (0.0, -0.1)]:
        grid = adm.admissibility_grid(tau, v, nu, sig)
        tt, vv = np.meshgrid(tau, v)
        point = adm.is_admissible(vv, tt, nu, sig)
        np.testing.assert_array_equal(grid, point)
        m = adm.margin(vv, tt, nu, sig)
        clear = np.abs(m) > 1e-6
        np.testing.assert_array_equal((m > 0)[clear], point[clear])
    # zero on the boundary
    s2 = adm.max_abs_v0_over_c(0.6, 0.35, 0.1, branch="-")
    assert abs(adm.margin(-s2, 0.6, 0.35, 0.1)) < 1e-12


def test_inner_end_near_the_nose():
    """Just below the nose (ν < 0.5) fast waves are excluded: admissible |V0/c| ∈ [s1, s2], s1 > 0."""
    v = np.linspace(1e-3, 0.99, 2000)
    t_hi = adm.tau_max_over_g(v, 0.2, 0.0)
    tau = 0.5 * (t_hi[0] + t_hi.max())  # between the value at c → ∞ and the nose
    s1, s2 = adm.v0_over_c_interval(tau, 0.2, 0.0)
    assert 0 < s1 < s2
    assert not adm.is_admissible(0.5 * s1, tau, 0.2)
    assert adm.is_admissible(0.5 * (s1 + s2), tau, 0.2)
    assert adm.margin(0.5 * s1, tau, 0.2) < 0 < adm.margin(0.5 * (s1 + s2), tau, 0.2)


def test_tip_zone_irrelevant_at_half_but_not_below():
    for d in (0.1, 1e-3):
        assert abs(adm.max_abs_v0_over_c(0.5, 0.5, tip_zone=d) - root_boundary(0.5)) < 1e-9
    assert abs(adm.max_abs_v0_over_c(0.5, 0.2, tip_zone=0.1) - adm.max_abs_v0_over_c(0.5, 0.2, tip_zone=1e-3)) > 1e-3


def test_boundary_table_and_vectorisation():
    df = adm.boundary(nu=0.35, sigma_r_over_g=0.1)
    assert len(df) == 200
    assert np.all(df.v0_over_c_plus >= 0) and np.all(df.v0_over_c_minus <= 0)
    np.testing.assert_allclose(df.v0_over_c_plus, adm.max_abs_v0_over_c(df.tau_r_over_g.values, 0.35, 0.1, branch="+"))
    out = adm.max_abs_v0_over_c(np.array([[0.1, 0.2], [0.3, 2.0]]))
    assert out.shape == (2, 2) and out[1, 1] == 0.0


@pytest.mark.parametrize("call, name", [
    (lambda: adm.is_admissible(0.0, 0.5), "v0_over_c"),
    (lambda: adm.is_admissible(1.0, 0.5), "v0_over_c"),
    (lambda: adm.is_admissible(0.1, np.nan), "tau_r_over_g"),
    (lambda: adm.max_abs_v0_over_c(0.5, nu=0.6), "nu"),
    (lambda: adm.max_abs_v0_over_c(0.5, sigma_r_over_g=np.inf), "sigma_r_over_g"),
    (lambda: adm.max_abs_v0_over_c(0.5, branch="up"), "branch"),
    (lambda: adm.margin(0.1, 0.5, tip_zone=0.0), "tip_zone"),
])
def test_bad_input_names_parameter(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_fast_wave_limit_closed_form():
    """c → ∞ (a → 0), σ_r = 0: τ_max/G → (4k1/π)/(1 + 2ω tan(ω L(1−δ))), L(p) = ln((1+p)/(1−p)).

    Derived by hand from β0, β1 at a → 0 (β1 → A0/2, β0 → (V0/c)/a... see docs); an
    independent check of the small-|V0/c| end, where measured waves sit.
    """
    for nu in (0.0, 0.2, 0.35, 0.46, 0.5):
        k1 = 2 * (1 - nu) / (3 - 4 * nu)
        om = np.log(3 - 4 * nu) / (2 * np.pi)
        d = adm.TIP_ZONE
        ref = (4 * k1 / np.pi) / (1 + 2 * om * np.tan(om * np.log((2 - d) / d)))
        for b in (1, -1):
            assert abs(adm.tau_max_over_g(b * 1e-7, nu) - ref) < 1e-5


FOUR_OVER_PI = 4.0 / math.pi


def max_abs_closed(tau):
    """ν = 0.5 boundary by brentq on tan x / x = 4/(π τ), x = π|V0/c|/2."""
    if tau == 0:
        return 1.0
    if tau >= FOUR_OVER_PI:
        return 0.0
    rhs = 4 / (math.pi * tau)
    x = brentq(lambda x: math.tan(x) / x - rhs, 1e-9,
               math.pi / 2 - 1e-15, xtol=1e-15, rtol=1e-15, maxiter=500)
    return 2 * x / math.pi


TAUS = [0.0, 1e-8, 1e-3, 0.1, 0.5, 1.0, FOUR_OVER_PI - 1e-3, FOUR_OVER_PI - 1e-7]


@pytest.mark.parametrize("tau", TAUS)
def test_incompressible_boundary_against_brentq(tau):
    got = adm.max_abs_v0_over_c(tau, nu=0.5)
    want = max_abs_closed(tau)
    assert math.isfinite(got) and 0.0 <= got <= 1.0
    # 1e-8 absolute: near the nose (τ → 4/π) the boundary |V0/c| → 0 and the
    # general (every-nu) bisection in theory.existence is good to ~4e-9 there
    assert abs(got - want) <= 1e-7 * want + 1e-8, (got, want)


def test_boundary_closes_at_four_over_pi():
    """At τ_r/G = 4/π itself the two branches merge at |V0/c| = 0 (float 4/π is above 4/π)."""
    assert max_abs_closed(FOUR_OVER_PI) == 0.0
    # theory's every-nu boundary ends its search at |V0/c| ~ 1e-6 (see report): allow that
    assert 0.0 <= adm.max_abs_v0_over_c(FOUR_OVER_PI, nu=0.5) <= 2e-6
    assert adm.is_admissible(1e-3, FOUR_OVER_PI, nu=0.5) is False


@pytest.mark.parametrize("tau", [FOUR_OVER_PI + 1e-9, 2.0, 1e6])
@pytest.mark.parametrize("nu", [0.0, 0.3, 0.5])
def test_no_wave_beyond_four_over_pi(tau, nu):
    """Beyond τ_r/G = 4/π no wave exists: a clean 0 / False / −|V0/c|, never NaN."""
    assert adm.max_abs_v0_over_c(tau, nu=nu) == 0.0
    for v in (0.1, -0.1, 0.999):
        assert adm.is_admissible(v, tau, nu=nu) is False
        m = adm.margin(v, tau, nu=nu)
        assert math.isfinite(m) and m < 0


@pytest.mark.parametrize("nu", [0.0, 1e-9, 0.2, 0.46, 0.5 - 1e-9, 0.5])
def test_boundary_finite_and_monotone_for_every_nu(nu):
    taus = np.array([0.0, 0.05, 0.3, 0.8, 1.2, FOUR_OVER_PI - 1e-4])
    vals = np.asarray(adm.max_abs_v0_over_c(taus, nu=nu, sigma_r_over_g=0.1), float)
    assert np.all(np.isfinite(vals)) and np.all((vals >= 0) & (vals <= 1))
    assert np.all(np.diff(vals) <= 1e-9), vals  # more shear, fewer admissible speeds
    if nu >= 0.5 - 1e-9:
        np.testing.assert_allclose(vals, [max_abs_closed(t) for t in taus], rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("tau", [0.0, 0.5, 1.2])
def test_margin_consistent_with_admissibility_near_edges(tau):
    bound = max_abs_closed(tau)
    for v in (1e-4, 0.5 * bound, 0.999, -0.999, -1e-4):
        m = adm.margin(v, tau, nu=0.5)
        assert math.isfinite(m)
        np.testing.assert_allclose(m, bound - abs(v), atol=1e-7)
        if abs(m) > 1e-6:
            assert adm.is_admissible(v, tau, nu=0.5) == (m > 0)


def test_tip_zone_limits():
    with pytest.raises(ValueError, match="^tip_zone"):
        adm.is_admissible(0.1, 0.5, 0.35, tip_zone=1e-17)  # was a bare ZeroDivisionError
    with pytest.raises(ValueError, match="^tip_zone"):
        adm.max_abs_v0_over_c(0.5, 0.35, tip_zone=0.0)
    assert isinstance(adm.is_admissible(0.1, 0.5, 0.35, tip_zone=1e-15, condition="both"), bool)


@pytest.mark.parametrize("nu", [0.0, 0.35, 0.5])
def test_max_abs_stays_below_one_and_closes_at_4_over_pi(nu):
    for tau in (0.0, 1e-9, 3e-6):
        m = adm.max_abs_v0_over_c(tau, nu, 0.0)
        assert 0.9 < m < 1.0
    assert adm.max_abs_v0_over_c(4 / np.pi, nu) == 0.0
