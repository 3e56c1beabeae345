"""Public entry point: :func:`solve` returns a :class:`Solution` with all interface fields.

Coordinates: ``p = tan(eta/2)/tan(alpha/2)``; the detached zone is ``|p| < 1``
(``|eta| < alpha``), the sticking interface ``|p| > 1``. V0 points to +x and
the unit slip ``dx > 0`` is along +x; ``v0_over_c`` is signed, its sign is the
branch ('+' : c/V0 > 0, wave moving along V0; '-' : against it).

Ahead of the wave is ``eta > alpha`` (``p > 1``) on the '+' branch and
``eta < -alpha`` (``p < -1``) on the '-' branch; ``u_x = 0`` ahead and
``u_x = dx`` behind on both branches.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from .params import WaveParameters

__all__ = ["solve", "Solution"]

_METHODS = ("exact", "jacobi")


def _nan_passes_through(method):
    """Wrap a field method of ``p`` so that a NaN position gives NaN, never a number.

    A NaN coordinate usually comes from a NaN time or position upstream; turning
    it into 0 (or an index error in the displacement tables) would hide that.
    """

    @functools.wraps(method)
    def wrapper(self, p):
        p = np.asarray(p, dtype=float)
        bad = np.isnan(p)
        if not bad.any():
            return method(self, p)
        out = np.array(method(self, np.where(bad, 0.0, p)))
        out[bad] = complex(np.nan, np.nan) if np.iscomplexobj(out) else np.nan
        return out

    return wrapper


class Solution:
    """Interface fields of one steady detachment wave.

    Do not construct directly; use :func:`solve`.

    Attributes
    ----------
    params : WaveParameters
    method : str
        ``"exact"`` or ``"jacobi"``.
    n_terms : int or None
        Number of Jacobi terms (``None`` for the exact solution).
    """

    def __init__(self, params: WaveParameters, field, method: str, n_terms=None):
        self.params = params
        self.method = method
        self.n_terms = n_terms
        self._field = field

    def __repr__(self):
        p = self.params
        extra = f", n_terms={self.n_terms}" if self.n_terms else ""
        return (
            f"Solution(nu={p.nu}, v0_over_c={p.v0_over_c}, tau_r_over_g={p.tau_r_over_g}, "
            f"sigma_r_over_g={p.sigma_r_over_g}, method={self.method!r}{extra})"
        )

    # ------------------------------------------------------------ velocities
    @_nan_passes_through
    def chi(self, p):
        """``chi = Phi + i Psi`` for ``|p| < 1``; 0 for ``|p| > 1``; nan at ``|p| = 1``."""
        p = np.asarray(p, dtype=float)
        out = np.zeros(p.shape, dtype=complex)
        inside = np.abs(p) < 1
        out[inside] = self._field.chi(p[inside])
        out[np.abs(p) == 1] = complex(np.nan, np.nan)  # both Φ and Ψ are singular there
        return out

    def phi(self, p):
        """Paper's ``Phi(p) = u_z'/(c (1 + a^2 p^2))`` (zero where the interface sticks)."""
        return self.chi(p).real

    def psi(self, p):
        """Paper's ``Psi(p) = u_x'/(c (1 + a^2 p^2))`` (zero where the interface sticks)."""
        return self.chi(p).imag

    @_nan_passes_through
    def ux_velocity_over_v0(self, p):
        """``u_x'/V0 = (c/V0)(1 + a^2 p^2) Psi(p)`` (>= 0 on an admissible wave)."""
        p = np.asarray(p, dtype=float)
        with np.errstate(invalid="ignore", over="ignore"):
            out = self.params.c_over_v0 * (1 + self.params.a ** 2 * p * p) * self.psi(p)
        return np.where(np.abs(p) > 1, 0.0, out)

    @_nan_passes_through
    def uz_velocity_over_v0(self, p):
        """``u_z'/V0 = (c/V0)(1 + a^2 p^2) Phi(p)``."""
        p = np.asarray(p, dtype=float)
        with np.errstate(invalid="ignore", over="ignore"):
            out = self.params.c_over_v0 * (1 + self.params.a ** 2 * p * p) * self.phi(p)
        return np.where(np.abs(p) > 1, 0.0, out)

    # ------------------------------------------------------------ tractions
    def _tractions(self, p):
        p = np.asarray(p, dtype=float)
        sig = np.zeros(p.shape)
        tau = np.zeros(p.shape)
        out = np.abs(p) > 1
        s, t = self._field.tractions(p[out])
        sig[out], tau[out] = s, t
        edge = np.abs(p) == 1
        sig[edge] = np.nan
        tau[edge] = np.nan
        return sig, tau

    @_nan_passes_through
    def sigma_over_g(self, p):
        """Normal traction ``sigma/G`` for ``|p| > 1`` (RHS of Eq. governingSIE); 0 inside."""
        return self._tractions(p)[0]

    @_nan_passes_through
    def tau_over_g(self, p):
        """Shear traction ``tau/G`` for ``|p| > 1`` (RHS of Eq. governingSIE); 0 inside."""
        return self._tractions(p)[1]

    # ------------------------------------------------------------ displacements
    def _u(self, p, part="complex"):
        return self._field.antiderivative(np.asarray(p, dtype=float), part)

    @property
    def _disp_scale(self):
        # du/dp = -(2a/k) (Phi or Psi),  k dx = 2 pi |V0/c|
        return self.params.a / (math.pi * self.params.abs_v0_over_c)

    @_nan_passes_through
    def ux_over_dx(self, p):
        """``u_x/dx``: 0 ahead of the wave, 1 behind it (constant for ``|p| > 1``)."""
        p = np.asarray(p, dtype=float)
        start = 1.0 if self.params.sign > 0 else 0.0  # value at p = -1
        out = start - self._disp_scale * self._u(p, "imag")
        # ends are fixed by Eq. slipBC (the integral reaches them to ~1e-15)
        out = np.where(p <= -1, start, np.where(p >= 1, 1.0 - start, out))
        return out

    @_nan_passes_through
    def uz_over_dx(self, p):
        """``u_z/dx``: 0 at both edges of the detached zone and outside it."""
        p = np.asarray(p, dtype=float)
        out = -self._disp_scale * self._u(p, "real")
        return np.where(np.abs(p) >= 1, 0.0, out)

    # ------------------------------------------------------------ eta-based
    def _p(self, eta):
        eta = np.asarray(eta, dtype=float)
        if np.any(np.abs(eta) > np.pi):
            raise ValueError("eta: must lie in [-pi, pi]")
        return self.params.p_from_eta(eta)

    def phi_eta(self, eta):
        return self.phi(self._p(eta))

    def psi_eta(self, eta):
        return self.psi(self._p(eta))

    def ux_velocity_over_v0_eta(self, eta):
        return self.ux_velocity_over_v0(self._p(eta))

    def uz_velocity_over_v0_eta(self, eta):
        return self.uz_velocity_over_v0(self._p(eta))

    def sigma_over_g_eta(self, eta):
        return self.sigma_over_g(self._p(eta))

    def tau_over_g_eta(self, eta):
        return self.tau_over_g(self._p(eta))

    def ux_over_dx_eta(self, eta):
        return self.ux_over_dx(self._p(eta))

    def uz_over_dx_eta(self, eta):
        return self.uz_over_dx(self._p(eta))

    # ------------------------------------------------------------ checks
    def side_integrals(self):
        """``(int Phi, int Psi)`` over (-1, 1) as represented by this solution."""
        tot = self._field.antiderivative.total
        return tot.real, tot.imag


