"""nu = 0.5 closed forms (theory.incompressible) checked against QUADPACK, and errata.

At nu = 0.5 sqrt(1-p^2) Phi and sqrt(1-p^2) Psi are smooth, so QUADPACK's
algebraic weight (QAWS, weight (1-s)^(-1/2)(1+s)^(-1/2)) and Cauchy weight
(QAWC) integrate the closed forms independently of their antiderivatives.
"""
import math

import numpy as np
import pytest
from scipy import integrate

from theory import incompressible as inc

TOL = dict(epsabs=1e-14, epsrel=1e-13, limit=200)


def _smooth(f):
    """F(s) = f(s) sqrt(1 - s^2), continued to s = +-1 (QAWS samples the end points)."""
    def F(s):
        s = min(max(s, -1 + 1e-15), 1 - 1e-15)
        return f(s) * math.sqrt((1 - s) * (1 + s))
    return F


def _pv(f, p):
    """(1/pi) PV int_{-1}^{1} f(s)/(s-p) ds for f = F(s)/sqrt(1-s^2), F smooth.

    Subtract F(p): int F(p)/(sqrt(1-s^2)(s-p)) = 0 for |p| < 1 (Chebyshev identity),
    the rest is a regular integral with the algebraic weight."""
    F = _smooth(f)
    Fp = F(p)
    g = lambda s: (F(s) - Fp) / (s - p) if s != p else 0.0
    val = integrate.quad(g, -1, 1, weight="alg", wvar=(-0.5, -0.5), points=None, **TOL)[0]
    return val / math.pi


def _int_alg(f, lo, hi):
    """int_lo^hi f(s) ds with f = F/sqrt(1-s^2), handled by QAWS on the full interval."""
    F = _smooth(f)
    assert lo == -1
    if hi == 1:
        return integrate.quad(F, -1, 1, weight="alg", wvar=(-0.5, -0.5), **TOL)[0]
    return integrate.quad(lambda s: F(s) / math.sqrt(1 - s), -1, hi, weight="alg", wvar=(-0.5, 0), **TOL)[0]


@pytest.mark.parametrize("r", [0.1, -0.1, 0.6, -0.6])
@pytest.mark.parametrize("tau,sig", [(0.5, 0.1), (1.3, -0.2)])
def test_closed_forms_satisfy_decoupled_sie(r, tau, sig):
    """At nu = 0.5 (k1 = 1, k2 = 0) Eq. governingSIE reads
    (1/pi) PV int Psi/(s-p) = -(tau_r/2G + a (V0/c) p)/(1+a^2 p^2) and
    (1/pi) PV int Phi/(s-p) = -(sigma_r/G)/(2 (1+a^2 p^2)); checked by QUADPACK."""
    a = math.tan(math.pi * abs(r) / 2)
    for p in (-0.8, 0.0, 0.33, 0.9):
        q = 1 + a * a * p * p
        lhs_psi = _pv(lambda s: float(inc.psi(s, r, tau)), p)
        lhs_phi = _pv(lambda s: float(inc.phi(s, r, sig)), p)
        assert lhs_psi == pytest.approx(-(tau / 2 + a * r * p) / q, rel=1e-11, abs=1e-12)
        assert lhs_phi == pytest.approx(-sig / (2 * q), rel=1e-11, abs=1e-12)


@pytest.mark.parametrize("r", [0.2, -0.2])
def test_side_conditions(r):
    """int Psi = pi V0/(a c), int Phi = 0 (Eq. sideCondition) by QAWS."""
    a = math.tan(math.pi * abs(r) / 2)
    ipsi = _int_alg(lambda s: float(inc.psi(s, r, 0.7)), -1, 1)
    iphi = _int_alg(lambda s: float(inc.phi(s, r, 0.3)), -1, 1)
    assert ipsi == pytest.approx(math.pi * r / a, rel=1e-12)
    assert abs(iphi) < 1e-12


