"""Closed-form interface fields for an incompressible body (nu = 0.5).

At ``nu = 0.5`` (``k1 = 1``, ``k2 = 0``, ``m = 0``) the two singular integral
equations (paper Eq. governingSIE) decouple and are inverted in closed form
(paper Eqs. incomp_velocities, incomp_stresses, incomp_uz, incomp_disp_x_P/M).
All functions are vectorised over ``p = tan(eta/2)/tan(alpha/2)``.

Conventions: ``v0_over_c`` is signed (its sign is the branch); V0 points to
+x, so ``dx`` (the unit slip, positive) is along +x and ``u_x/dx`` goes from 0
ahead of the wave to 1 behind it on both branches.

Errata (see ``docs/theory.md``): the paper's Eqs. incomp_uz and
incomp_disp_x_M hold only when ``c`` in them is read as the speed ``|c|``; the
functions below use the signed ``v0_over_c`` correctly, i.e. the factor that
multiplies the ``tanh^-1`` terms is ``|c/V0|``.
"""
from __future__ import annotations

import numpy as np

from ._validate import check_real
from .params import zone_half_width

__all__ = ["phi", "psi", "sigma_over_g", "tau_over_g", "uz_over_dx", "ux_over_dx"]


def _a(v0_over_c):
    return zone_half_width(v0_over_c)[1]


def _inside(p):
    p = np.asarray(p, dtype=float)
    # (1-p)(1+p) rather than 1-p*p: full relative accuracy as |p| -> 1
    return p, np.sqrt(np.clip((1.0 - p) * (1.0 + p), 0.0, None))


def _outside_root(p):
    """``sqrt(p^2 - 1)/|p|`` for ``|p| > 1``, accurate near ``|p| = 1`` and at ``p = +-inf``."""
    p = np.asarray(p, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / p
        return np.where(
            np.abs(p) <= 2,
            np.sqrt(np.abs((p - 1) * (p + 1))) / np.abs(p),
            np.sqrt((1 - inv) * (1 + inv)),
        )


def phi(p, v0_over_c: float, sigma_r_over_g: float = 0.0):
    """Normal-velocity function ``Phi(p) = u_z'/(c(1 + a^2 p^2))`` (Eq. incomp_velocities).

    ``Phi = -(sigma_r/2G) p sqrt(1+a^2) / (sqrt(1-p^2) (1+a^2 p^2))`` for ``|p| < 1``.

    Examples
    --------
    >>> float(phi(0.0, 0.1, 0.2))
    -0.0
    """
    a = _a(v0_over_c)
    s = check_real("sigma_r_over_g", sigma_r_over_g)
    p, q = _inside(p)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -0.5 * s * p * np.sqrt(1 + a * a) / (q * (1 + a * a * p * p))


def psi(p, v0_over_c: float, tau_r_over_g: float):
    """Tangential-velocity function ``Psi(p) = u_x'/(c(1 + a^2 p^2))`` (Eq. incomp_velocities).

    ``Psi = sqrt(1+a^2) [V0/(c a) - (tau_r/2G) p] / (sqrt(1-p^2)(1+a^2 p^2))``.
    """
    a = _a(v0_over_c)
    t = check_real("tau_r_over_g", tau_r_over_g)
    p, q = _inside(p)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(1 + a * a) * (v0_over_c / a - 0.5 * t * p) / (q * (1 + a * a * p * p))


def sigma_over_g(p, v0_over_c: float, sigma_r_over_g: float = 0.0):
    """Interface normal traction ``sigma/G`` for ``|p| > 1`` (Eq. incomp_stresses).

    ``sigma/sigma_r = |p| sqrt(1+a^2)/sqrt(p^2-1)``.
    """
    a = _a(v0_over_c)
    s = check_real("sigma_r_over_g", sigma_r_over_g)
    p = np.asarray(p, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        # |p|/sqrt(p^2-1) written via 1/p so that p = +-inf gives the limit
        return s * np.sqrt(1 + a * a) / _outside_root(p)


def tau_over_g(p, v0_over_c: float, tau_r_over_g: float):
    """Interface shear traction ``tau/G`` for ``|p| > 1`` (Eq. incomp_stresses).

    ``tau/G = sqrt(1+a^2)/sqrt(p^2-1) [ (tau_r/G)|p| - 2 (V0/(a c)) sign(p) ]``.
    """
    a = _a(v0_over_c)
    t = check_real("tau_r_over_g", tau_r_over_g)
    p = np.asarray(p, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / p
        return np.sqrt(1 + a * a) * (t - 2.0 * v0_over_c / a * inv) / _outside_root(p)


def _f(p, a):
    # argument of tanh^-1 in Eqs. incomp_uz, incomp_disp_x_*
    p, q = _inside(p)
    return np.arctanh(a * q / np.sqrt(1 + a * a))


def uz_over_dx(p, v0_over_c: float, sigma_r_over_g: float = 0.0):
    """Normal displacement ``u_z/dx`` in the detached zone (Eq. incomp_uz, corrected).

    ``u_z/dx = -(|c/V0| / 2 pi)(sigma_r/G) tanh^-1(a sqrt(1-p^2)/sqrt(1+a^2))``;
    zero at both edges ``p = +-1``. The paper prints ``c/V0`` for ``|c/V0|``.
    """
    a = _a(v0_over_c)
    s = check_real("sigma_r_over_g", sigma_r_over_g)
    return -s / (2 * np.pi * abs(v0_over_c)) * _f(p, a)


def ux_over_dx(p, v0_over_c: float, tau_r_over_g: float):
    """Tangential displacement ``u_x/dx`` for both branches (Eqs. incomp_disp_x_P/M).

    ``u_x/dx = 1/2 - (s/pi) atan(p sqrt(1+a^2)/sqrt(1-p^2))
    - (tau_r/G)/(2 pi |V0/c|) tanh^-1(a sqrt(1-p^2)/sqrt(1+a^2))``
    with ``s = sign(c/V0)``. For ``|p| > 1`` the value ahead/behind the wave
    (0 ahead, 1 behind) is returned. The '-' branch formula of the paper holds
    with ``c`` read as ``|c|``.
    """
    a = _a(v0_over_c)
    t = check_real("tau_r_over_g", tau_r_over_g)
    p = np.asarray(p, dtype=float)
    pc, q = _inside(np.clip(p, -1.0, 1.0))
    sgn = 1.0 if v0_over_c > 0 else -1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        at = np.arctan2(pc * np.sqrt(1 + a * a), q)
    return 0.5 - sgn / np.pi * at - t / (2 * np.pi * abs(v0_over_c)) * _f(pc, a)
