"""Exact Riemann--Hilbert solution (theory.exact via theory.solve) checked independently.

Independent references used here:
* QUADPACK (``scipy.integrate.quad``, QAWC Cauchy weight and QAGS) for the
  principal-value integrals of the SIE, the side conditions, the tractions
  (RHS of Eq. governingSIE for |p| > 1) and the displacements;
* the paper's nu = 0.5 closed forms (theory.incompressible, a separate
  implementation of Eqs. incomp_*).
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy import integrate

from theory import incompressible as inc
from theory import solve
from theory.exact import rhs_coefficients

QK = dict(epsabs=1e-15, epsrel=1e-13, limit=200)
warnings_filter = pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
pytestmark = warnings_filter


def _chi_dv(sol, v):
    cache = sol.__dict__.setdefault("_test_cache", {})
    val = cache.get(v)
    if val is None:
        val = cache[v] = _chi_dv_eval(sol, v)
    return val


def _chi_dv_eval(sol, v):
    """chi(p) dp/dv at p = tanh(v/2), from sol.chi.

    ``dp/dv = (1 - p^2)/2``. For |v| > 8, where 1 - p^2 computed from the
    rounded p loses digits, the smooth factor h = chi/w is taken from sol.chi
    and w dp/dv is written exactly as exp(i omega v)/(2 cosh(v/2))."""
    p = math.tanh(v / 2)
    if abs(v) <= 8:
        return complex(sol.chi(np.array([p]))[0]) * (1 - p * p) / 2
    p = math.copysign(min(abs(p), math.tanh(18.0)), v)
    w = np.exp(2j * sol.params.omega * math.atanh(p)) / math.sqrt((1 - p) * (1 + p))
    h = complex(sol.chi(np.array([p]))[0]) / w
    return np.exp(1j * sol.params.omega * v) / (2 * math.cosh(v / 2)) * h


def cauchy_pv(sol, p):
    """(1/pi) PV int_{-1}^{1} chi(u)/(u - p) du by QUADPACK in v = 2 atanh(u).

    1/(u - p) = cosh(v/2) cosh(vp/2) / sinh((v - vp)/2): the pole is handled by
    QAWC on [vp - 1, vp + 1] (weight 1/(v - vp)) and QAGS elsewhere."""
    vp = 2 * math.atanh(p)

    def kern(v):
        return _chi_dv(sol, v) * math.cosh(v / 2) * math.cosh(vp / 2)

    out = 0j
    for part, fac in (("real", 1.0), ("imag", 1j)):
        def fc(v):
            d = v - vp
            return getattr(kern(v), part) * (d / math.sinh(d / 2) if d else 2.0)

        def fr(v):
            return getattr(kern(v), part) / math.sinh((v - vp) / 2)

        i1 = integrate.quad(fc, vp - 1, vp + 1, weight="cauchy", wvar=vp, epsabs=1e-15, epsrel=1e-13)[0]
        i2 = integrate.quad(fr, vp - 90, vp - 1, **QK)[0]
        i3 = integrate.quad(fr, vp + 1, vp + 90, **QK)[0]
        out += fac * (i1 + i2 + i3)
    return out / math.pi


def quad_chi(sol, lo_v, hi_v):
    re = integrate.quad(lambda v: _chi_dv(sol, v).real, lo_v, hi_v, **QK)[0]
    im = integrate.quad(lambda v: _chi_dv(sol, v).imag, lo_v, hi_v, **QK)[0]
    return complex(re, im)


GRID_NU = [0.0, 0.2, 0.35, 0.46, 0.5]
GRID_R = [0.05, -0.05, 0.3, -0.3, 0.8, -0.8]
STRESSES = [(0.5, 0.1), (1.2, -0.3), (0.0, 0.4)]


@pytest.mark.parametrize("nu", GRID_NU)
@pytest.mark.parametrize("r", GRID_R)
def test_sie_residual_by_quadpack(nu, r):
    """Residual of -m chi - (i/pi) PV int chi/(u-p) - g at interior points < 1e-9
    (relative to |g| + |chi|), PV integral by QUADPACK QAWC."""
    tau, sig = STRESSES[(GRID_NU.index(nu) + GRID_R.index(r)) % 3]
    sol = solve(nu, r, tau, sig)
    a0, a1 = rhs_coefficients(sol.params)
    a = sol.params.a
    for p in (-0.97, 0.41):
        g = (a0 + a1 * p) / (1 + a * a * p * p)
        c = complex(sol.chi(np.array([p]))[0])
        res = -sol.params.m * c - 1j * cauchy_pv(sol, p) - g
        assert abs(res) < 1e-9 * (abs(g) + abs(c)), (nu, r, p, abs(res))


def test_rhs_matches_scalar_sie():
    """g1 - i g2 built from the scalar Eq. governingSIE divided by 2 k1 (1 + a^2 p^2)
    (not the matrix form, whose first entry prints -2 a V0/c)."""
    sol = solve(0.3, 0.2, 0.7, 0.15)
    pr = sol.params
    a0, a1 = rhs_coefficients(pr)
    p = 0.37
    q = 1 + pr.a ** 2 * p ** 2
    g1 = -(pr.tau_r_over_g / (2 * pr.k1) + pr.a * pr.v0_over_c * p) / q
    g2 = (2 * pr.k2 * pr.v0_over_c - pr.sigma_r_over_g) / (2 * pr.k1 * q)
    assert abs((a0 + a1 * p) / q - (g1 - 1j * g2)) < 1e-15


@pytest.mark.parametrize("nu", GRID_NU)
@pytest.mark.parametrize("r", [0.05, -0.3, 0.8])
def test_side_conditions(nu, r):
    """int Phi = 0 and int Psi = pi V0/(a c) (Eq. sideCondition) to 1e-12 relative
    to int |chi| (the quadrature's own scale), by QUADPACK and by the solution's
    own antiderivative."""
    sol = solve(nu, r, 0.6, 0.25)
    target = math.pi * r / sol.params.a
    tot = quad_chi(sol, -90, 0) + quad_chi(sol, 0, 90)
    l1 = integrate.quad(lambda v: abs(_chi_dv(sol, v)), -90, 90, **QK)[0]
    assert abs(tot.real) < 1e-12 * l1
    assert abs(tot.imag - target) < 1e-12 * l1
    i_phi, i_psi = sol.side_integrals()
    assert abs(i_phi) < 1e-12 * abs(target)
    assert abs(i_psi - target) < 1e-12 * abs(target)


@settings(max_examples=40, deadline=None)
@given(
    nu=st.floats(0.0, 0.5),
    r=st.floats(0.01, 0.95) | st.floats(-0.95, -0.01),
    tau=st.floats(-3, 3),
    sig=st.floats(-3, 3),
)
def test_side_conditions_property(nu, r, tau, sig):
    """Property: for any admissible input the side conditions (Eq. sideCondition,
    exact values) hold to 1e-12 for the solution's own quadrature of chi."""
    sol = solve(nu, r, tau, sig)
    target = math.pi * r / sol.params.a
    i_phi, i_psi = sol.side_integrals()
    scale = abs(target) + abs(sol.params.tau_r_over_g) / sol.params.a + abs(sig) / sol.params.a
    assert abs(i_phi) < 1e-12 * scale
    assert abs(i_psi - target) < 1e-12 * scale


@pytest.mark.parametrize("r", [0.05, -0.05, 0.3, -0.3, 0.8, -0.8])
def test_nu_half_equals_closed_forms(r):
    """At nu = 0.5 the exact solution equals the paper's closed forms to 1e-12
    (Eqs. incomp_velocities, incomp_stresses, incomp_uz, incomp_disp_x_P/M with |c|)."""
    tau, sig = 0.8, 0.16
    sol = solve(0.5, r, tau, sig)
    p = np.linspace(-0.999, 0.999, 999)
    wt = np.sqrt(1 - p * p)  # remove the edge singularity so that 1e-12 is meaningful
    assert np.max(np.abs((sol.phi(p) - inc.phi(p, r, sig)) * wt)) < 1e-12
    assert np.max(np.abs((sol.psi(p) - inc.psi(p, r, tau)) * wt)) < 1e-12 * abs(r / sol.params.a)
    q = np.concatenate([-np.logspace(6, 1e-4, 300), np.logspace(1e-4, 6, 300), [np.inf, -np.inf]])
    wq = np.sqrt(1 - 1 / q ** 2)
    scale = abs(r) / sol.params.a
    assert np.max(np.abs(sol.sigma_over_g(q) - inc.sigma_over_g(q, r, sig)) * wq) < 1e-12 * scale
    assert np.max(np.abs(sol.tau_over_g(q) - inc.tau_over_g(q, r, tau)) * wq) < 1e-12 * scale
    p = np.linspace(-1, 1, 1001)
    assert np.max(np.abs(sol.ux_over_dx(p) - inc.ux_over_dx(p, r, tau))) < 1e-12
    assert np.max(np.abs(sol.uz_over_dx(p) - inc.uz_over_dx(p, r, sig))) < 1e-12


@pytest.mark.parametrize("r", [0.1, -0.4])
def test_continuity_as_nu_to_half(r):
    """nu = 0.5 - 1e-9 differs from the nu = 0.5 closed forms by O(1e-9) only
    (omega ~ 1e-9/pi): no jump of branch or normalisation at nu -> 0.5-."""
    sol = solve(0.5 - 1e-9, r, 0.7, 0.2)
    p = np.linspace(-0.99, 0.99, 201)
    wt = np.sqrt(1 - p * p)
    scale = abs(r) / sol.params.a
    assert np.max(np.abs((sol.psi(p) - inc.psi(p, r, 0.7)) * wt)) < 1e-7 * scale
    assert np.max(np.abs((sol.phi(p) - inc.phi(p, r, 0.2)) * wt)) < 1e-7 * scale
    assert np.max(np.abs(sol.ux_over_dx(p) - inc.ux_over_dx(p, r, 0.7))) < 1e-7
    q = np.array([-50.0, -1.5, 1.2, 7.0])
    assert np.max(np.abs(sol.tau_over_g(q) - inc.tau_over_g(q, r, 0.7))) < 1e-7 * scale


@pytest.mark.parametrize("nu,r", [(0.0, 0.3), (0.35, -0.05), (0.2, -0.8), (0.46, 0.8)])
def test_tractions_equal_sie_rhs_by_quadrature(nu, r):
    """sigma/G, tau/G for |p| > 1 equal the RHS of Eq. governingSIE there
    (Phi = Psi = 0 outside), with the (regular) Cauchy integral by QUADPACK."""
    tau, sig = 0.9, 0.3
    sol = solve(nu, r, tau, sig)
    pr = sol.params
    for p in (-6.0, -1.3, 1.02, 3.0, 40.0):
        re = integrate.quad(lambda v: (_chi_dv(sol, v) / (math.tanh(v / 2) - p)).real, -90, 90, **QK)[0]
        im = integrate.quad(lambda v: (_chi_dv(sol, v) / (math.tanh(v / 2) - p)).imag, -90, 90, **QK)[0]
        i_phi, i_psi = re / math.pi, im / math.pi
        q = 1 + pr.a ** 2 * p * p
        tau_rhs = tau + 2 * pr.k1 * (q * i_psi + pr.a * r * p)
        sig_rhs = sig - 2 * pr.k2 * r + 2 * pr.k1 * q * i_phi
        scale = abs(r) / pr.a + abs(tau)
        assert abs(sol.tau_over_g(p) - tau_rhs) < 1e-9 * scale, (p, sol.tau_over_g(p), tau_rhs)
        assert abs(sol.sigma_over_g(p) - sig_rhs) < 1e-9 * scale, (p, sol.sigma_over_g(p), sig_rhs)


@pytest.mark.parametrize("nu", [0.0, 0.35, 0.5])
@pytest.mark.parametrize("r", [0.1, -0.1, 0.7, -0.7])
def test_displacements_are_integrals_of_velocities(nu, r):
    """u_x/dx and u_z/dx equal start - (a/(pi|V0/c|)) int_{-1}^p (Psi, Phi) by QUADPACK
    (du/dp = -(2a/k) Psi, k dx = 2 pi |V0/c|); u_x = 0 ahead of the wave and 1
    behind it on both branches, u_z = 0 at both edges."""
    sol = solve(nu, r, 0.5, 0.2)
    pr = sol.params
    scale = pr.a / (math.pi * abs(r))
    start = 1.0 if r > 0 else 0.0
    for p in (-0.999, -0.6, 0.0, 0.3, 0.95):
        u = quad_chi(sol, -90, 2 * math.atanh(p))
        assert abs(sol.ux_over_dx(p) - (start - scale * u.imag)) < 1e-10
        assert abs(sol.uz_over_dx(p) - (-scale * u.real)) < 1e-10
    # ends, both in p and in eta
    assert sol.ux_over_dx(-1.0) == start and sol.ux_over_dx(1.0) == 1 - start
    assert sol.uz_over_dx(-1.0) == 0 and sol.uz_over_dx(1.0) == 0
    # the interior quadrature approaches the ends continuously
    assert abs(sol.ux_over_dx(1 - 1e-15) - (1 - start)) < 1e-6
    assert abs(sol.uz_over_dx(1 - 1e-15)) < 1e-6
    alpha = pr.alpha
    ahead = 0.5 * (alpha + math.pi) * (1 if r > 0 else -1)
    assert sol.ux_over_dx_eta(ahead) == 0.0
    assert sol.ux_over_dx_eta(-ahead) == 1.0
    assert sol.ux_over_dx_eta(np.pi) in (0.0, 1.0) and sol.ux_over_dx_eta(-np.pi) in (0.0, 1.0)


def test_boundary_conditions_in_eta():
    """Velocities vanish where the interface sticks, tractions where it is detached (Eq. BCs)."""
    sol = solve(0.3, -0.25, 0.6, 0.2)
    alpha = sol.params.alpha
    eta = np.linspace(-np.pi, np.pi, 2001)
    inside = np.abs(eta) < alpha
    outside = np.abs(eta) > alpha
    assert np.all(sol.phi_eta(eta)[outside] == 0) and np.all(sol.psi_eta(eta)[outside] == 0)
    assert np.all(sol.sigma_over_g_eta(eta)[inside] == 0) and np.all(sol.tau_over_g_eta(eta)[inside] == 0)
    assert np.all(sol.ux_velocity_over_v0_eta(eta)[outside] == 0)
    assert np.all(np.abs(sol.sigma_over_g_eta(eta)[outside]) > 0)
    # eta and p evaluation agree inside
    e = eta[inside]
    p = np.tan(e / 2) / sol.params.a
    assert np.allclose(sol.psi_eta(e), sol.psi(p), rtol=1e-14, atol=0)
    with pytest.raises(ValueError, match="eta"):
        sol.phi_eta(4.0)


def test_dimensional_velocity_helper():
    """u_x'/V0 = (c/V0)(1 + a^2 p^2) Psi, u_z'/V0 likewise with Phi (definitions of Psi, Phi)."""
    sol = solve(0.25, -0.3, 0.4, 0.1)
    p = np.linspace(-0.9, 0.9, 7)
    q = 1 + sol.params.a ** 2 * p * p
    assert np.allclose(sol.ux_velocity_over_v0(p), (1 / -0.3) * q * sol.psi(p), rtol=1e-15)
    assert np.allclose(sol.uz_velocity_over_v0(p), (1 / -0.3) * q * sol.phi(p), rtol=1e-15)


def test_vectorised_shapes():
    sol = solve(0.35, 0.1, 0.5, 0.1)
    p = np.linspace(-0.9, 0.9, 12).reshape(3, 4)
    for f in (sol.phi, sol.psi, sol.ux_over_dx, sol.uz_over_dx, sol.sigma_over_g, sol.tau_over_g):
        assert f(p).shape == (3, 4)
    assert np.ndim(sol.phi(0.2)) == 0


@pytest.mark.parametrize("nu", [0.0, 0.35, 0.5])
def test_far_field_traction(nu):
    """At eta = pi (p = inf) the traction has the closed limit
    sigma/G = sqrt(1+a^2)[cosh(w alpha)(sigma_r/G - 2 k2 V0/c) + 2 k1 sinh(w alpha) V0/c]
    (so sigma = sigma_r sec(alpha/2) at nu = 0.5, not sigma_r: the paper's
    'sigma -> sigma_r far away' holds to O(a^2)); the limit is approached
    continuously (p = 1e8) and agrees with the Jacobi scheme's Laurent limit."""
    r, tau, sig = 0.3, 0.5, 0.1
    sol = solve(nu, r, tau, sig)
    pr = sol.params
    om, al, a = pr.omega, pr.alpha, pr.a
    want = math.sqrt(1 + a * a) * (math.cosh(om * al) * (sig - 2 * pr.k2 * r) + 2 * pr.k1 * math.sinh(om * al) * r)
    assert sol.sigma_over_g(np.inf) == pytest.approx(want, rel=1e-13)
    assert sol.sigma_over_g_eta(np.pi) == pytest.approx(want, rel=1e-13)
    assert sol.sigma_over_g(1e8) == pytest.approx(want, rel=1e-7)
    ja = solve(nu, r, tau, sig, method="jacobi", n_terms=20)
    assert ja.sigma_over_g(np.inf) == pytest.approx(want, rel=1e-9)
    assert ja.tau_over_g(np.inf) == pytest.approx(sol.tau_over_g(np.inf), rel=1e-9)
    if nu == 0.5:
        assert want == pytest.approx(sig / math.cos(al / 2), rel=1e-14)


@pytest.mark.parametrize("nu", [0.5, 0.3])
def test_full_relative_accuracy_next_to_the_edges(nu):
    """Fields keep full relative accuracy at |p| = 1 -+ 1e-13 (no 1 - p*p cancellation).

    Reference at nu = 0.5: the closed forms written with delta = |p| - 1 taken
    exactly (p^2 - 1 = delta (2 + delta)); for nu = 0.3: the leading singular
    behaviour is checked through chi (1-p^2)^(1/2) being continuous from a
    moderately close point (1e-6) to 1e-13, and the Jacobi scheme (n = 16)
    agreeing with the exact tractions at p = 1 + 1e-10."""
    r, tau, sig = 0.1, 0.5, 0.1
    sol = solve(nu, r, tau, sig)
    a = sol.params.a
    for sgn in (1.0, -1.0):
        d = 1e-13
        p_out = sgn * (1 + d)
        p_in = sgn * (1 - d)
        dd_out = abs(p_out) - 1  # exact in floating point
        dd_in = 1 - abs(p_in)
        if nu == 0.5:
            ref_sig = sig * abs(p_out) * math.sqrt(1 + a * a) / math.sqrt(dd_out * (2 + dd_out))
            assert sol.sigma_over_g(p_out) == pytest.approx(ref_sig, rel=1e-13)
            ref_psi = math.sqrt(1 + a * a) * (r / a - tau / 2 * p_in) / (
                math.sqrt(dd_in * (2 - dd_in)) * (1 + a * a * p_in * p_in))
            assert sol.psi(p_in) == pytest.approx(ref_psi, rel=1e-13)
        else:
            far = sgn * (1 - 1e-6)
            s_far = sol.chi(far) * math.sqrt(1e-6 * (2 - 1e-6))
            s_near = sol.chi(p_in) * math.sqrt(dd_in * (2 - dd_in))
            # |chi| sqrt(1-p^2) -> |h(+-1)| smoothly: the two differ by O(1e-6), not O(1e-3)
            assert abs(abs(s_near) - abs(s_far)) < 1e-5 * abs(s_far)
            ja = solve(nu, r, tau, sig, method="jacobi", n_terms=16)
            q = sgn * (1 + 1e-10)
            assert ja.tau_over_g(q) == pytest.approx(sol.tau_over_g(q), rel=1e-10)
            assert ja.sigma_over_g(q) == pytest.approx(sol.sigma_over_g(q), rel=1e-10)
