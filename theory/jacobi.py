"""The paper's Jacobi-polynomial scheme (Eqs. jacobi_exp -- Coeff_chi), n terms.

The complex SIE ``-m chi - (i/pi) PV int chi/(u - p) du = g(p)`` is solved
with the truncated expansion

    chi_n(p) = sum_{j=0}^{n-1} c_j w(p) P_j^(xi, zeta)(p),
    w(p) = (1-p)^xi (1+p)^zeta,   xi = -1/2 - i omega,  zeta = -1/2 + i omega.

Because ``-m - i cot(pi xi) = 0`` and
``(1/pi) PV int w P_j^(xi,zeta)(t)/(t - x) dt
= cot(pi xi) w(x) P_j^(xi,zeta)(x) - P_{j-1}^(-xi,-zeta)(x)/(2 sin pi xi)``,
projecting the SIE on ``P_k^(-xi,-zeta)`` with the weight ``1/w`` gives
(Eq. Coeff_chi)

    (i/(2 sin pi xi)) theta_k(-xi, -zeta) c_{k+1} = F_k
        = int_{-1}^{1} P_k^(-xi,-zeta)(x) g(x)/w(x) dx,

and the side condition ``int chi = i pi V0/(a c)`` gives
``c_0 theta_0(xi, zeta) = i pi V0/(a c)`` with
``theta_0(xi, zeta) = Gamma(xi+1)Gamma(zeta+1) = pi/cosh(pi omega)``.
(The paper prints this as "theta_0(xi,zeta) = i pi V0/(ac)"; see
``docs/theory.md``.)

Numerics. The Jacobi parameters are complex, so the polynomials are generated
by the three-term recurrence with complex coefficients, and the projections
``F_k`` (bilinear, not Hermitian, products) by the trapezoidal rule in
``u = 2 atanh(x)``: there ``dx/w(x) = exp(-i omega u) sech^3(u/2)/2 du`` and
the integrand is analytic in the strip ``|Im u| < pi - alpha`` (poles of
``g`` at ``x = +-i/a``), so the rule converges geometrically,
error ~ ``exp(-2 pi (pi - alpha)/h)``. The tractions ``|p| > 1`` are the RHS
of Eq. governingSIE with the Cauchy integral of ``chi_n`` taken by the same
rule (``1 < |p| < 4``) or by its Laurent series of moments (``|p| >= 4``).
"""
from __future__ import annotations

import cmath
import math

import numpy as np
from scipy.special import loggamma

from .exact import WeightedAntiderivative, rhs_coefficients
from .params import WaveParameters

__all__ = ["jacobi_polynomials", "jacobi_norm", "coefficients", "estimated_error", "ConvergenceWarning",
           "MAX_TERMS", "JacobiField"]

#: n-term truncation errors above this trigger a :class:`ConvergenceWarning`.
CONVERGENCE_TOL = 1e-6


def jacobi_polynomials(n_max: int, alpha: complex, beta: complex, x):
    """Values ``P_0..P_{n_max}`` of Jacobi polynomials with complex parameters.

    Three-term recurrence (DLMF 18.9.1-2), valid for complex ``alpha, beta``
    away from the exceptional values ``alpha + beta = -2, -3, ...``.

    Returns
    -------
    ndarray, shape ``(n_max + 1,) + x.shape``, complex.

    Examples
    --------
    >>> import numpy as np
    >>> P = jacobi_polynomials(2, 0.0, 0.0, np.array([0.5]))   # Legendre
    >>> np.allclose(P[:, 0], [1.0, 0.5, -0.125])
    True
    """
    x = np.asarray(x, dtype=float)
    al, be = complex(alpha), complex(beta)
    out = np.empty((n_max + 1,) + x.shape, dtype=complex)
    out[0] = 1.0
    if n_max == 0:
        return out
    out[1] = (al + 1) + (al + be + 2) * (x - 1) / 2
    for n in range(2, n_max + 1):
        s = 2 * n + al + be
        c1 = 2 * n * (n + al + be) * (s - 2)
        c2 = (s - 1) * (al * al - be * be)
        c3 = (s - 1) * s * (s - 2)
        c4 = 2 * (n + al - 1) * (n + be - 1) * s
        out[n] = ((c2 + c3 * x) * out[n - 1] - c4 * out[n - 2]) / c1
    return out


