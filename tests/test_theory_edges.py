"""Numerical edges of the theory: finite where the solution exists, ValueError where not.

Edges exercised: the detached zone filling the period (α → π, |V0/c| → 1⁻,
a = tan(α/2) ≫ 1), a tiny zone (|V0/c| = 1e-4, a ≪ 1), the shear stress at
the end of the existence diagram (τ_r/G → 4/π), ν = 0 and ν → 0.5, and both
branches. Fields are compared with things computed here, independently of
:mod:`theory`:

* the paper's ν = 0.5 closed forms (Eqs. incomp_velocities, incomp_stresses),
  written out below, and the displacements obtained by integrating them by
  hand (derivation in :func:`ux_closed`);
* the side conditions ``∫Ψ dp = π V0/(a c)``, ``∫Φ dp = 0`` (Eq. sideCondition)
  by our own quadrature, for every ν;
* the ν = 0.5 existence boundary ``tan x / x = 4G/(π τ_r)``, ``x = π|V0/c|/2``,
  solved here with brentq (the admissible side is ``tan x / x <= ...``: from
  Ψ ≥ 0 at p = ±1, see ``theory/existence.py`` on the paper's misprinted ``>=``);
* continuity in ν at 0.5, and the paper's Jacobi scheme against the exact
  solution for a ≪ 1.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from theory import existence, solve

FOUR_OVER_PI = 4.0 / math.pi

# open interval, clustered at both edges
P_IN = np.concatenate([-(1 - np.logspace(-12, -1, 12)), np.linspace(-0.9, 0.9, 19),
                       1 - np.logspace(-1, -12, 12)])
# bonded zone |p| > 1, from just outside the edge to very far
P_OUT = np.concatenate([1 + np.logspace(-12, 6, 19), -(1 + np.logspace(-12, 6, 19))])


def _a(v0_over_c: float) -> float:
    return math.tan(math.pi * abs(v0_over_c) / 2)


# ---------------------------------------------------------------------------
# the paper's nu = 0.5 closed forms, written out independently
# ---------------------------------------------------------------------------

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


# ---------------------------------------------------------------------------
# invalid input: a clear ValueError naming the parameter
# ---------------------------------------------------------------------------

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


BAD_EXISTENCE = [
    ("max_abs_v0_over_c", (float("nan"),), {}, "tau_r_over_g"),
    ("max_abs_v0_over_c", (0.5,), dict(nu=0.7), "nu"),
    ("max_abs_v0_over_c", (0.5,), dict(nu=float("nan")), "nu"),
    ("max_abs_v0_over_c", (0.5,), dict(sigma_r_over_g=float("inf")), "sigma_r_over_g"),
    ("is_admissible", (1.0, 0.5), {}, "v0_over_c"),
    ("is_admissible", (float("nan"), 0.5), {}, "v0_over_c"),
    ("is_admissible", (0.1, float("nan")), {}, "tau_r_over_g"),
    ("is_admissible", (0.1, 0.5), dict(nu=-0.1), "nu"),
    ("margin", (-1.2, 0.5), {}, "v0_over_c"),
    ("margin", (0.1, float("-inf")), {}, "tau_r_over_g"),
    ("margin", (0.1, 0.5), dict(nu=0.51), "nu"),
]


@pytest.mark.parametrize("fn,args,kwargs,name", BAD_EXISTENCE,
                         ids=[f"{f}-{n}-{i}" for i, (f, _, _, n) in enumerate(BAD_EXISTENCE)])
def test_existence_rejects_bad_parameters(fn, args, kwargs, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        getattr(existence, fn)(*args, **kwargs)


# ---------------------------------------------------------------------------
# nu = 0.5: the closed forms, at the edges
# ---------------------------------------------------------------------------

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


# ---------------------------------------------------------------------------
# every nu: finite fields at the edges and the side conditions by our own quadrature
# ---------------------------------------------------------------------------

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


@pytest.mark.parametrize("nu", [0.0, 0.35, 0.5])
def test_jacobi_matches_exact_for_small_zone(nu):
    """The paper's Jacobi scheme (few terms suffice for a ≪ 1) against the exact solution."""
    v, tau, sig = 0.02, 0.5, 0.1
    ex = solve(nu=nu, v0_over_c=v, tau_r_over_g=tau, sigma_r_over_g=sig, method="exact")
    ja = solve(nu=nu, v0_over_c=v, tau_r_over_g=tau, sigma_r_over_g=sig, method="jacobi")
    p = np.linspace(-0.9, 0.9, 19)
    for name in ("psi", "phi"):
        e, j = np.asarray(getattr(ex, name)(p)), np.asarray(getattr(ja, name)(p))
        assert np.all(np.isfinite(j))
        assert np.max(np.abs(e - j)) <= 1e-3 * np.max(np.abs(e)), name


