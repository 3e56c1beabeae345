"""Exact (Riemann--Hilbert) solution of the detachment-wave SIEs for every nu.

The coupled singular integral equations (paper Eq. governingSIE, divided by
``2 k1 (1 + a^2 p^2)``) read, with ``chi = Phi + i Psi``,

    -m chi(p) - (i/pi) PV int_{-1}^{1} chi(u) du / (u - p) = g(p),
    g(p) = (A0 + A1 p) / (1 + a^2 p^2),
    A0 = -tau_r/(2 k1 G) - i (2 k2 V0/c - sigma_r/G)/(2 k1),   A1 = -a V0/c,

with the side condition ``int chi = i pi V0/(a c)``. Its solution, unbounded
at both ends (derivation in ``docs/theory.md``), is

    chi(p) = K w(p) (b0 + b1 p) / (1 + a^2 p^2),
    w(p) = (1-p)^xi (1+p)^zeta = exp(i omega u) / sqrt(1-p^2),  u = 2 atanh(p),
    K = i cosh(pi omega) sqrt(1+a^2),
    b0 = -cosh(omega alpha) A1/a^2 - (i/a) sinh(omega alpha) A0,
    b1 =  cosh(omega alpha) A0     - (i/a) sinh(omega alpha) A1,

and the interface tractions for ``|p| > 1`` (the RHS of Eq. governingSIE
there) are, with ``s = 1/p``,

    sigma/G =  2 k1 sqrt(1+a^2) Im T(p),   tau/G = -2 k1 sqrt(1+a^2) Re T(p),
    T(p) = X(p) B(p) = exp(2 i omega atanh(s)) (b0 s + b1) / sqrt(1 - s^2),
    (evaluated with ``p -+ 1`` near the edges for full relative accuracy)

``X(z) = (z-1)^xi (z+1)^zeta`` being the canonical function.
At ``nu = 0.5`` these reduce to the paper's Eqs. incomp_velocities and
incomp_stresses.

Displacements come from ``du_x/dp = -(2a/k) Psi``, ``du_z/dp = -(2a/k) Phi``;
the antiderivative ``U(p) = int_{-1}^p chi`` is not elementary for
``omega != 0`` (an incomplete beta function with complex parameters), so
:class:`WeightedAntiderivative` evaluates it with piecewise Chebyshev
interpolation in ``u = 2 atanh(p)``, where the integrand
``exp(i omega u) h(tanh(u/2)) / (2 cosh(u/2))`` is smooth and analytic in a
strip (relative accuracy ~1e-13).
"""
from __future__ import annotations

import math

import numpy as np

from .params import WaveParameters

__all__ = [
    "rhs_coefficients",
    "solution_coefficients",
    "chi",
    "weight",
    "smooth_factor",
    "tractions",
    "WeightedAntiderivative",
    "ExactField",
]


def rhs_coefficients(params: WaveParameters) -> tuple[complex, complex]:
    """``(A0, A1)`` with ``g(p) = g1 - i g2 = (A0 + A1 p)/(1 + a^2 p^2)``."""
    k1, k2 = params.k1, params.k2
    r = params.v0_over_c
    a0 = complex(-params.tau_r_over_g / (2 * k1), -(2 * k2 * r - params.sigma_r_over_g) / (2 * k1))
    a1 = complex(-params.a * r, 0.0)
    return a0, a1


def solution_coefficients(params: WaveParameters) -> tuple[complex, complex, complex]:
    """``(K, b0, b1)`` of ``chi = K w(p)(b0 + b1 p)/(1 + a^2 p^2)``."""
    a, alpha, om = params.a, params.alpha, params.omega
    a0, a1 = rhs_coefficients(params)
    ch, sh = math.cosh(om * alpha), math.sinh(om * alpha) / a
    b0 = -ch * a1 / (a * a) - 1j * sh * a0
    b1 = ch * a0 - 1j * sh * a1
    kk = 1j * math.cosh(math.pi * om) * math.sqrt(1 + a * a)
    return kk, b0, b1


def smooth_factor(p, params: WaveParameters):
    """``h(p) = chi(p)/w(p) = K (b0 + b1 p)/(1 + a^2 p^2)`` (analytic near [-1, 1])."""
    kk, b0, b1 = solution_coefficients(params)
    p = np.asarray(p, dtype=float)
    return kk * (b0 + b1 * p) / (1 + params.a ** 2 * p * p)


