"""The slip law of one wave: ``U = u_x/Δx`` across the detached zone, from the theory.

:func:`slip_profile` tabulates the exact solution of :func:`theory.solve` for the
wave's ν (what the renderer moves the material by); :func:`closed_form_ux_over_dx`
is the paper's ν = 0.5 closed form, an independent route to the same profile.
"""
from __future__ import annotations

import math

import numpy as np
from theory import solve

__all__ = ["closed_form_ux_over_dx", "slip_profile"]


def closed_form_ux_over_dx(eta: np.ndarray, v0_over_c: float, tau_r_over_g: float) -> np.ndarray:
    """ν = 0.5 closed form of u_x/Δx across one wave (paper Eqs. incomp_disp_x_P/M).

    ``c`` is read as ``|c|`` in the formulas so both branches rise from 0
    (ahead of the wave) to 1 (behind it): for '+' ahead is η > α, for '−'
    ahead is η < −α.

    Parameters
    ----------
    eta : array
        Co-moving angle ``η = k (x − c t)`` in (−π, π].
    v0_over_c : float
        Signed V0/c (its sign is the branch).
    tau_r_over_g : float
        Remote shear stress over shear modulus.

    Examples
    --------
    >>> u = closed_form_ux_over_dx(np.array([-3.0, 0.0, 3.0]), 0.1, 0.5)   # '+': 1 behind, 0 ahead
    >>> float(u[0]), float(u[2]), bool(0 < u[1] < 1)
    (1.0, 0.0, True)
    """
    eta = np.asarray(eta, dtype=float)
    r = abs(v0_over_c)
    alpha = math.pi * r
    a = math.tan(alpha / 2)
    p = np.tan(np.clip(eta, -math.pi + 1e-12, math.pi - 1e-12) / 2) / a
    inside = np.abs(p) < 1
    pi_ = np.clip(p, -1 + 1e-15, 1 - 1e-15)
    s = np.sqrt(1 - pi_ ** 2)
    at = np.arctan(pi_ * math.sqrt(1 + a * a) / s)
    th = np.arctanh(a * s / math.sqrt(1 + a * a))
    coef = (1 / r) * tau_r_over_g / 2  # c tau_r / (2 G V0) with |c|
    if v0_over_c > 0:
        u = -(at + coef * th) / math.pi + 0.5
        outside = np.where(p >= 1, 0.0, 1.0)
    else:
        u = (at - coef * th) / math.pi + 0.5
        outside = np.where(p <= -1, 0.0, 1.0)
    return np.where(inside, u, outside)


def slip_profile(branch: str, v0_over_c: float, tau_r_over_g: float, *, nu: float = 0.5,
                 sigma_r_over_g: float = 0.1, n: int = 801) -> tuple[np.ndarray, np.ndarray, str]:
    """Tabulate ``U = u_x/Δx`` across the detached zone.

    Returns ``(r, U, source)`` with ``r = η/α`` in [−1, 1] (``r = 2 s / W``
    for a position ``s`` from the zone centre along V0), ``U`` monotone
    (made so by a running extremum if the solution is slightly off), and
    the source, ``"theory"`` (:func:`theory.solve`, the exact solution for this ν).

    Examples
    --------
    >>> r, U, src = slip_profile("+", 0.1, 0.5)     # ν = 0.5: the paper's closed form
    >>> eta = r * np.pi * 0.1
    >>> bool(np.max(np.abs(U - closed_form_ux_over_dx(eta, 0.1, 0.5))) < 1e-6), src
    (True, 'theory')
    """
    r = np.linspace(-1.0, 1.0, n)
    alpha = math.pi * abs(v0_over_c)
    eta = r * alpha
    sol = solve(nu=nu, v0_over_c=v0_over_c, tau_r_over_g=tau_r_over_g, sigma_r_over_g=sigma_r_over_g)
    U = np.asarray(sol.ux_over_dx_eta(eta), dtype=float)
    if not np.all(np.isfinite(U)):  # a theory bug must not turn into a quietly different slip
        raise ValueError(f"theory.solve gave a non-finite u_x profile for nu={nu}, v0_over_c={v0_over_c}")
    source = "theory"
    # end values exactly as the boundary conditions say
    if branch == "+":
        U[0], U[-1] = 1.0, 0.0
        U = np.minimum.accumulate(np.clip(U, 0, 1))
    else:
        U[0], U[-1] = 0.0, 1.0
        U = np.maximum.accumulate(np.clip(U, 0, 1))
    return r, U, source

