"""The slip law of one wave (pipeline.synth.slip_law) against the paper's closed forms.

References: the ν = 0.5 closed form u_x/Δx (Eqs. incomp_disp_x_P/M), its
arcsine limit for a ≪ 1, and the boundary values 0 ahead / 1 behind.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.synth import closed_form_ux_over_dx, slip_profile


@pytest.mark.parametrize("v0_over_c, tau", [(0.005, 0.5), (-0.01, 0.5), (0.1, 1.0), (-0.2, 0.2)])
def test_closed_form_profile_boundary_values_and_monotone(v0_over_c, tau):
    """u_x/dx is 0 ahead and 1 behind the wave, monotone in between (paper Eq. slipBC)."""
    alpha = math.pi * abs(v0_over_c)
    eta = np.linspace(-math.pi, math.pi, 4001)
    u = closed_form_ux_over_dx(eta, v0_over_c, tau)
    ahead = eta > alpha if v0_over_c > 0 else eta < -alpha
    behind = eta < -alpha if v0_over_c > 0 else eta > alpha
    assert np.all(u[ahead] == 0) and np.all(u[behind] == 1)
    inside = np.abs(eta) < alpha
    du = np.diff(u[inside])
    assert np.all(du <= 1e-12) if v0_over_c > 0 else np.all(du >= -1e-12)
    # continuity at the zone edges (the profile becomes vertical but stays bounded)
    assert u[inside].min() > -1e-9 and u[inside].max() < 1 + 1e-9


def test_closed_form_matches_arcsine_limit():
    """For tau_r = 0 the '+' profile is 1/2 - asin(p)/pi with p = tan(eta/2)/tan(alpha/2) (Eq. incomp_disp_x_P)."""
    v0c = 0.01
    alpha = math.pi * v0c
    eta = np.linspace(-0.99 * alpha, 0.99 * alpha, 101)
    p = np.tan(eta / 2) / math.tan(alpha / 2)
    a = math.tan(alpha / 2)
    expected = 0.5 - np.arctan(p * math.sqrt(1 + a * a) / np.sqrt(1 - p * p)) / math.pi
    np.testing.assert_allclose(closed_form_ux_over_dx(eta, v0c, 0.0), expected, atol=1e-12)
    # small-a limit: arcsine law
    np.testing.assert_allclose(expected, 0.5 - np.arcsin(p) / math.pi, atol=1e-4)


def test_slip_profile_table_is_monotone_with_exact_ends():
    for br, v in (("+", 0.004), ("-", -0.004)):
        r, U, src = slip_profile(br, v, 0.5)
        assert src == "theory"
        assert (U[0], U[-1]) == ((1.0, 0.0) if br == "+" else (0.0, 1.0))
        d = np.diff(U)
        assert np.all(d <= 0) if br == "+" else np.all(d >= 0)


def test_profile_from_theory_matches_the_closed_form_at_nu_half():
    """Two independent implementations: theory.solve (Riemann-Hilbert) and the paper's nu=0.5 closed form."""
    r, U, src = slip_profile("+", 0.004, 0.5, nu=0.5, sigma_r_over_g=0.1)
    if src != "theory":
        pytest.skip("theory.solve does not provide ux_over_dx_eta")  # pragma: no cover
    eta = r * math.pi * 0.004
    np.testing.assert_allclose(U[1:-1], closed_form_ux_over_dx(eta, 0.004, 0.5)[1:-1], atol=1e-6)
