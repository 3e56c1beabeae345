r"""The exact solution's edge coefficients ``β0, β1`` and the interface fields built from them.

The exact solution of the paper's coupled singular integral equations, for every
Poisson ratio ν (derivation in ``docs/theory.md``, sections 3 and 9), is fixed by
two complex constants ``β0, β1`` that are linear in ``V0/c``, ``τ_r/G``, ``σ_r/G``
at fixed ``a = tan(α/2)``:

.. math::

    \beta_1 = \tfrac{\sqrt{1+a^2}}{2}\left[A_0\cosh\omega\alpha
              + i\,\tfrac{V_0}{c}\sinh\omega\alpha\right],\quad
    \beta_0 = \tfrac{\sqrt{1+a^2}}{2}\left[\tfrac{V_0}{ac}\cosh\omega\alpha
              - i A_0 \tfrac{\sinh\omega\alpha}{a}\right],

    A_0 = \frac{-\tau_r/G + i\sigma_r/G - 2 i k_2 V_0/c}{2k_1}.

:func:`betas` is the unchecked kernel for callers that validated their input
(:mod:`theory.admissibility`, :mod:`theory.sif`, :mod:`theory.process_zone`);
the other functions check their parameters (:mod:`theory._validate`).
"""
from __future__ import annotations

import numpy as np

from ._validate import check_finite, check_nu, check_v0_over_c

__all__ = ["constants", "betas", "edge_coefficients", "ux_dot_over_c", "uz_dot_over_c", "tractions_over_g"]


def constants(nu: float) -> tuple[float, float, float, float]:
    """Material constants ``(k1, k2, m, ω)`` of the paper for Poisson ratio ν.

    ``k1 = 2(1−ν)/(3−4ν)``, ``k2 = (1−2ν)/(3−4ν)``, ``m = k2/k1`` and
    ``ω = ln((1+m)/(1−m))/(2π) = ln(3−4ν)/(2π)`` (the bimaterial constant ε of
    an interface crack between the polymer and a rigid body).

    Examples
    --------
    >>> constants(0.5)
    (1.0, 0.0, 0.0, 0.0)
    """
    nu = check_nu(nu)
    k1 = 2.0 * (1.0 - nu) / (3.0 - 4.0 * nu)
    k2 = (1.0 - 2.0 * nu) / (3.0 - 4.0 * nu)
    m = k2 / k1
    omega = np.log((1.0 + m) / (1.0 - m)) / (2.0 * np.pi)
    return k1, k2, m, float(omega)


def betas(v, tau, sig, nu):
    """β0, β1 (complex, broadcast) without input checks; ``v`` signed V0/c, ``nu`` any float in [0, 0.5].

    Examples
    --------
    >>> b0, b1 = betas(0.1, 0.5, 0.0, 0.5)
    >>> b0b, b1b = edge_coefficients(0.1, 0.5, 0.5)
    >>> bool(b0 == b0b and b1 == b1b)
    True
    """
    k1, k2, _, om = constants(nu)
    v = np.asarray(v, dtype=float)
    s = np.abs(v)
    alpha = np.pi * s
    a = np.tan(alpha / 2.0)
    root = np.sqrt(1.0 + a * a)
    a0 = (-np.asarray(tau, float) + 1j * np.asarray(sig, float) - 2j * k2 * v) / (2.0 * k1)
    ch = np.cosh(om * alpha)
    # sinh(ωα)/a written without cancellation for small a
    sh_over_a = np.where(om == 0.0, 0.0, np.sinh(om * alpha) / np.where(a == 0, 1.0, a))
    beta1 = 0.5 * root * (a0 * ch + 1j * v * np.sinh(om * alpha))
    beta0 = 0.5 * root * ((v / a) * ch - 1j * a0 * sh_over_a)
    return beta0, beta1


