"""The solution object of theory.solve (theory.solution) at its numerical edges: finite where it exists, ValueError where not.

Edges exercised: the detached zone filling the period (α → π, |V0/c| → 1⁻,
a = tan(α/2) ≫ 1), a tiny zone (|V0/c| = 1e-4, a ≪ 1), ν = 0 and ν → 0.5, and
both branches. Fields are compared with things computed here, independently of
:mod:`theory`:

* the paper's ν = 0.5 closed forms (Eqs. incomp_velocities, incomp_stresses),
  written out below, and the displacements obtained by integrating them by
  hand (derivation in :func:`ux_closed`);
* the side conditions ``∫Ψ dp = π V0/(a c)``, ``∫Φ dp = 0`` (Eq. sideCondition)
  by our own quadrature, for every ν;
* continuity in ν at 0.5; the ν = 0.5 closed forms of theory.incompressible
  (a separate implementation) for the displacements near |V0/c| = 1; the
  documented conventions for the values at the edges (NaN).
"""
from __future__ import annotations

import math
import re
import time

import numpy as np
import pytest
from scipy.integrate import quad

from theory import existence, incompressible, solve


FOUR_OVER_PI = 4.0 / math.pi


# open interval, clustered at both edges
P_IN = np.concatenate([-(1 - np.logspace(-12, -1, 12)), np.linspace(-0.9, 0.9, 19),
                       1 - np.logspace(-1, -12, 12)])


# bonded zone |p| > 1, from just outside the edge to very far
P_OUT = np.concatenate([1 + np.logspace(-12, 6, 19), -(1 + np.logspace(-12, 6, 19))])


def _a(v0_over_c: float) -> float:
    return math.tan(math.pi * abs(v0_over_c) / 2)


def phi_closed(p, v, tau, sig):
    a = _a(v)
    return -(sig / 2) * p / np.sqrt(1 - p * p) * math.sqrt(1 + a * a) / (1 + a * a * p * p)


def psi_closed(p, v, tau, sig):
    a = _a(v)
    r = math.sqrt(1 + a * a) / (1 + a * a * p * p)
    return (1 / np.sqrt(1 - p * p)) * ((v / a) * r - (tau / 2) * p * r)


def sigma_closed(p, v, tau, sig):
    a = _a(v)
    return sig * np.abs(p) * math.sqrt(1 + a * a) / np.sqrt(p * p - 1)


def tau_closed(p, v, tau, sig):
    a = _a(v)
    return (tau * np.abs(p) * math.sqrt(1 + a * a) / np.sqrt(p * p - 1)
            - 2 * (v / a) * math.sqrt(1 + a * a) / np.sqrt(p * p - 1) * np.sign(p))


def ux_closed(p, v, tau, sig):
    """u_x/Δx from integrating u̇_x = c(1+a²p²)Ψ along η = k(x − ct).

    du_x/dη = −u̇_x/(k c) and dη = 2a dp/(1+a²p²) give u_x = −(2a/k)∫Ψ dp with
    k Δx = 2π|V0/c|. With A = atan(p√(1+a²)/√(1−p²)) and
    B = atanh(a√(1−p²)/√(1+a²)):  ∫Ψ dp = (V0/(ac)) A + τ_r/(2Ga) B, so
    u_x/Δx = C − (1/π)[sign(V0/c) A + τ_r/(2G|V0/c|) B], C = 1/2 (u_x = 0 ahead,
    Δx behind: the paper's Eqs. incomp_disp_x_P/M with c read as |c| in the
    atanh term of the '−' branch).
    """
    a = _a(v)
    A = np.arctan(p * math.sqrt(1 + a * a) / np.sqrt(1 - p * p))
    B = np.arctanh(a * np.sqrt(1 - p * p) / math.sqrt(1 + a * a))
    return 0.5 - (np.sign(v) * A + tau / (2 * abs(v)) * B) / math.pi


def uz_closed(p, v, tau, sig):
    """u_z/Δx = −(σ_r/G)/(2π|V0/c|) atanh(a√(1−p²)/√(1+a²)) (Eq. incomp_uz, |c|)."""
    a = _a(v)
    return -(sig / (2 * math.pi * abs(v))) * np.arctanh(a * np.sqrt(1 - p * p) / math.sqrt(1 + a * a))


