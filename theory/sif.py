r"""Stress intensity factors at both edges of the detached zone (exact, any a, any ν).

Normalisation
-------------
Let ``r`` be the physical distance from an edge into the bonded zone and ``ℓ``
a reference length (default ``ℓ = Δx``). At the edge ``e = ±1`` (``p = ±1``,
``η = ±α``) the exact tractions behave as

.. math::

    \sigma + i\tau = \frac{K_e\,(r/\ell)^{i\varepsilon_e}}{\sqrt{2\pi r}} + O(\sqrt r),
    \qquad \varepsilon_{+1} = -\omega,\quad \varepsilon_{-1} = +\omega,

``ω = ln(3 − 4ν)/(2π)`` (the oscillation index: the bimaterial ε of an
interface crack between the polymer and a rigid body; the sign flips between
the two edges because they are mirror images). ``K_e = K_I + i K_II``; at
ν = 0.5 ``ω = 0`` and ``K_I, K_II`` are the classical mode-I/II factors. A
different reference length multiplies ``K_e`` by ``(ℓ'/ℓ)^{iε_e}`` (its
modulus does not change).

With the exact solution (coefficients ``β0, β1`` of
:func:`theory.existence.edge_coefficients`)

.. math::

    K_{+1} = -4ik_1 G(\beta_0+\beta_1)\sqrt{\tfrac{\pi\Delta x}{2}}\sqrt{\tfrac{\sin\alpha}{\alpha}}
             \Big(\tfrac{\Delta x}{\ell}\tfrac{\sin\alpha}{\alpha}\Big)^{i\omega},\qquad
    K_{-1} = +4ik_1 G(\beta_0-\beta_1)\sqrt{\tfrac{\pi\Delta x}{2}}\sqrt{\tfrac{\sin\alpha}{\alpha}}
             \Big(\tfrac{\Delta x}{\ell}\tfrac{\sin\alpha}{\alpha}\Big)^{-i\omega}.

At ν = 0.5 this is ``K_I = σ_r √(π a Δx/α)`` (the paper's ``K_I^LE``) and
``K_II = (τ_r ∓ 2G (V0/c)/a) √(π a Δx/α)`` at ``p = ±1``; for ``a → 0``,
``2 (V0/c)/a → ±4/π``: ``K_I = σ_r √(πΔx/2)`` (Eq. SIE_small_a) and
``K_II = (τ_r ∓ 4G/π) √(πΔx/2)``.

Which edge carries which: the wave moves towards ``p = +1`` on the '+'
branch and towards ``p = −1`` on the '−' branch, so on **both** branches the
**leading** edge carries ``τ_r − 4G/π`` and the **trailing** edge
``τ_r + 4G/π`` (the paper's K_II, which also omits G, assigns ``τ_r + 4G/π``
to the leading edge).

Functions here return ``K / (G √(πΔx/2))`` (dimensionless, "K-hat") unless
they say otherwise; :func:`stress_intensity_pa_sqrt_m` gives Pa·√m.
"""
from __future__ import annotations

import numpy as np

from ._validate import check_finite, check_nu, check_positive, check_v0_over_c
from .coefficients import betas, constants

__all__ = [
    "oscillation_index",
    "edge_index",
    "stress_intensity",
    "edges_table",
    "small_a_stress_intensity",
    "stress_intensity_pa_sqrt_m",
]

_EDGES = ("leading", "trailing", "right", "left")


def oscillation_index(nu: float, edge: int = 1) -> float:
    """Oscillation index ``ε_e`` of the edge ``e = ±1``: ``−e·ω``, ``ω = ln(3−4ν)/(2π)``.

    Examples
    --------
    >>> oscillation_index(0.5), round(oscillation_index(0.0, -1), 6)
    (-0.0, 0.17485)
    """
    _, _, _, om = constants(nu)
    if edge not in (1, -1):
        raise ValueError(f"edge: must be +1 or -1, got {edge!r}")
    return -edge * om


def edge_index(v0_over_c, edge: str = "leading"):
    """The edge ``e = ±1`` (``p = ±1``) named by ``edge`` for the branch of ``V0/c``.

    'leading' is ``p = +1`` on the '+' branch and ``p = −1`` on the '−' branch.

    Examples
    --------
    >>> int(edge_index(0.1)), int(edge_index(-0.1)), int(edge_index(-0.1, "trailing"))
    (1, -1, 1)
    """
    v = check_v0_over_c(v0_over_c)
    if edge not in _EDGES:
        raise ValueError(f"edge: must be one of {_EDGES}, got {edge!r}")
    b = np.sign(v).astype(int)
    if edge == "leading":
        return b
    if edge == "trailing":
        return -b
    return np.full(b.shape, 1 if edge == "right" else -1)


