"""The exact solution's edge coefficients and interface fields (theory.coefficients) against independent routes.

References:
* THEORY-A's ``theory.solve`` (the exact solution, separate code) for u̇_x, u̇_z and the tractions, every ν;
* the paper's ν = 0.5 closed forms (Eqs. incomp_velocities, incomp_stresses), typed in below;
* the closed forms of the material constants (k1, k2, m, ω) and the far-field traction.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from theory import coefficients, solve

def test_edge_coefficients_match_independent_exact_solution():
    """u̇_x, u̇_z from (β0, β1) equal THEORY-A's solve() (separate code) to 1e-12."""
    p = np.linspace(-0.999, 0.999, 301)
    for nu, v, tau, sig in [(0.35, 0.1, 0.5, 0.1), (0.2, -0.3, 0.8, -0.2), (0.0, 0.6, 0.2, 0.4),
                            (0.5, -0.05, 1.0, 0.3)]:
        sol = solve(nu, v, tau, sig)
        ref_x = sol.ux_velocity_over_v0(p) * v
        ref_z = sol.uz_velocity_over_v0(p) * v
        np.testing.assert_allclose(coefficients.ux_dot_over_c(p, v, tau, nu, sig), ref_x, atol=1e-12 * np.max(np.abs(ref_x)))
        np.testing.assert_allclose(coefficients.uz_dot_over_c(p, v, tau, nu, sig), ref_z, atol=1e-12 * np.max(np.abs(ref_z)))
        q = np.concatenate([-np.logspace(6, 0.0001, 50), np.logspace(0.0001, 6, 50)])
        s_ref, t_ref = sol.sigma_over_g(q), sol.tau_over_g(q)
        s, t = coefficients.tractions_over_g(q, v, tau, nu, sig)
        np.testing.assert_allclose(s, s_ref, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(t, t_ref, rtol=1e-10, atol=1e-13)


def _psi_closed(p, v, tau):
    """Paper Eq. incomp_velocities (ν = 0.5): Ψ(p), typed in independently."""
    a = math.tan(math.pi * abs(v) / 2)
    r = math.sqrt(1 + a * a) / (1 + a * a * p * p)
    return (1 / np.sqrt(1 - p * p)) * ((v / a) * r - (tau / 2) * p * r)


def _sigma_closed(p, v, sig):
    """Paper Eq. incomp_stresses (ν = 0.5): σ/G in the bonded zone."""
    a = math.tan(math.pi * abs(v) / 2)
    return sig * np.abs(p) * math.sqrt(1 + a * a) / np.sqrt(p * p - 1)


@pytest.mark.parametrize("v, tau", [(0.1, 0.5), (-0.3, 0.8), (0.9, 0.2)])
def test_incompressible_fields_equal_the_papers_closed_forms(v, tau):
    """ν = 0.5: u̇_x/c = (1 + a²p²)Ψ and σ/G from the closed forms (1e-12 relative: rounding only)."""
    a = math.tan(math.pi * abs(v) / 2)
    p = np.linspace(-0.99, 0.99, 199)
    ref = (1 + a * a * p * p) * _psi_closed(p, v, tau)
    got = coefficients.ux_dot_over_c(p, v, tau, 0.5, 0.1)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))
    q = np.concatenate([-np.logspace(4, 0.001, 40), np.logspace(0.001, 4, 40)])
    s, _ = coefficients.tractions_over_g(q, v, tau, 0.5, 0.1)
    np.testing.assert_allclose(s, _sigma_closed(q, v, 0.1), rtol=1e-10)


@pytest.mark.parametrize("nu", [0.0, 0.25, 0.46, 0.5])
def test_constants_closed_forms(nu):
    """k1 = 2(1−ν)/(3−4ν), k2 = (1−2ν)/(3−4ν), m = k2/k1, ω = ln(3−4ν)/(2π) (the bimaterial constant)."""
    k1, k2, m, om = coefficients.constants(nu)
    assert k1 == pytest.approx(2 * (1 - nu) / (3 - 4 * nu), rel=1e-15)
    assert k2 == pytest.approx((1 - 2 * nu) / (3 - 4 * nu), rel=1e-15, abs=1e-300)
    assert m == pytest.approx((1 - 2 * nu) / (2 * (1 - nu)), rel=1e-14, abs=1e-300)
    assert om == pytest.approx(math.log(3 - 4 * nu) / (2 * math.pi), rel=1e-12, abs=1e-300)


def test_unchecked_kernel_equals_the_checked_function():
    """betas (for callers that validated) and edge_coefficients compute the same (β0, β1)."""
    v = np.array([0.1, -0.4])
    b0, b1 = coefficients.betas(v, 0.5, 0.1, 0.35)
    c0, c1 = coefficients.edge_coefficients(v, 0.5, 0.35, 0.1)
    np.testing.assert_allclose(b0, c0, rtol=1e-15)
    np.testing.assert_allclose(b1, c1, rtol=1e-15)


@pytest.mark.parametrize("call, name", [
    (lambda: coefficients.edge_coefficients(0.0, 0.5), "v0_over_c"),
    (lambda: coefficients.ux_dot_over_c(1.0, 0.1, 0.5), "p"),
    (lambda: coefficients.tractions_over_g(0.5, 0.1, 0.5), "p"),
    (lambda: coefficients.uz_dot_over_c(0.0, 0.1, 0.5, nu=0.6), "nu"),
])
def test_bad_input_names_the_parameter(call, name):
    with pytest.raises(ValueError, match=rf"^{name}:"):
        call()

