"""pipeline.link.slip_fit: wave geometry, the theory's slip profile and its fit.

Independent references: the paper's relations α = π|V0/c|, k = 2π|V0/c|/Δx;
the ν = 0.5 closed-form u_x of the paper (Eqs. incomp_disp_x_P/M) written out
here; and profiles drawn at a known τ_r/G (tests/slip_profile_render.py).
"""
import math

import numpy as np
import pandas as pd
import pytest
from slip_profile_render import theory_profile

from pipeline.link import TAU_MAX, fit_slip_profile, predict_slip, wave_geometry
from theory import solve


def _paper_ux_incompressible(p, v0_over_c, tau):
    """u_x/Δx at ν = 0.5 by integrating the paper's velocity (Eq. incomp_velocities) in time.

    u̇_x = c(1 + a²p²)Ψ = √(1+a²)/√(1−p²) [V0/a − c τ_r p/(2G)]; at a fixed point
    dη = 2a dp/(1 + a²p²) and u/Δx = (1/2πV0) ∫ u̇_x dη from the edge ahead of the
    wave (p = 1 on the + branch, p = −1 on the −). With s = sin θ the integrand is
    smooth. (The paper's printed Eq. incomp_disp_x_M for the − wave has the sign of
    its τ_r term flipped with respect to this integral; Eq. incomp_disp_x_P agrees.)
    """
    from scipy.integrate import quad

    a = math.tan(math.pi * abs(v0_over_c) / 2)
    b = math.sqrt(1 + a * a)
    c_over_v0 = 1.0 / v0_over_c

    def f(theta):
        s = math.sin(theta)
        return b * (1 / a - c_over_v0 * tau * s / 2) * 2 * a / (1 + a * a * s * s) / (2 * math.pi)

    out = []
    for pi_ in np.atleast_1d(p):
        th = math.asin(pi_)
        val = quad(f, th, math.pi / 2)[0] if v0_over_c > 0 else quad(f, -math.pi / 2, th)[0]
        out.append(val)
    return np.array(out)


def test_reference_integral_is_the_paper_plus_formula():
    """The integral above reproduces the paper's closed form Eq. incomp_disp_x_P."""
    v, tau = 0.08, 0.4
    a = math.tan(math.pi * v / 2)
    p = np.linspace(-0.9, 0.9, 7)
    s, q = math.sqrt(1 + a * a), np.sqrt(1 - p * p)
    closed = -(np.arctan(p * s / q) + tau / (2 * v) * np.arctanh(a * q / s)) / math.pi + 0.5
    np.testing.assert_allclose(_paper_ux_incompressible(p, v, tau), closed, atol=1e-10)


def test_wave_geometry_matches_paper_relations():
    g = wave_geometry(0.5e-3, -0.02, 40e-6)
    assert g["v0_over_c"] == pytest.approx(-0.025)
    assert g["alpha"] == pytest.approx(math.pi * 0.025)
    assert g["k_per_m"] == pytest.approx(2 * math.pi * 0.025 / 40e-6)
    assert g["a"] == pytest.approx(math.tan(math.pi * 0.025 / 2))
    # the detached zone 2α in η is Δx in x (η = k x)
    assert 2 * g["alpha"] / g["k_per_m"] == pytest.approx(40e-6)


@pytest.mark.parametrize("v0_over_c", [0.08, -0.08])
def test_predict_slip_is_the_paper_profile_at_nu_half(v0_over_c):
    tau = 0.4
    c, dx = 0.5e-3 / v0_over_c, 40e-6
    g = wave_geometry(0.5e-3, c, dx)
    sol = solve(nu=0.5, v0_over_c=v0_over_c, tau_r_over_g=tau)
    x = np.zeros(41)
    # times over which the zone passes x = 0: η from -α..α
    eta = np.linspace(-0.95, 0.95, 41) * g["alpha"]
    t = -eta / (g["k_per_m"] * c)
    got = predict_slip(sol, t, x, c_m_s=c, k_per_m=g["k_per_m"], time_offset_s=0.0, x_ref_m=0.0, alpha=g["alpha"])
    p = np.tan(eta / 2) / g["a"]
    np.testing.assert_allclose(got, _paper_ux_incompressible(p, v0_over_c, tau), atol=1e-9)
    # flat outside the zone: 0 ahead of the wave, 1 behind it
    far = 3 * g["alpha"] / (g["k_per_m"] * abs(c))
    before, after = predict_slip(sol, np.array([-far, far]), np.zeros(2), c_m_s=c, k_per_m=g["k_per_m"],
                                 time_offset_s=0.0, x_ref_m=0.0, alpha=g["alpha"])
    assert (before, after) == (0.0, 1.0)


@pytest.mark.parametrize("nu,v0_over_c,tau,sign", [(0.46, 0.05, 0.7, 1), (0.46, -0.1, 0.3, 1),
                                                   (0.5, 0.2, 0.9, -1), (0.35, -0.04, 1.0, -1)])
def test_fit_recovers_known_tau_and_offset(nu, v0_over_c, tau, sign):
    dx = 35e-6
    prof, c = theory_profile(nu, v0_over_c, tau, dx, t_mid=0.0123, noise=0.01, seed=3, sliding_sign=sign)
    fit = fit_slip_profile(prof, c_m_s=c, dx_m=dx, v0_m_s=0.5e-3, nu=nu, sliding_sign=sign)
    assert fit.note == ""
    assert fit.tau_r_over_g == pytest.approx(tau, abs=0.03)
    assert fit.time_offset_s == pytest.approx(0.0123, abs=0.02 * dx / abs(c))
    assert fit.rmse == pytest.approx(0.01, rel=0.2)  # the residual is the noise we added
    assert 0 <= fit.tau_r_over_g < TAU_MAX


def test_fit_without_profile_says_why():
    fit = fit_slip_profile(None, c_m_s=0.01, dx_m=40e-6, v0_m_s=0.5e-3, nu=0.46)
    assert math.isnan(fit.tau_r_over_g) and "no slip profile" in fit.note
    # only the plateaus before and after the wave (the zone hid the texture): timing, but no shape
    steps = pd.DataFrame({"t_s": np.arange(20) * 1e-4, "x_m": 0.0, "ux_m": np.where(np.arange(20) < 10, 0.0, 40e-6)})
    fit = fit_slip_profile(steps, c_m_s=0.01, dx_m=40e-6, v0_m_s=0.5e-3, nu=0.46)
    assert math.isnan(fit.tau_r_over_g) and "not resolved" in fit.note