def weight(p, omega: float):
    """``w(p) = (1-p)^xi (1+p)^zeta = exp(2 i omega atanh p)/sqrt(1-p^2)``."""
    p = np.asarray(p, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        # (1-p)(1+p), not 1-p*p: keeps full relative accuracy as |p| -> 1
        return np.exp(2j * omega * np.arctanh(p)) / np.sqrt((1 - p) * (1 + p))


def edge_root_and_log(p):
    """For real ``|p| > 1``: ``sqrt(1 - 1/p^2)`` and ``ln|(p+1)/(p-1)|``, accurate near ``|p| = 1``.

    Near the edges ``p -+ 1`` is exact in floating point, whereas ``1 - s^2``
    with ``s = 1/p`` would lose digits; far away (and at ``p = +-inf``) the
    ``s = 1/p`` form is used."""
    p = np.asarray(p, dtype=float)
    near = np.abs(p) <= 2
    with np.errstate(divide="ignore", invalid="ignore"):
        s = 1.0 / p
        root = np.where(
            near,
            np.sqrt(np.abs((p - 1) * (p + 1))) / np.abs(p),
            np.sqrt((1 - s) * (1 + s)),
        )
        log = np.where(
            near,
            np.log(np.abs(p + 1)) - np.log(np.abs(p - 1)),
            2 * np.arctanh(s),
        )
    return s, root, log


def chi(p, params: WaveParameters):
    """``chi(p) = Phi(p) + i Psi(p)`` for ``|p| < 1`` (complex array)."""
    return weight(p, params.omega) * smooth_factor(p, params)


def tractions(p, params: WaveParameters):
    """``(sigma/G, tau/G)`` on the sticking interface ``|p| > 1`` (``p = +-inf`` allowed)."""
    kk, b0, b1 = solution_coefficients(params)
    p = np.asarray(p, dtype=float)
    s, root, log = edge_root_and_log(p)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.exp(1j * params.omega * log) * (b0 * s + b1) / root
    f = 2 * params.k1 * math.sqrt(1 + params.a ** 2)
    return f * t.imag, -f * t.real


# ---------------------------------------------------------------------------
# antiderivative of chi = w h on [-1, p]
# ---------------------------------------------------------------------------
_NODES = 14  # Chebyshev points per panel
_UMAX = 40.0  # |u| beyond which tanh(u/2) == +-1 in double precision (tails analytic)


def _cheb_matrices(n):
    k = np.arange(n)
    x = np.cos(np.pi * (k + 0.5) / n)  # Chebyshev points of the first kind
    # values -> coefficients (discrete orthogonality)
    T = np.cos(np.outer(np.arange(n), np.pi * (k + 0.5) / n))
    inv = 2.0 / n * T
    inv[0] *= 0.5
    return x, inv


def _graded_panels(strip: float):
    """Left ends and widths of panels covering [−40, 40], width <= min(0.3, 0.4·dist to ±i·strip)."""
    edges = np.linspace(-_UMAX, _UMAX, int(math.ceil(2 * _UMAX / 0.3)) + 1)
    lo, hi = edges[:-1], edges[1:]
    for _ in range(200):
        near = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
        bad = (hi - lo) > 0.4 * np.hypot(near, strip)
        if not bad.any():
            break
        mid = np.where((lo < 0) & (hi > 0), 0.0, 0.5 * (lo + hi))
        lo = np.concatenate([lo[~bad], lo[bad], mid[bad]])
        hi = np.concatenate([hi[~bad], mid[bad], hi[bad]])
        order = np.argsort(lo, kind="stable")
        lo, hi = lo[order], hi[order]
    return np.ascontiguousarray(lo), np.ascontiguousarray(hi - lo)


class WeightedAntiderivative:
    """``U(p) = int_{-1}^{p} w(s) h(s) ds`` for smooth ``h``, vectorised over ``p``.

    In ``u = 2 atanh(s)``, ``w(s) ds = exp(i omega u) du / (2 cosh(u/2))``. The
    integrand is tabulated on panels of width ``min(0.3, 0.4 d)``, ``d`` the
    distance of the panel from the nearest complex singularity of ``h(tanh(u/2))``
    (at ``Re u = 0``, ``Im u = ±strip``; geometric grading towards ``u = 0``), each
    represented by a Chebyshev series that is integrated exactly; the tails
    ``|u| > 40`` are integrated analytically with ``h = h(+-1)``.

    Parameters
    ----------
    h : callable
        Vectorised ``h(s)`` returning complex values.
    omega : float
        Oscillation index of the weight.
    strip : float
        Half-width of the analyticity strip of the integrand in ``u``.
    """

    def __init__(self, h, omega: float, strip: float = math.pi):
        self.omega = float(omega)
        # panel width <= 0.4 x (distance to the nearest singularity): Bernstein
        # ellipse parameter >= 10, so 14 Chebyshev points give ~1e-14 relative.
        # The singularities of h(tanh(u/2)) are at Re u = 0, Im u = ±strip, so only
        # panels near u = 0 need to be narrow: they are graded geometrically towards
        # 0 and the panel count grows like log(1/strip), not 1/strip.
        self.left, self.widths = _graded_panels(float(strip))
        n_pan = len(self.left)
        self.n_pan = n_pan
        x, inv = _cheb_matrices(_NODES)
        uu = self.left[:, None] + 0.5 * self.widths[:, None] * (x[None, :] + 1.0)
        f = np.exp(1j * self.omega * uu) * h(np.tanh(uu / 2)) / (2 * np.cosh(uu / 2))
        coef = f @ inv.T  # (n_pan, n) Chebyshev coefficients on [-1, 1]
        icoef = np.polynomial.chebyshev.chebint(coef, axis=1, lbnd=-1) * (0.5 * self.widths[:, None])
        self._cre = np.ascontiguousarray(icoef.real.T)
        self._cim = np.ascontiguousarray(icoef.imag.T)
        # panel integrals (antiderivative at x = +1), cumulative offsets
        ones = np.ones(icoef.shape[1])
        panel = icoef @ ones
        self._h_lo = complex(np.asarray(h(np.array([-1.0])))[0])
        self._h_hi = complex(np.asarray(h(np.array([1.0])))[0])
        # tails: 1/(2 cosh(u/2)) = exp(-|u|/2) to 2e-18 relative beyond |u| = 40
        lo_tail = self._h_lo * np.exp(complex(-0.5, -self.omega) * _UMAX) / complex(0.5, self.omega)
        hi_tail = self._h_hi * np.exp(complex(-0.5, self.omega) * _UMAX) / complex(0.5, -self.omega)
        self._offset = lo_tail + np.concatenate([[0.0], np.cumsum(panel)[:-1]])
        self.total = complex(lo_tail + panel.sum() + hi_tail)

    def __call__(self, p, part: str = "complex"):
        """``U(p)``; ``part="real"`` or ``"imag"`` computes only that part (faster)."""
        p = np.asarray(p, dtype=float)
        with np.errstate(divide="ignore"):
            u = 2.0 * np.arctanh(np.clip(p, -1.0, 1.0))
        lo = u < -_UMAX
        hi = u > _UMAX
        mid = ~(lo | hi)
        full = mid.all()
        um = u if full else u[mid]
        idx = np.clip(np.searchsorted(self.left, um, side="right") - 1, 0, self.n_pan - 1)
        x = 2.0 * (um - self.left.take(idx)) / self.widths.take(idx) - 1.0
        x2 = 2.0 * x
        if part == "complex":
            vals = self._clenshaw(self._cre, idx, x, x2) + 1j * self._clenshaw(self._cim, idx, x, x2)
            vals += self._offset.take(idx)
        else:
            coef = self._cre if part == "real" else self._cim
            vals = self._clenshaw(coef, idx, x, x2)
            vals += getattr(self._offset, part).take(idx)
        if full:
            return vals
        out = np.empty(p.shape, dtype=vals.dtype)
        out[mid] = vals
        # tails (u = +-inf at p = +-1 gives exactly 0 and the total)
        ul, uh = u[lo], u[hi]
        el = np.zeros(ul.shape, dtype=complex)
        fin = np.isfinite(ul)
        el[fin] = np.exp(complex(0.5, self.omega) * ul[fin])
        eh = np.zeros(uh.shape, dtype=complex)
        fin = np.isfinite(uh)
        eh[fin] = np.exp(complex(-0.5, self.omega) * uh[fin])
        tl = self._h_lo * el / complex(0.5, self.omega)
        th = self.total - self._h_hi * eh / complex(0.5, -self.omega)
        if part != "complex":
            tl, th = getattr(tl, part), getattr(th, part)
        out[lo] = tl
        out[hi] = th
        return out

    @staticmethod
    def _clenshaw(coef, idx, x, x2):
        # coef: (n_coef, n_pan) real; per-point panel index idx
        n = coef.shape[0]
        b2 = np.zeros(x.shape)
        b1 = coef[n - 1].take(idx)
        for j in range(n - 2, 0, -1):
            b1, b2 = coef[j].take(idx) + x2 * b1 - b2, b1
        return coef[0].take(idx) + x * b1 - b2


class ExactField:
    """Exact fields for one parameter set (used by :func:`theory.solve`)."""

    method = "exact"

    def __init__(self, params: WaveParameters):
        self.params = params
        self._anti = None

    def chi(self, p):
        return chi(p, self.params)

    def tractions(self, p):
        return tractions(p, self.params)

    @property
    def antiderivative(self) -> WeightedAntiderivative:
        if self._anti is None:
            pr = self.params
            # nearest singularity of h(tanh(u/2)): tanh(u/2) = +-i/a  <=>  Im u = +-(pi - alpha)
            strip = min(math.pi, math.pi - pr.alpha)
            self._anti = WeightedAntiderivative(
                lambda s: smooth_factor(s, pr), pr.omega, strip
            )
        return self._anti