def solve(
    nu: float,
    v0_over_c: float,
    tau_r_over_g: float,
    sigma_r_over_g: float = 0.0,
    method: str = "exact",
    n_terms: int = 8,
) -> Solution:
    """Solve the detachment-wave singular integral equations.

    Parameters
    ----------
    nu : float
        Poisson ratio in [0, 0.5].
    v0_over_c : float
        Signed ``V0/c``, ``0 < |V0/c| < 1``; positive is the '+' branch.
    tau_r_over_g, sigma_r_over_g : float
        Remote shear and normal stress over the shear modulus.
    method : {"exact", "jacobi"}
        Closed-form Riemann--Hilbert solution, or the paper's truncated
        Jacobi-polynomial expansion with ``n_terms`` terms.
    n_terms : int
        Number of Jacobi terms ``c_0 .. c_{n-1}`` (``method="jacobi"`` only).

    Returns
    -------
    Solution

    Examples
    --------
    >>> sol = solve(nu=0.35, v0_over_c=0.1, tau_r_over_g=0.5, sigma_r_over_g=0.1)
    >>> bool(sol.ux_velocity_over_v0(0.0) > 0)
    True
    >>> float(sol.ux_over_dx(1.0)), float(sol.ux_over_dx(-1.0))
    (0.0, 1.0)
    """
    params = WaveParameters(nu, v0_over_c, tau_r_over_g, sigma_r_over_g)
    if method == "exact":
        from .exact import ExactField

        return Solution(params, ExactField(params), "exact")
    if method == "jacobi":
        if isinstance(n_terms, bool) or not isinstance(n_terms, (int, np.integer)) or n_terms < 1:
            raise ValueError(f"n_terms: must be a positive integer, got {n_terms!r}")
        from .jacobi import JacobiField

        return Solution(params, JacobiField(params, int(n_terms)), "jacobi", int(n_terms))
    raise ValueError(f"method: must be one of {_METHODS}, got {method!r}")