BAD_SOLVE = [
    ("nu", dict(nu=0.7)), ("nu", dict(nu=-0.1)), ("nu", dict(nu=0.5 + 1e-12)),
    ("nu", dict(nu=float("nan"))), ("nu", dict(nu=float("inf"))), ("nu", dict(nu=None)),
    ("v0_over_c", dict(v0_over_c=1.0)), ("v0_over_c", dict(v0_over_c=-1.0)),
    ("v0_over_c", dict(v0_over_c=1.5)), ("v0_over_c", dict(v0_over_c=float("nan"))),
    ("v0_over_c", dict(v0_over_c=float("-inf"))), ("v0_over_c", dict(v0_over_c=0.0)),
    ("tau_r_over_g", dict(tau_r_over_g=float("nan"))),
    ("tau_r_over_g", dict(tau_r_over_g=float("inf"))),
    ("sigma_r_over_g", dict(sigma_r_over_g=float("nan"))),
    ("sigma_r_over_g", dict(sigma_r_over_g="abc")),
]


@pytest.mark.parametrize("method", ["exact", "jacobi"])
@pytest.mark.parametrize("name,bad", BAD_SOLVE, ids=[f"{n}={list(b.values())[0]}" for n, b in BAD_SOLVE])
def test_solve_rejects_bad_parameters(name, bad, method):
    args = dict(nu=0.35, v0_over_c=0.1, tau_r_over_g=0.5, sigma_r_over_g=0.1)
    args.update(bad)
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        solve(**args, method=method)


EDGE_V = [1e-4, 0.1, 0.9, 0.99, 0.999, -1e-4, -0.5, -0.999]


@pytest.mark.parametrize("v", EDGE_V)
@pytest.mark.parametrize("tau,sig", [(0.0, 0.0), (0.5, 0.1), (FOUR_OVER_PI - 1e-9, 0.3)])
def test_incompressible_matches_closed_forms(v, tau, sig):
    """solve(nu=0.5) against the paper's closed forms written out in this file."""
    sol = solve(nu=0.5, v0_over_c=v, tau_r_over_g=tau, sigma_r_over_g=sig)
    # velocities: relative to the function's own size (phi is 0 when sigma_r is 0)
    for got, want in ((sol.psi(P_IN), psi_closed(P_IN, v, tau, sig)),
                      (sol.phi(P_IN), phi_closed(P_IN, v, tau, sig))):
        got = np.asarray(got)
        assert np.all(np.isfinite(got))
        np.testing.assert_allclose(got, want, rtol=1e-7,
                                   atol=1e-9 * (np.max(np.abs(want)) + 1e-300))
    for got, want in ((sol.sigma_over_g(P_OUT), sigma_closed(P_OUT, v, tau, sig)),
                      (sol.tau_over_g(P_OUT), tau_closed(P_OUT, v, tau, sig))):
        got = np.asarray(got)
        assert np.all(np.isfinite(got))
        np.testing.assert_allclose(got, want, rtol=1e-6,
                                   atol=1e-9 * (np.max(np.abs(want)) + 1e-300))
    ux = np.asarray(sol.ux_over_dx(P_IN))
    uz = np.asarray(sol.uz_over_dx(P_IN))
    assert np.all(np.isfinite(ux)) and np.all(np.isfinite(uz))
    np.testing.assert_allclose(ux, ux_closed(P_IN, v, tau, sig), atol=1e-7)
    uz_ref = uz_closed(P_IN, v, tau, sig)
    np.testing.assert_allclose(uz, uz_ref, atol=1e-7 * (1 + np.max(np.abs(uz_ref))))
    # slip 0 ahead, Δx behind; ahead is p > 1 on '+' and p < -1 on '-'
    ahead, behind = (2.0, -2.0) if v > 0 else (-2.0, 2.0)
    assert float(sol.ux_over_dx(ahead)) == 0.0 and float(sol.ux_over_dx(behind)) == 1.0