def stress_intensity(v0_over_c, tau_r_over_g, nu: float = 0.5, sigma_r_over_g=0.0, *,
                     edge: str = "leading", length_over_dx: float = 1.0):
    """Exact complex stress intensity factor ``K/(G √(πΔx/2)) = (K_I + i K_II)/(G √(πΔx/2))``.

    Parameters
    ----------
    v0_over_c : float or array
        Signed V0/c (branch), 0 < |V0/c| < 1.
    tau_r_over_g, sigma_r_over_g : float or array
        Remote stresses over G.
    nu : float
        Poisson ratio in [0, 0.5].
    edge : {'leading', 'trailing', 'right', 'left'}
        Which edge; 'right' is ``p = +1`` (``η = +α``).
    length_over_dx : float
        Reference length ``ℓ/Δx`` of the oscillatory factor (irrelevant at ν = 0.5).

    Returns
    -------
    complex ndarray (broadcast shape)

    Examples
    --------
    >>> k = stress_intensity(1e-4, 0.5, 0.5, 0.1)          # small a: paper's forms
    >>> round(k.real, 4), round(k.imag, 4)                  # σ_r/G, τ_r/G − 4/π
    (0.1, -0.7732)
    """
    v = check_v0_over_c(v0_over_c)
    tau = check_finite("tau_r_over_g", tau_r_over_g)
    sig = check_finite("sigma_r_over_g", sigma_r_over_g)
    nu = check_nu(nu)
    ell = float(check_positive("length_over_dx", length_over_dx))
    e = edge_index(v, edge)
    k1, _, _, om = constants(nu)
    b0, b1 = betas(v, tau, sig, nu)
    alpha = np.pi * np.abs(v)
    sinc = np.sin(alpha) / alpha
    geo = np.sqrt(sinc) * (sinc / ell) ** (1j * om * e)
    out = np.where(e > 0, -4j * k1 * (b0 + b1), 4j * k1 * (b0 - b1)) * geo
    return complex(out) if out.ndim == 0 else out


def edges_table(v0_over_c: float, tau_r_over_g: float, nu: float = 0.5,
                sigma_r_over_g: float = 0.0, *, length_over_dx: float = 1.0):
    """Both edges of one wave: role, K_I, K_II, |K|, mode-mixity phase, oscillation index.

    Returns
    -------
    pandas.DataFrame with one row per edge ('right' p = +1, 'left' p = −1),
    columns ``edge``, ``p``, ``role`` ('leading'/'trailing'), ``KI_hat``,
    ``KII_hat`` (K over G √(πΔx/2)), ``abs_K_hat``, ``phase_rad`` (atan2(K_II, K_I)),
    ``epsilon``, ``KII_hat_small_a`` (paper's form with the correct edge).

    Examples
    --------
    >>> t = edges_table(0.1, 0.5, 0.5, 0.1)
    >>> list(t.role)
    ['leading', 'trailing']
    """
    import pandas as pd

    rows = []
    for name, e in (("right", 1), ("left", -1)):
        k = complex(stress_intensity(v0_over_c, tau_r_over_g, nu, sigma_r_over_g, edge=name,
                                     length_over_dx=length_over_dx))
        role = "leading" if e * np.sign(v0_over_c) > 0 else "trailing"
        rows.append({
            "edge": name, "p": float(e), "role": role, "KI_hat": k.real, "KII_hat": k.imag,
            "abs_K_hat": abs(k), "phase_rad": float(np.angle(k)), "epsilon": oscillation_index(nu, e),
            "KII_hat_small_a": complex(small_a_stress_intensity(tau_r_over_g, sigma_r_over_g, role)).imag,
        })
    return pd.DataFrame(rows)


def small_a_stress_intensity(tau_r_over_g, sigma_r_over_g=0.0, role: str = "leading"):
    """The small-zone (``a → 0``) limits, ν = 0.5: ``K/(G√(πΔx/2)) = σ_r/G + i(τ_r/G ∓ 4/π)``.

    '−' at the leading edge, '+' at the trailing edge (both branches). The
    paper's Eq. SIE_small_a gives the real part; its K_II reads
    ``(τ_r + 4/π)√(πΔx/2)`` (G omitted) and is the *trailing*-edge value.

    Examples
    --------
    >>> complex(small_a_stress_intensity(0.5, 0.1, "trailing")).imag - 0.5 == 4 / np.pi
    True
    """
    tau = check_finite("tau_r_over_g", tau_r_over_g)
    sig = check_finite("sigma_r_over_g", sigma_r_over_g)
    if role not in ("leading", "trailing"):
        raise ValueError(f"role: must be 'leading' or 'trailing', got {role!r}")
    sgn = -1.0 if role == "leading" else 1.0
    out = sig + 1j * (tau + sgn * 4.0 / np.pi)
    return complex(out) if out.ndim == 0 else out


def stress_intensity_pa_sqrt_m(v0_over_c, tau_r_pa, sigma_r_pa, shear_modulus_pa, dx_m,
                               nu: float = 0.5, *, edge: str = "leading", length_m=None):
    """Dimensional exact complex SIF ``K_I + i K_II`` in Pa·√m.

    Parameters
    ----------
    v0_over_c : float
        Signed V0/c.
    tau_r_pa, sigma_r_pa, shear_modulus_pa : float
        Remote shear and normal stress and shear modulus G, in Pa.
    dx_m : float
        Unit slip Δx (= detached-zone length), in m.
    length_m : float, optional
        Reference length ℓ of the oscillatory factor (default Δx).

    Examples
    --------
    >>> k = stress_intensity_pa_sqrt_m(1e-4, 5e4, 1e4, 1e5, 1e-4, 0.5)
    >>> bool(abs(k.real - 1e4 * np.sqrt(np.pi * 1e-4 / 2)) < 1e-3)
    True
    """
    g = float(check_positive("shear_modulus_pa", shear_modulus_pa))
    dx = float(check_positive("dx_m", dx_m))
    ell = 1.0 if length_m is None else float(length_m) / dx
    k_hat = stress_intensity(v0_over_c, np.asarray(tau_r_pa, float) / g, nu, np.asarray(sigma_r_pa, float) / g,
                             edge=edge, length_over_dx=ell)
    out = np.asarray(k_hat) * g * np.sqrt(np.pi * dx / 2.0)
    return complex(out) if out.ndim == 0 else out