@pytest.mark.parametrize("r", [0.15, -0.15, 0.7, -0.7])
def test_stresses_equal_sie_rhs(r):
    """sigma/G and tau/G (Eq. incomp_stresses) equal the RHS of Eq. governingSIE
    for |p| > 1, with the regular Cauchy integral of the closed-form velocities by QAWS."""
    tau, sig = 0.9, 0.25
    a = math.tan(math.pi * abs(r) / 2)
    for p in (-20.0, -1.05, 1.3, 4.0):
        q = 1 + a * a * p * p
        Fpsi = _smooth(lambda x: float(inc.psi(x, r, tau)))
        Fphi = _smooth(lambda x: float(inc.phi(x, r, sig)))
        i_psi = integrate.quad(lambda s: Fpsi(s) / (s - p), -1, 1,
                               weight="alg", wvar=(-0.5, -0.5), **TOL)[0] / math.pi
        i_phi = integrate.quad(lambda s: Fphi(s) / (s - p), -1, 1,
                               weight="alg", wvar=(-0.5, -0.5), **TOL)[0] / math.pi
        assert inc.tau_over_g(p, r, tau) == pytest.approx(tau + 2 * (q * i_psi + a * r * p), rel=1e-10)
        assert inc.sigma_over_g(p, r, sig) == pytest.approx(sig + 2 * q * i_phi, rel=1e-10)


def _displacements_by_quadrature(r, tau, sig, p):
    """start - (a/(pi |V0/c|)) int_{-1}^{p} (Psi, Phi) ds  (du/dp = -(2a/k) Psi, k dx = 2 pi |V0/c|)."""
    a = math.tan(math.pi * abs(r) / 2)
    sc = a / (math.pi * abs(r))
    ipsi = _int_alg(lambda s: float(inc.psi(s, r, tau)), -1, p)
    iphi = _int_alg(lambda s: float(inc.phi(s, r, sig)), -1, p)
    start = 1.0 if r > 0 else 0.0
    return start - sc * ipsi, -sc * iphi


@pytest.mark.parametrize("r", [0.1, -0.1, 0.5, -0.5])
def test_displacements_are_integrals_of_velocities(r):
    """u_x, u_z closed forms = integrals of Psi, Phi; u_x = 0 ahead / 1 behind, u_z = 0 at edges."""
    tau, sig = 0.6, 0.2
    for p in (-0.99, -0.4, 0.0, 0.5, 0.97):
        ux, uz = _displacements_by_quadrature(r, tau, sig, p)
        assert float(inc.ux_over_dx(p, r, tau)) == pytest.approx(ux, abs=1e-11)
        assert float(inc.uz_over_dx(p, r, sig)) == pytest.approx(uz, abs=1e-11)
    ahead, behind = (1.0, -1.0) if r > 0 else (-1.0, 1.0)
    assert float(inc.ux_over_dx(ahead, r, tau)) == pytest.approx(0.0, abs=1e-15)
    assert float(inc.ux_over_dx(behind, r, tau)) == pytest.approx(1.0, abs=1e-15)
    assert float(inc.uz_over_dx(1.0, r, sig)) == 0.0 and float(inc.uz_over_dx(-1.0, r, sig)) == 0.0


# --- the formulas as printed in the paper (c signed) ----------------------------

def _paper_uz(p, r, sig):  # Eq. incomp_uz with c/V0 signed
    a = math.tan(math.pi * abs(r) / 2)
    return -(1 / r) / (2 * math.pi) * sig * math.atanh(a * math.sqrt(1 - p * p) / math.sqrt(1 + a * a))


def _paper_ux_minus(p, r, tau):  # Eq. incomp_disp_x_M with c/V0 signed
    a = math.tan(math.pi * abs(r) / 2)
    at = math.atan(p * math.sqrt(1 + a * a) / math.sqrt(1 - p * p))
    ath = math.atanh(a * math.sqrt(1 - p * p) / math.sqrt(1 + a * a))
    return (at - (1 / r) * tau / 2 * ath) / math.pi + 0.5