GRID = [(nu, v, tau, sig)
        for nu in (0.0, 0.2, 0.46, 0.5 - 1e-9)
        for v in (1e-4, 0.99, -0.999)
        for tau, sig in ((0.0, 0.0), (FOUR_OVER_PI - 1e-6, 0.2))]


def _integral(f, a_scale):
    """∫_{-1}^{1} f(p) dp with p = sin θ (removes the 1/√(1-p²) ends), split at the peak."""
    top = np.nextafter(1.0, 0.0)  # sin θ rounds to exactly ±1 (documented NaN) near ±π/2

    def g(th):
        p = min(max(math.sin(th), -top), top)
        return float(np.asarray(f(np.array([p])))[0]) * math.cos(th)

    w = min(1.0, 5.0 / max(a_scale, 1e-300))  # the 1/(1+a²p²) peak has width ~1/a
    pts = sorted({-math.asin(w), 0.0, math.asin(w)})
    edges = [-math.pi / 2] + pts + [math.pi / 2]
    total = 0.0
    for lo, hi in zip(edges[:-1], edges[1:]):
        if hi > lo:
            total += quad(g, lo, hi, limit=400, epsabs=0, epsrel=1e-10)[0]
    return total


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
@pytest.mark.parametrize("nu,v,tau,sig", GRID)
def test_fields_finite_and_side_conditions(nu, v, tau, sig):
    sol = solve(nu=nu, v0_over_c=v, tau_r_over_g=tau, sigma_r_over_g=sig)
    for name in ("phi", "psi", "ux_over_dx", "uz_over_dx", "ux_velocity_over_v0"):
        vals = np.asarray(getattr(sol, name)(P_IN))
        assert np.all(np.isfinite(vals)), f"{name} not finite at nu={nu}, V0/c={v}"
    for name in ("sigma_over_g", "tau_over_g"):
        vals = np.asarray(getattr(sol, name)(P_OUT))
        assert np.all(np.isfinite(vals)), f"{name} not finite at nu={nu}, V0/c={v}"
    if existence.is_admissible(v, tau, nu=nu, sigma_r_over_g=sig):
        # an admissible wave slips from 0 to Δx without overshoot outside the
        # tip zones |p| > 1 - TIP_ZONE, where nu < 0.5 has the documented
        # oscillating interface-crack singularity (overshoot ~0.2 % at nu = 0);
        # inadmissible waves may overshoot anywhere
        ux = np.asarray(sol.ux_over_dx(P_IN))
        core = np.abs(P_IN) <= 1 - existence.TIP_ZONE
        assert np.all((ux[core] > -1e-9) & (ux[core] < 1 + 1e-9)), (ux[core].min(), ux[core].max())
        assert np.all((ux > -1e-2) & (ux < 1 + 1e-2)), (ux.min(), ux.max())
    # Eq. sideCondition, by our own quadrature
    a = _a(v)
    want = math.pi * v / a
    got_psi = _integral(sol.psi, a)
    got_phi = _integral(sol.phi, a)
    scale = abs(want) + abs(tau) + abs(sig)
    assert abs(got_psi - want) <= 1e-6 * scale, (got_psi, want)
    assert abs(got_phi) <= 1e-6 * scale, got_phi


@pytest.mark.parametrize("v,tau,sig", [(0.1, 0.5, 0.1), (-0.99, 0.2, 0.3), (1e-4, 1.0, 0.1)])
def test_continuity_as_nu_tends_to_half(v, tau, sig):
    """Fields at ν = 0.5 − ε converge to the ν = 0.5 closed forms as ε → 0."""
    errs = []
    for eps in (1e-2, 1e-4, 1e-6):
        sol = solve(nu=0.5 - eps, v0_over_c=v, tau_r_over_g=tau, sigma_r_over_g=sig)
        p = np.linspace(-0.95, 0.95, 39)
        ref = np.concatenate([psi_closed(p, v, tau, sig), phi_closed(p, v, tau, sig)])
        got = np.concatenate([sol.psi(p), sol.phi(p)])
        errs.append(np.max(np.abs(got - ref)) / np.max(np.abs(ref)))
    assert errs[2] < 1e-4, errs
    assert errs[2] < errs[1] < errs[0], errs