@pytest.mark.parametrize("v", [1e-4, 0.999, -0.999])
@pytest.mark.parametrize("nu", [0.0, 0.5])
def test_jacobi_finite_at_edges(nu, v):
    sol = solve(nu=nu, v0_over_c=v, tau_r_over_g=0.5, sigma_r_over_g=0.1, method="jacobi")
    for name in ("phi", "psi", "ux_over_dx", "uz_over_dx"):
        assert np.all(np.isfinite(np.asarray(getattr(sol, name)(P_IN)))), name
    for name in ("sigma_over_g", "tau_over_g"):
        assert np.all(np.isfinite(np.asarray(getattr(sol, name)(P_OUT)))), name


# ---------------------------------------------------------------------------
# the existence boundary
# ---------------------------------------------------------------------------

TAUS = [0.0, 1e-8, 1e-3, 0.1, 0.5, 1.0, FOUR_OVER_PI - 1e-3, FOUR_OVER_PI - 1e-7]


@pytest.mark.parametrize("tau", TAUS)
def test_incompressible_boundary_against_brentq(tau):
    got = existence.max_abs_v0_over_c(tau, nu=0.5)
    want = max_abs_closed(tau)
    assert math.isfinite(got) and 0.0 <= got <= 1.0
    # 1e-8 absolute: near the nose (τ → 4/π) the boundary |V0/c| → 0 and the
    # general (every-nu) bisection in theory.existence is good to ~4e-9 there
    assert abs(got - want) <= 1e-7 * want + 1e-8, (got, want)


def test_boundary_closes_at_four_over_pi():
    """At τ_r/G = 4/π itself the two branches merge at |V0/c| = 0 (float 4/π is above 4/π)."""
    assert max_abs_closed(FOUR_OVER_PI) == 0.0
    # theory's every-nu boundary ends its search at |V0/c| ~ 1e-6 (see report): allow that
    assert 0.0 <= existence.max_abs_v0_over_c(FOUR_OVER_PI, nu=0.5) <= 2e-6
    assert existence.is_admissible(1e-3, FOUR_OVER_PI, nu=0.5) is False


@pytest.mark.parametrize("tau", [FOUR_OVER_PI + 1e-9, 2.0, 1e6])
@pytest.mark.parametrize("nu", [0.0, 0.3, 0.5])
def test_no_wave_beyond_four_over_pi(tau, nu):
    """Beyond τ_r/G = 4/π no wave exists: a clean 0 / False / −|V0/c|, never NaN."""
    assert existence.max_abs_v0_over_c(tau, nu=nu) == 0.0
    for v in (0.1, -0.1, 0.999):
        assert existence.is_admissible(v, tau, nu=nu) is False
        m = existence.margin(v, tau, nu=nu)
        assert math.isfinite(m) and m < 0


@pytest.mark.parametrize("nu", [0.0, 1e-9, 0.2, 0.46, 0.5 - 1e-9, 0.5])
def test_boundary_finite_and_monotone_for_every_nu(nu):
    taus = np.array([0.0, 0.05, 0.3, 0.8, 1.2, FOUR_OVER_PI - 1e-4])
    vals = np.asarray(existence.max_abs_v0_over_c(taus, nu=nu, sigma_r_over_g=0.1), float)
    assert np.all(np.isfinite(vals)) and np.all((vals >= 0) & (vals <= 1))
    assert np.all(np.diff(vals) <= 1e-9), vals  # more shear, fewer admissible speeds
    if nu >= 0.5 - 1e-9:
        np.testing.assert_allclose(vals, [max_abs_closed(t) for t in taus], rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("tau", [0.0, 0.5, 1.2])
def test_margin_consistent_with_admissibility_near_edges(tau):
    bound = max_abs_closed(tau)
    for v in (1e-4, 0.5 * bound, 0.999, -0.999, -1e-4):
        m = existence.margin(v, tau, nu=0.5)
        assert math.isfinite(m)
        np.testing.assert_allclose(m, bound - abs(v), atol=1e-7)
        if abs(m) > 1e-6:
            assert existence.is_admissible(v, tau, nu=0.5) == (m > 0)


# ---------------------------------------------------------------------------
# NaN positions: propagate as NaN or a ValueError naming p/eta; never 0, never IndexError
# ---------------------------------------------------------------------------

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
