"""pipeline.link: wave geometry, slip-profile fit and verdicts.

Independent references: the paper's relations α = π|V0/c|, k = 2π|V0/c|/Δx;
the ν = 0.5 closed-form u_x of the paper (Eqs. incomp_disp_x_P/M) written out
here; the ν = 0.5 existence condition tan(x)/x ≤ 4G/(π τ_r), x = π|V0/c|/2,
solved here with a root finder; and profiles drawn at a known τ_r/G.
"""
import math

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import brentq

from pipeline.link import (LINK_COLUMNS, TAU_MAX, fit_slip_profile, link_waves, predict_slip, verdict,
                           wave_geometry)
from theory import existence, solve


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


def _profile(nu, v0_over_c, tau, dx, t_mid, noise=0.0, seed=0, sliding_sign=1):
    v0 = 0.5e-3
    c = v0 / v0_over_c
    g = wave_geometry(v0, c, dx)
    sol = solve(nu=nu, v0_over_c=v0_over_c, tau_r_over_g=tau)
    dur = dx / abs(c)
    t = t_mid + np.arange(-2 * dur, 2 * dur, dur / 30)
    rng = np.random.default_rng(seed)
    parts = []
    for x0 in (0.0, 50e-6, 100e-6):
        u = predict_slip(sol, t, np.full_like(t, x0), c_m_s=c, k_per_m=g["k_per_m"], time_offset_s=t_mid,
                         x_ref_m=50e-6, alpha=g["alpha"])
        # the observation is in image x: along V0 times the sliding sign
        parts.append(pd.DataFrame({"t_s": t, "x_m": sliding_sign * x0,
                                   "ux_m": dx * (u + noise * rng.standard_normal(t.size))}))
    return pd.concat(parts, ignore_index=True), c


@pytest.mark.parametrize("nu,v0_over_c,tau,sign", [(0.46, 0.05, 0.7, 1), (0.46, -0.1, 0.3, 1),
                                                   (0.5, 0.2, 0.9, -1), (0.35, -0.04, 1.0, -1)])
def test_fit_recovers_known_tau_and_offset(nu, v0_over_c, tau, sign):
    dx = 35e-6
    prof, c = _profile(nu, v0_over_c, tau, dx, t_mid=0.0123, noise=0.01, seed=3, sliding_sign=sign)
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


def _incompressible_bound(tau):
    """max |V0/c| at ν = 0.5: root of tan(x)/x = 4/(π τ), x = π|V0/c|/2."""
    rhs = 4 / (math.pi * tau)
    x = brentq(lambda x: math.tan(x) / x - rhs, 1e-9, math.pi / 2 - 1e-12)
    return 2 * x / math.pi


@pytest.mark.parametrize("v0_over_c,tau", [(0.3, 0.5), (0.9, 0.5), (-0.2, 1.0), (-0.6, 1.0), (0.1, 1.3)])
def test_verdict_at_nu_half_matches_closed_form(v0_over_c, tau):
    v = verdict(v0_over_c, tau, nu=0.5)
    if tau >= TAU_MAX:
        assert v["admissible"] is False
        return
    bound = _incompressible_bound(tau)
    assert v["max_abs_v0_over_c"] == pytest.approx(bound, abs=1e-6)
    assert v["admissible"] is (abs(v0_over_c) <= bound)
    assert v["margin"] == pytest.approx(bound - abs(v0_over_c), abs=1e-6)


def test_verdict_without_tau_is_undecided():
    v = verdict(0.1, float("nan"), nu=0.46)
    assert v["admissible"] is None and "τ_r/G" in v["note"]


def test_link_waves_columns_and_force_precedence():
    prof0, c0 = _profile(0.46, 0.05, 0.6, 40e-6, 0.01, noise=0.005)
    prof1, c1 = _profile(0.46, -0.1, 0.4, 30e-6, 0.02, noise=0.005, seed=1)
    waves = pd.DataFrame({"wave_id": [7, 8], "branch": ["+", "-"], "c_m_s": [c0, c1], "dx_um": [40.0, 30.0]})
    out = link_waves(waves, {7: prof0, 8: prof1}, v0_m_s=0.5e-3, nu=0.46, tau_r_over_g_force={8: 1.2})
    assert list(out.columns) == list(waves.columns) + list(LINK_COLUMNS)
    assert out.loc[0, "tau_source"] == "fit" and out.loc[1, "tau_source"] == "force"
    assert out.loc[0, "tau_r_over_g_fit"] == pytest.approx(0.6, abs=0.03)
    assert out.loc[1, "tau_r_over_g_used"] == 1.2
    for _, r in out.iterrows():
        # independent recomputation with theory.existence and the paper's α = π|V0/c|
        assert r["admissible"] == ("yes" if existence.is_admissible(r["v0_over_c"], r["tau_r_over_g_used"], nu=0.46,
                                                                    tip_zone=r["tip_zone_delta"]) else "no")
        assert r["alpha"] == pytest.approx(math.pi * abs(0.5e-3 / r["c_m_s"]))
        assert math.copysign(1, r["v0_over_c"]) == (1 if r["branch"] == "+" else -1)


def test_prediction_at_force_tau_is_an_independent_check():
    """At the τ_r/G the profile was drawn with, the prediction matches (RMSE ≈ noise);
    at a wrong τ_r/G from a force trace, the residual grows while the free fit stays good."""
    prof, c = _profile(0.46, 0.05, 0.7, 40e-6, 0.01, noise=0.0)
    waves = pd.DataFrame({"wave_id": [0, 1], "branch": ["+", "+"], "c_m_s": [c, c], "dx_um": [40.0, 40.0]})
    out = link_waves(waves, {0: prof, 1: prof}, v0_m_s=0.5e-3, nu=0.46, tau_r_over_g_force={0: 0.7, 1: 0.1})
    assert (out["tau_source"] == "force").all()
    assert out.loc[0, "slip_profile_rmse"] < 1e-4          # only the offset search tolerance
    assert out.loc[1, "slip_profile_rmse"] > 0.02
    assert out.loc[1, "slip_fit_rmse"] < 1e-4 and out.loc[1, "tau_r_over_g_fit"] == pytest.approx(0.7, abs=1e-4)


def test_each_wave_is_judged_with_its_own_tip_length():
    """The tip rule's δ = 2ℓ/Δx is per wave: the bound and verdict equal theory.existence's at that δ
    (independent call), and a wave's δ follows its Δx."""
    from theory import existence

    prof, c = _profile(0.35, 0.05, 0.9, 40e-6, 0.01, noise=0.0)
    waves = pd.DataFrame({"wave_id": [0, 1], "branch": ["+", "+"], "c_m_s": [c, c], "dx_um": [40.0, 4.0]})
    out = link_waves(waves, {}, v0_m_s=c * 0.05, nu=0.35, tau_r_over_g_force={0: 0.9, 1: 0.9}, tip_length_m=1e-7)
    assert out["tip_zone_delta"].tolist() == pytest.approx([0.005, 0.05])
    for _, r in out.iterrows():
        bound = existence.max_abs_v0_over_c(0.9, nu=0.35, branch="+", tip_zone=r["tip_zone_delta"])
        assert r["max_abs_v0_over_c"] == pytest.approx(float(bound))
        assert r["margin"] == pytest.approx(float(existence.margin(0.05, 0.9, nu=0.35, tip_zone=r["tip_zone_delta"])))