def _paper_ux_plus(p, r, tau):  # Eq. incomp_disp_x_P with c/V0 signed
    a = math.tan(math.pi * abs(r) / 2)
    at = math.atan(p * math.sqrt(1 + a * a) / math.sqrt(1 - p * p))
    ath = math.atanh(a * math.sqrt(1 - p * p) / math.sqrt(1 + a * a))
    return -(at + (1 / r) * tau / 2 * ath) / math.pi + 0.5


def test_erratum_incomp_uz_and_disp_x_M_need_speed_abs_c():
    """Erratum: Eqs. incomp_uz and incomp_disp_x_M hold only with c read as |c|.

    On the '-' branch (c/V0 < 0) the printed formulas with signed c disagree with
    the integral of the paper's own velocities; with |c| they agree. On the '+'
    branch signed c and |c| coincide and the printed formulas hold."""
    tau, sig = 0.6, 0.2
    p = 0.3
    r = -0.2
    ux, uz = _displacements_by_quadrature(r, tau, sig, p)
    assert abs(_paper_uz(p, r, sig) - uz) > 1e-3          # printed, signed c: wrong
    assert _paper_uz(p, -r, sig) == pytest.approx(uz, abs=1e-11)     # |c|: right
    assert abs(_paper_ux_minus(p, r, tau) - ux) > 1e-3
    assert _paper_ux_minus(p, r, tau) != pytest.approx(ux, abs=1e-3)
    # with |c|, i.e. 1/|r|:
    a = math.tan(math.pi * abs(r) / 2)
    at = math.atan(p * math.sqrt(1 + a * a) / math.sqrt(1 - p * p))
    ath = math.atanh(a * math.sqrt(1 - p * p) / math.sqrt(1 + a * a))
    assert (at - tau / (2 * abs(r)) * ath) / math.pi + 0.5 == pytest.approx(ux, abs=1e-11)
    # '+' branch: printed formula holds
    ux_p, uz_p = _displacements_by_quadrature(0.2, tau, sig, p)
    assert _paper_ux_plus(p, 0.2, tau) == pytest.approx(ux_p, abs=1e-11)
    assert _paper_uz(p, 0.2, sig) == pytest.approx(uz_p, abs=1e-11)


def test_closed_form_symmetries():
    """Phi is odd in p; Psi's V0 part is even and its tau part odd (Eq. incomp_velocities);
    u_z'= 0 at eta = 0 for any V0, c (paper, Fig. velZ)."""
    p = np.linspace(-0.9, 0.9, 19)
    assert np.allclose(inc.phi(p, 0.3, 0.2), -inc.phi(-p, 0.3, 0.2), rtol=0, atol=1e-15)
    assert float(inc.phi(0.0, -0.7, 0.5)) == 0.0
    even = inc.psi(p, 0.3, 0.0)
    assert np.allclose(even, even[::-1], rtol=1e-15)


def test_erratum_matrix_form_rhs():
    """Erratum: Eq. governingSIE_matrix prints the first RHS entry as
    -tau_r/(2 k1 G (1+a^2 p^2)) - 2 a V0/c. The paper's own nu = 0.5 solution
    satisfies the scalar Eq. governingSIE, whose division by 2 k1 (1+a^2 p^2)
    gives -(tau_r/(2 k1 G) + a (V0/c) p)/(1+a^2 p^2); the PV integral (QUADPACK)
    of the closed-form Psi matches the latter and not the printed matrix entry."""
    r, tau = 0.2, 0.5
    a = math.tan(math.pi * r / 2)
    for p in (-0.5, 0.3):
        lhs = _pv(lambda s: float(inc.psi(s, r, tau)), p)
        q = 1 + a * a * p * p
        assert lhs == pytest.approx(-(tau / 2 + a * r * p) / q, rel=1e-11)
        assert abs(lhs - (-tau / (2 * q) - 2 * a * r)) > 1e-2
