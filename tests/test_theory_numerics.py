"""Numerical edges of theory (issue 13 §3): Jacobi for any n, |V0/c| -> 1, values at the edges, limits.

References: the exact Riemann–Hilbert solution (theory.solve, method="exact") for
the Jacobi scheme; the ν = 0.5 closed forms (theory.incompressible) for the
displacements near |V0/c| = 1; the documented conventions for the edge values.
"""
import math
import time
import warnings

import numpy as np
import pytest

from theory import existence as ex
from theory import incompressible, solve
from theory.jacobi import MAX_TERMS, ConvergenceWarning

P = np.linspace(-1, 1, 2003)[1:-1]


@pytest.mark.parametrize("n", [100, 128, 256])
@pytest.mark.parametrize("alpha", [math.pi / 10, math.pi / 2])
def test_jacobi_converges_for_large_n(n, alpha):
    """n = 100..256 terms: the Jacobi solution equals the exact one to rounding (was 0.24 at n = 128)."""
    r = alpha / math.pi
    wt = np.sqrt(1 - P * P)
    ref = solve(0.35, r, 0.5, 0.1).chi(P) * wt
    got = solve(0.35, r, 0.5, 0.1, method="jacobi", n_terms=n).chi(P) * wt
    # 1e-13: n·1e-16 rounding of the projections (observed ≤ 2.4e-14 at n = 256)
    assert np.max(np.abs(got - ref)) < 1e-13 * np.max(np.abs(ref))


def test_jacobi_convergence_warning_and_limit():
    with pytest.warns(ConvergenceWarning, match="^n_terms"):
        solve(0.35, 0.5, 0.5, 0.1, method="jacobi", n_terms=4)  # tan(π/8)^4 = 0.03
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)
        solve(0.35, 0.1, 0.5, 0.1, method="jacobi", n_terms=12)  # tan(π/40)^12 = 3e-14: converged
    with pytest.raises(ValueError, match="^n_terms"):
        solve(0.35, 0.1, 0.5, method="jacobi", n_terms=MAX_TERMS + 1)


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


def test_tip_zone_limits():
    with pytest.raises(ValueError, match="^tip_zone"):
        ex.is_admissible(0.1, 0.5, 0.35, tip_zone=1e-17)  # was a bare ZeroDivisionError
    with pytest.raises(ValueError, match="^tip_zone"):
        ex.max_abs_v0_over_c(0.5, 0.35, tip_zone=0.0)
    assert isinstance(ex.is_admissible(0.1, 0.5, 0.35, tip_zone=1e-15, condition="both"), bool)


@pytest.mark.parametrize("nu", [0.0, 0.35, 0.5])
def test_max_abs_stays_below_one_and_closes_at_4_over_pi(nu):
    for tau in (0.0, 1e-9, 3e-6):
        m = ex.max_abs_v0_over_c(tau, nu, 0.0)
        assert 0.9 < m < 1.0
    assert ex.max_abs_v0_over_c(4 / np.pi, nu) == 0.0
