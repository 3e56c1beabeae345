"""The paper's Jacobi scheme (theory.jacobi) against independent references.

* recurrence vs scipy.special.eval_jacobi (real parameters);
* bilinear orthogonality with complex parameters vs QUADPACK and the closed
  norm theta_k;
* convergence of solve(method="jacobi") to the exact Riemann--Hilbert
  solution. Rate: the error decays geometrically, ~ tan(alpha/4)^n
  (rho = cot(alpha/4) is the Bernstein ellipse through the poles +-i/a of g),
  for any number of terms up to MAX_TERMS (a ConvergenceWarning beyond the
  estimated accuracy), and finite up to the edges |V0/c| -> 0 and -> 1.
"""
import math
import warnings

import numpy as np
import pytest
from scipy import integrate
from scipy.special import eval_jacobi

from theory import solve
from theory.jacobi import MAX_TERMS, ConvergenceWarning, coefficients, jacobi_norm, jacobi_polynomials
from theory.params import WaveParameters

# several tests use deliberately few terms (the convergence study itself)
pytestmark = pytest.mark.filterwarnings("ignore::theory.jacobi.ConvergenceWarning")


def test_recurrence_matches_scipy_for_real_parameters():
    x = np.linspace(-1, 1, 41)
    for al, be in [(0.5, -0.5), (-0.3, 1.7), (2.0, 0.0)]:
        P = jacobi_polynomials(12, al, be, x)
        for n in range(13):
            assert np.allclose(P[n].real, eval_jacobi(n, al, be, x), rtol=1e-12, atol=1e-12)
            assert np.all(P[n].imag == 0)


@pytest.mark.parametrize("omega", [0.0, 0.06, math.log(3) / (2 * math.pi)])
def test_complex_orthogonality_and_norm(omega):
    """int P_j P_k (1-x)^(-xi)(1+x)^(-zeta) dx = theta_k(-xi,-zeta) delta_jk
    (bilinear), the weight being sqrt(1-x^2) exp(-2 i omega atanh x); by QUADPACK (QAWS)."""
    xi, zeta = complex(-0.5, -omega), complex(-0.5, omega)
    n = 6

    def f(x, j, k, part):
        x = min(max(x, -1 + 1e-16), 1 - 1e-16)
        P = jacobi_polynomials(n, -xi, -zeta, np.array([x]))[:, 0]
        v = P[j] * P[k] * np.exp(-2j * omega * math.atanh(x))
        return getattr(v, part)

    for j, k in [(0, 0), (1, 1), (3, 3), (5, 5), (0, 2), (1, 4), (2, 5)]:
        val = complex(*(integrate.quad(f, -1, 1, args=(j, k, part), weight="alg", wvar=(0.5, 0.5),
                                       epsabs=1e-13, epsrel=1e-12, limit=200)[0] for part in ("real", "imag")))
        want = jacobi_norm(k, -xi, -zeta) if j == k else 0.0
        assert abs(val - want) < 1e-9, (j, k, val, want)


def test_theta0_is_pi_over_cosh():
    """theta_0(xi, zeta) = Gamma(1/2 - i w) Gamma(1/2 + i w) = pi / cosh(pi w) (reflection formula);
    the paper's line 'theta_0(xi,zeta) = i pi V0/(ac)' is the side condition c_0 theta_0 = i pi V0/(ac)."""
    for om in (0.0, 0.1, 0.17):
        assert jacobi_norm(0, complex(-0.5, -om), complex(-0.5, om)) == pytest.approx(
            math.pi / math.cosh(math.pi * om), rel=1e-14)
    pr = WaveParameters(0.3, -0.2, 0.5, 0.1)
    c = coefficients(pr, 3)
    assert c[0] * jacobi_norm(0, pr.xi, pr.zeta) == pytest.approx(1j * math.pi * pr.v0_over_c / pr.a, rel=1e-14)


def _err(nu, r, n, tau=0.5, sig=0.1):
    p = np.linspace(-0.999, 0.999, 801)
    wt = np.sqrt(1 - p * p)
    ex = solve(nu, r, tau, sig)
    ja = solve(nu, r, tau, sig, method="jacobi", n_terms=n)
    scale = np.max(np.abs(ex.chi(p) * wt))
    return np.max(np.abs((ja.chi(p) - ex.chi(p)) * wt)) / scale, ex, ja


@pytest.mark.parametrize("nu", [0.2, 0.35, 0.5])
@pytest.mark.parametrize("r", [0.1, -0.25])
def test_converges_geometrically_to_exact(nu, r):
    """Weighted max error of chi decreases with n at the rate ~ tan(alpha/4) per term,
    and is < 1e-9 relative at n = 16 for alpha <= pi/4."""
    alpha = math.pi * abs(r)
    errs = [_err(nu, r, n)[0] for n in (2, 4, 6, 8, 10, 12, 16)]
    assert all(e2 < e1 for e1, e2 in zip(errs, errs[1:]))
    assert errs[-1] < 1e-9
    rate = (errs[4] / errs[1]) ** (1 / 6)  # per term, between n = 4 and n = 10
    assert rate == pytest.approx(math.tan(alpha / 4), rel=0.35)


def test_paper_claim_two_terms_suffice_for_small_a():
    """Paper: for a << 1 two terms suffice (checked at nu = 0.5 against the exact result).
    At alpha = pi/10 (a = 0.158) the n = 2 error is ~1% of max|chi sqrt(1-p^2)|, and it
    shrinks like a^2 (~ tan(alpha/4)^2)."""
    e10 = _err(0.5, 0.1, 2)[0]
    e40 = _err(0.5, 0.025, 2)[0]
    assert e10 < 0.02
    assert e40 < 1e-3
    assert e10 / e40 == pytest.approx((math.tan(math.pi / 40) / math.tan(math.pi / 160)) ** 2, rel=0.2)


@pytest.mark.parametrize("nu,r", [(0.2, 0.1), (0.35, -0.3)])
def test_jacobi_side_conditions_displacements_and_stresses(nu, r):
    """Jacobi: side conditions hold exactly for any n (c_0 only); u_x ends at 0/1; tractions
    and displacements converge to the exact ones."""
    err, ex, ja = _err(nu, r, 14)
    i_phi, i_psi = ja.side_integrals()
    target = math.pi * r / ja.params.a
    assert abs(i_phi) < 1e-12 * abs(target) and abs(i_psi - target) < 1e-12 * abs(target)
    p = np.linspace(-1, 1, 401)
    assert np.max(np.abs(ja.ux_over_dx(p) - ex.ux_over_dx(p))) < 1e-8
    assert np.max(np.abs(ja.uz_over_dx(p) - ex.uz_over_dx(p))) < 1e-8
    q = np.concatenate([-np.logspace(5, 1e-3, 80), np.logspace(1e-3, 5, 80), [np.inf]])
    wq = np.sqrt(1 - 1 / q ** 2)
    scale = abs(r) / ja.params.a
    assert np.max(np.abs(ja.sigma_over_g(q) - ex.sigma_over_g(q)) * wq) < 1e-7 * scale
    assert np.max(np.abs(ja.tau_over_g(q) - ex.tau_over_g(q)) * wq) < 1e-7 * scale


# open interval, clustered at both edges
P_IN = np.concatenate([-(1 - np.logspace(-12, -1, 12)), np.linspace(-0.9, 0.9, 19),
                       1 - np.logspace(-1, -12, 12)])


# bonded zone |p| > 1, from just outside the edge to very far
P_OUT = np.concatenate([1 + np.logspace(-12, 6, 19), -(1 + np.logspace(-12, 6, 19))])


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