FIELDS = ["phi", "psi", "sigma_over_g", "tau_over_g", "ux_over_dx", "uz_over_dx",
          "ux_velocity_over_v0", "uz_velocity_over_v0"]


@pytest.mark.parametrize("method", ["exact", "jacobi"])
def test_nan_position_is_not_silent(method):
    """A NaN coordinate (e.g. from a NaN frame time upstream) must not become a number.

    Every field, in p and in eta, either returns NaN there (finite elsewhere) or
    raises a ValueError naming ``p``/``eta``; not 0.0 and not an IndexError.
    """
    sol = solve(nu=0.35, v0_over_c=0.1, tau_r_over_g=0.5, sigma_r_over_g=0.1, method=method)
    wrong = []
    for field in FIELDS + [f + "_eta" for f in FIELDS]:
        arg = "eta" if field.endswith("_eta") else "p"
        good = [0.05, 3.0] if arg == "eta" else [0.5, 2.0]  # one inside, one outside the zone
        try:
            out = np.asarray(getattr(sol, field)(np.array([np.nan, *good])), float)
        except ValueError as exc:
            if not re.search(rf"\b{arg}\b", str(exc)):
                wrong.append(f"{field}: ValueError not naming {arg}: {exc}")
            continue
        except Exception as exc:  # noqa: BLE001 - what we are testing for
            wrong.append(f"{field}: {type(exc).__name__}: {exc}")
            continue
        if not np.isnan(out[0]):
            wrong.append(f"{field}(nan) = {out[0]!r}")
        elif not np.all(np.isfinite(out[1:])):
            wrong.append(f"{field}: non-finite at valid positions {out[1:]}")
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("v", [0.9999, -0.99999])
def test_displacements_bounded_cost_near_full_period(v):
    """u_x, u_z at |V0/c| -> 1: cost independent of 1 − |V0/c| and the ν = 0.5 closed forms reproduced.

    (Closer to 1 the closed forms themselves lose digits near p = 0: atanh of a number that rounds to 1.)
    """
    p = np.linspace(-0.999, 0.999, 1001)
    t0 = time.perf_counter()
    sol = solve(0.5, v, 1e-3, 0.1)
    ux, uz = sol.ux_over_dx(p), sol.uz_over_dx(p)
    assert time.perf_counter() - t0 < 2.0  # ~0.02 s alone (it was 11 s at 0.9999 and MemoryError at 0.99999)
    # 1e-8 Δx: the Chebyshev table near the pole pair ±i(π − α) (1e-12 relative at 0.99999)
    np.testing.assert_allclose(ux, incompressible.ux_over_dx(p, v, 1e-3), atol=1e-8)
    np.testing.assert_allclose(uz, incompressible.uz_over_dx(p, v, 0.1), atol=1e-8)
    sol35 = solve(0.35, v, 1e-3, 0.1)
    assert np.all(np.isfinite(sol35.uz_over_dx(p)))
    assert abs(sol35.side_integrals()[0]) < 1e-12 * abs(sol35.side_integrals()[1])


def test_displacements_finite_and_closed_at_1e_minus_9():
    t0 = time.perf_counter()
    sol = solve(0.35, 1 - 1e-9, 1e-3, 0.1)
    ux = sol.ux_over_dx(np.linspace(-0.999, 0.999, 1001))
    assert time.perf_counter() - t0 < 2.0 and np.all(np.isfinite(ux))
    phi, psi = sol.side_integrals()
    assert abs(phi) < 1e-12 * abs(psi) and psi == pytest.approx(math.pi * (1 - 1e-9) / sol.params.a, rel=1e-10)


@pytest.mark.parametrize("nu", [0.35, 0.5])
def test_edge_values_are_nan(nu):
    """At p = ±1 Φ, Ψ and the velocities are singular: NaN, as documented (Ψ was 0.0)."""
    sol = solve(nu, 0.1, 0.5, 0.1)
    for f in (sol.psi, sol.phi, sol.ux_velocity_over_v0, sol.uz_velocity_over_v0):
        assert np.all(np.isnan(f(np.array([-1.0, 1.0]))))
    assert np.isfinite(sol.psi(0.999999))