def edge_coefficients(v0_over_c, tau_r_over_g, nu: float = 0.5, sigma_r_over_g=0.0):
    """The two complex constants ``(β0, β1)`` of the exact solution.

    The exact solution of the paper's coupled SIEs is
    ``(1 + a²p²) χ(p) = 2i cosh(πω) (1−p)^ξ (1+p)^ζ (β0 + β1 p)`` with
    ``χ = Φ + iΨ``, ``ξ = −1/2 − iω``, ``ζ = −1/2 + iω``; the tractions for
    ``|p| > 1`` are ``(σ + iτ)/G = −4i k1 X(p) (β0 + β1 p)`` with
    ``X(z) = (z−1)^ξ (z+1)^ζ``. ``β0 ± β1`` are the coefficients of the leading
    singular terms at the edges ``p = ±1``.

    Parameters
    ----------
    v0_over_c : float or array
        Signed V0/c (its sign is the branch), 0 < |V0/c| < 1.
    tau_r_over_g, sigma_r_over_g : float or array
        Remote shear and normal stress over the shear modulus.
    nu : float
        Poisson ratio in [0, 0.5].

    Returns
    -------
    beta0, beta1 : complex ndarray (broadcast shape)

    Examples
    --------
    >>> b0, b1 = edge_coefficients(0.1, 0.5, nu=0.5)
    >>> bool(abs(b1.real + 0.125 * (1 + np.tan(np.pi * 0.05) ** 2) ** 0.5) < 1e-15)
    True
    """
    v = check_v0_over_c(v0_over_c)
    tau = check_finite("tau_r_over_g", tau_r_over_g)
    sig = check_finite("sigma_r_over_g", sigma_r_over_g)
    return betas(v, tau, sig, check_nu(nu))


def _fields_inside(p, v, tau, nu, sig):
    p = np.asarray(p, dtype=float)
    if np.any(np.abs(p) >= 1.0):
        raise ValueError("p: the detached zone is |p| < 1")
    b0, b1 = betas(v, tau, sig, nu)
    _, _, _, om = constants(nu)
    e = np.exp(1j * om * np.log((1.0 + p) / (1.0 - p)))
    return 2.0 * np.cosh(np.pi * om) * e * (b0 + b1 * p) / np.sqrt(1.0 - p * p)


def ux_dot_over_c(p, v0_over_c, tau_r_over_g, nu=0.5, sigma_r_over_g=0.0):
    """Horizontal interface velocity ``u̇_x / c = (1 + a²p²) Ψ(p)`` for |p| < 1.

    Examples
    --------
    >>> round(float(ux_dot_over_c(0.0, 0.1, 0.5)) * 0.1, 6) > 0   # u̇_x/V0 > 0
    True
    """
    v = check_v0_over_c(v0_over_c)
    return np.real(_fields_inside(p, v, check_finite("tau_r_over_g", tau_r_over_g), check_nu(nu),
                                  check_finite("sigma_r_over_g", sigma_r_over_g)))


def uz_dot_over_c(p, v0_over_c, tau_r_over_g, nu=0.5, sigma_r_over_g=0.0):
    """Vertical interface velocity ``u̇_z / c = (1 + a²p²) Φ(p)`` for |p| < 1.

    Examples
    --------
    >>> abs(float(uz_dot_over_c(0.0, 0.1, 0.5, 0.5, 0.1)))   # ν = 0.5: Φ(0) = 0 (odd in p)
    0.0
    """
    v = check_v0_over_c(v0_over_c)
    return -np.imag(_fields_inside(p, v, check_finite("tau_r_over_g", tau_r_over_g), check_nu(nu),
                                   check_finite("sigma_r_over_g", sigma_r_over_g)))


def tractions_over_g(p, v0_over_c, tau_r_over_g, nu=0.5, sigma_r_over_g=0.0):
    """Interface tractions ``(σ/G, τ/G)`` in the bonded zone ``|p| > 1`` (exact).

    Examples
    --------
    >>> s, t = tractions_over_g(1e6, 0.1, 0.5, 0.5, 0.1)   # far away, ν = 0.5
    >>> bool(abs(s / 0.1 - np.sqrt(1 + np.tan(np.pi * 0.05) ** 2)) < 1e-9)
    True
    """
    v = check_v0_over_c(v0_over_c)
    tau = check_finite("tau_r_over_g", tau_r_over_g)
    sig = check_finite("sigma_r_over_g", sigma_r_over_g)
    nu = check_nu(nu)
    p = np.asarray(p, dtype=float)
    if np.any(np.abs(p) <= 1.0) or np.any(np.isnan(p)):
        raise ValueError("p: the bonded zone is |p| > 1 (p = ±inf allowed)")
    k1, _, _, om = constants(nu)
    b0, b1 = betas(v, tau, sig, nu)
    # X(p)(β0 + β1 p) written with s = 1/p so that p = ±inf (η = ±π) is regular
    with np.errstate(divide="ignore"):
        s = 1.0 / p
    z = -4j * k1 * np.exp(1j * om * np.log((1.0 + s) / (1.0 - s))) * (b0 * s + b1) / np.sqrt(1.0 - s * s)
    return np.real(z), np.imag(z)