def jacobi_norm(k: int, alpha: complex, beta: complex) -> complex:
    """``theta_k(alpha, beta) = int P_k^2 (1-x)^alpha (1+x)^beta dx`` (bilinear).

    ``2^(a+b+1)/(2k+a+b+1) Gamma(k+a+1)Gamma(k+b+1)/(k! Gamma(k+a+b+1))``;
    for ``k = 0`` the form ``2^(a+b+1) Gamma(a+1)Gamma(b+1)/Gamma(a+b+2)`` is
    used (it is regular at ``a + b = -1``).
    """
    al, be = complex(alpha), complex(beta)
    if k == 0:
        lg = loggamma(al + 1) + loggamma(be + 1) - loggamma(al + be + 2)
        return complex(2 ** (al + be + 1) * np.exp(lg))
    lg = loggamma(k + al + 1) + loggamma(k + be + 1) - loggamma(k + 1.0) - loggamma(k + al + be + 1)
    return complex(2 ** (al + be + 1) / (2 * k + al + be + 1) * np.exp(lg))


def _trapezoid_nodes(strip: float, decay: float, h_max: float = 0.1, tol_exp: float = 40.0, degree: int = 0):
    """Nodes/weights of the trapezoidal rule on the real u-line.

    ``strip``: analyticity half-width; ``decay``: integrand ~ exp(-decay |u|);
    ``degree``: the integrand carries a polynomial of this degree in
    ``x = tanh(u/2)``. On the line ``Im u = d`` that polynomial grows like
    ``ρ(d)^degree`` with ``ρ(d) = tan(d/2) + sec(d/2)`` (the Bernstein ellipse
    through ``x = i tan(d/2)``), so the error ``~ exp(−2πd/h) ρ(d)^degree``
    is ``e^{−tol_exp}`` for ``h = max_d 2πd/(tol_exp + degree·ln ρ(d))``.
    """
    d = np.linspace(1e-3, 1.0, 400) * min(strip, 0.999 * math.pi)
    h_poly = np.max(2 * math.pi * d / (tol_exp + degree * np.log(np.tan(d / 2) + 1 / np.cos(d / 2))))
    h = min(h_max, h_poly)
    umax = tol_exp / decay
    n = int(math.ceil(umax / h))
    u = h * np.arange(-n, n + 1)
    return u, np.full(u.shape, h)


class ConvergenceWarning(UserWarning):
    """The requested number of Jacobi terms does not reach the target accuracy (see :func:`estimated_error`)."""


#: Largest n_terms accepted (the cost of the projections grows like n²).
MAX_TERMS = 2048


def estimated_error(params: WaveParameters, n_terms: int) -> float:
    """Truncation error estimate ``tan(α/4)^n`` of the n-term expansion (relative, weighted by √(1−p²)).

    The right-hand side has poles at ``p = ±i/a``, on the Bernstein ellipse
    ``ρ = cot(α/4)`` (docs/theory.md §5; fitted rates agree to < 1 %).

    Examples
    --------
    >>> from theory.params import WaveParameters
    >>> float(f"{estimated_error(WaveParameters(0.35, 0.1, 0.5), 8):.2g}")
    1.5e-09
    """
    return float(math.tan(params.alpha / 4) ** n_terms)


def coefficients(params: WaveParameters, n_terms: int) -> np.ndarray:
    """Coefficients ``c_0..c_{n-1}`` of the n-term expansion (Eq. Coeff_chi).

    Converges for any ``n_terms <= MAX_TERMS`` (the quadrature step shrinks with
    the polynomial degree); ValueError naming ``n_terms`` above.
    """
    if n_terms > MAX_TERMS:
        raise ValueError(f"n_terms: at most {MAX_TERMS} Jacobi terms are supported, got {n_terms!r}")
    xi, zeta, om, a = params.xi, params.zeta, params.omega, params.a
    a0, a1 = rhs_coefficients(params)
    c = np.zeros(n_terms, dtype=complex)
    # side condition: c_0 theta_0(xi, zeta) = i pi V0/(a c)
    c[0] = 1j * math.pi * params.v0_over_c / a / jacobi_norm(0, xi, zeta)
    if n_terms == 1:
        return c
    u, wt = _trapezoid_nodes(math.pi - params.alpha, 1.5, degree=n_terms - 2)
    x = np.tanh(u / 2)
    g = (a0 + a1 * x) / (1 + a * a * x * x)
    # dx / w(x) = exp(-i omega u) sech^3(u/2) / 2 du
    dens = wt * np.exp(-1j * om * u) / (2 * np.cosh(u / 2) ** 3) * g
    P = jacobi_polynomials(n_terms - 2, -xi, -zeta, x)
    F = P @ dens
    s = cmath.sin(math.pi * xi)
    for k in range(n_terms - 1):
        c[k + 1] = F[k] * 2 * s / (1j * jacobi_norm(k, -xi, -zeta))
    return c


class JacobiField:
    """Fields of the n-term Jacobi approximation (used by :func:`theory.solve`)."""

    method = "jacobi"

    def __init__(self, params: WaveParameters, n_terms: int):
        self.params = params
        self.n_terms = n_terms
        self.c = coefficients(params, n_terms)
        err = estimated_error(params, n_terms)
        if err > CONVERGENCE_TOL:
            import warnings

            warnings.warn(f"n_terms: {n_terms} Jacobi terms are not converged at |V0/c| = {params.abs_v0_over_c:g} "
                          f"(estimated error tan(alpha/4)^n = {err:.1e} > {CONVERGENCE_TOL:g}); use more terms "
                          f"or method='exact'", ConvergenceWarning, stacklevel=4)
        self._anti = None
        self._moments = None

    def smooth(self, p):
        """``sum c_j P_j^(xi,zeta)(p)`` (so that ``chi_n = w * smooth``)."""
        pr = self.params
        P = jacobi_polynomials(self.n_terms - 1, pr.xi, pr.zeta, np.asarray(p, dtype=float))
        return np.tensordot(self.c, P, axes=1)

    def chi(self, p):
        from .exact import weight

        return weight(p, self.params.omega) * self.smooth(p)

    @property
    def antiderivative(self) -> WeightedAntiderivative:
        if self._anti is None:
            self._anti = WeightedAntiderivative(self.smooth, self.params.omega, math.pi)
        return self._anti

    # Cauchy integral I(p) = (1/pi) int chi_n(t)/(t - p) dt for |p| > 1 -------
    def _nodes(self):
        # h = 0.2: 1e-13 relative against h = 0.1 over nu, V0/c and 1 < |p| < 4
        u, wt = _trapezoid_nodes(math.pi, 0.5, h_max=0.2)
        t = np.tanh(u / 2)
        dens = wt * np.exp(1j * self.params.omega * u) / (2 * np.cosh(u / 2)) * self.smooth(t)
        return u, t, dens

    def _cauchy_quad(self, p, chunk=2000):
        u, t, dens = self._nodes()
        # t - p = (t -+ 1) - (p -+ 1) with t - 1 = -2/(1 + e^u), t + 1 = 2/(1 + e^-u):
        # exact near the edges, where tanh(u/2) - p would lose all digits
        with np.errstate(over="ignore"):
            tm1 = -2.0 / (1.0 + np.exp(u))
            tp1 = 2.0 / (1.0 + np.exp(-u))
        out = np.empty(p.shape, dtype=complex)
        for i in range(0, p.size, chunk):
            pp = p[i : i + chunk]
            pos = (pp > 0)[:, None]
            diff = np.where(pos, tm1[None, :] - (pp - 1)[:, None], tp1[None, :] - (pp + 1)[:, None])
            out[i : i + chunk] = (dens[None, :] / diff).sum(axis=1)
        return out / math.pi

    def _cauchy_laurent(self, p, n_mom=40):
        if self._moments is None:
            _, t, dens = self._nodes()
            self._moments = np.array([(dens * t ** k).sum() for k in range(n_mom)])
        inv = 1.0 / p
        acc = np.zeros(p.shape, dtype=complex)
        for mk in self._moments[::-1]:  # -(1/pi) sum M_k / p^(k+1)
            acc = acc * inv + mk
        return -acc * inv / math.pi

    def tractions(self, p):
        pr = self.params
        p = np.asarray(p, dtype=float).ravel()
        far = np.abs(p) >= 4
        if self._moments is None:
            self._cauchy_laurent(np.array([4.0]))
        I = np.empty(p.shape, dtype=complex)
        I[far] = self._cauchy_laurent(p[far])
        I[~far] = self._cauchy_quad(p[~far])
        k1, k2, a, r = pr.k1, pr.k2, pr.a, pr.v0_over_c
        with np.errstate(invalid="ignore"):
            q = 1 + a * a * p * p
            # RHS of Eq. governingSIE with Phi = Psi = 0 outside the zone;
            # written with 1/p so that p = +-inf gives the finite limit
            tau = pr.tau_r_over_g + 2 * k1 * (q * I.imag + a * r * p)
            sig = pr.sigma_r_over_g - 2 * k2 * r + 2 * k1 * q * I.real
        inf = ~np.isfinite(p)
        if inf.any():
            # limits p -> +-inf from the Laurent series: q I -> -(a^2/pi)(M0 p + M1) ...
            # linear terms cancel by the side condition (Im M0 = pi V0/(a c), Re M0 = 0)
            lim = -(a * a / math.pi) * self._moments[1]
            tau[inf] = pr.tau_r_over_g + 2 * k1 * lim.imag
            sig[inf] = pr.sigma_r_over_g - 2 * k2 * r + 2 * k1 * lim.real
        return sig.reshape(p.shape), tau.reshape(p.shape)
