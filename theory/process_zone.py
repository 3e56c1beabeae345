r"""Process zone ahead of the leading edge for a cut-off stress (Fig. processZone).

Definition
----------
For a dimensionless cut-off ``ξ = σ/σ_r`` the process-zone size is

.. math::

    r_c(\nu, \xi) = \sup\{\, r \in (0, r_{max}] : \sigma(r) \ge \xi\,\sigma_r \,\},

in units of the unit slip Δx, where ``r`` is the physical distance from the
**leading** edge into the bonded zone ahead of the wave (``η = ±(α + kr)``,
``k Δx = 2α``) and ``r_max = (π − α)/(2α)`` reaches the middle of the bonded
part of the period (``η = ±π``). It is the extent of the region next to the
edge in which the exact normal stress exceeds the cut-off: the "plastic"
zone a stress-bounding mechanism would have to occupy. Taking the *outermost*
crossing makes ``r_c`` insensitive to the tiny sign-oscillation zone of the
interface-crack singularity at ν < 0.5 (sizes ~1e-9 Δx), and makes
``r_c`` non-increasing in ξ by construction of a super-level set.

Special values: ``inf`` when ``σ ≥ ξσ_r`` all the way to ``η = ±π`` (at
ν = 0.5 this is ``ξ <= √(1 + a²)``, because ``σ(π) = σ_r √(1 + a²)``), and
``0.0`` when the stress never reaches ``ξσ_r`` outside the oscillation zone.

At ν = 0.5 the crossing is closed form: ``p_c² = ξ²/(ξ² − 1 − a²)``,
``r_c = (2 atan(a p_c) − α)/(2α)``; for ``a → 0`` and large ξ it tends to the
K-field estimate ``K_I²/(2π ξ² σ_r²) = Δx/(4ξ²)``.
"""
from __future__ import annotations

import numpy as np

from ._validate import check_finite, check_v0_over_c
from .coefficients import betas, constants, tractions_over_g
from .sif import edge_index

__all__ = ["normal_stress_ahead", "process_zone_size", "process_zone_table",
           "incompressible_process_zone_size"]

_N_R = 3000


def _r_to_p(r, v, e):
    alpha = np.pi * abs(v)
    a = np.tan(alpha / 2)
    eta = e * (alpha + 2.0 * alpha * np.asarray(r, float))
    with np.errstate(divide="ignore"):
        p = np.tan(eta / 2.0) / a
    return np.where(np.abs(eta) >= np.pi, e * np.inf, p)


def normal_stress_ahead(r_over_dx, v0_over_c, tau_r_over_g, nu=0.5, sigma_r_over_g=0.1, *,
                        edge: str = "leading"):
    """``σ/σ_r`` at distance ``r/Δx`` ahead of the chosen edge (exact).

    Examples
    --------
    >>> s = normal_stress_ahead(1e-6, 1e-4, 0.5, 0.5, 0.1)   # near tip: √(Δx/(4r))
    >>> bool(abs(s / np.sqrt(1 / 4e-6) - 1) < 1e-3)
    True
    """
    v = float(check_v0_over_c(v0_over_c))
    sig = float(check_finite("sigma_r_over_g", sigma_r_over_g))
    if sig == 0.0:
        raise ValueError("sigma_r_over_g: must be nonzero (stresses are measured in units of σ_r)")
    r = check_finite("r_over_dx", r_over_dx)
    r_max = (np.pi - np.pi * abs(v)) / (2 * np.pi * abs(v))
    if np.any(r <= 0) or np.any(r > r_max * (1 + 1e-12)):
        raise ValueError(f"r_over_dx: must be in (0, {r_max:.6g}] (up to the middle of the bonded zone)")
    e = int(edge_index(v, edge))
    s, _ = tractions_over_g(_r_to_p(r, v, e), v, tau_r_over_g, nu, sig)
    return s / sig


def process_zone_size(xi, nu=0.5, v0_over_c=0.1, tau_r_over_g=0.5, sigma_r_over_g=0.1, *,
                      edge: str = "leading"):
    """Process-zone size ``r_c/Δx`` for the cut-off ``ξ = σ/σ_r`` (see module notes).

    Parameters
    ----------
    xi : float or array
        Cut-off stress over σ_r (vectorised).
    nu : float
        Poisson ratio.
    v0_over_c, tau_r_over_g, sigma_r_over_g : float
        Wave parameters; defaults are the paper's α = π/10 (V0/c = 0.1) and
        τ_r = 5σ_r with σ_r/G = 0.1.
    edge : {'leading', 'trailing'}

    Returns
    -------
    float or ndarray (shape of ``xi``)

    Examples
    --------
    >>> r = process_zone_size(3.0, nu=0.5)
    >>> bool(abs(r - incompressible_process_zone_size(3.0, 0.1)) < 1e-10)
    True
    """
    from scipy.optimize import brentq

    xi_arr = check_finite("xi", xi)
    v = float(check_v0_over_c(v0_over_c))
    r_max = (np.pi - np.pi * abs(v)) / (2 * np.pi * abs(v))
    r = np.concatenate([np.logspace(-10, np.log10(r_max), _N_R)[:-1], [r_max]])
    f = normal_stress_ahead(r, v, tau_r_over_g, nu, sigma_r_over_g, edge=edge)
    # scalar evaluator without re-validation (the root solve calls it many times)
    e = int(edge_index(v, edge))
    k1, _, _, om = constants(nu)
    b0, b1 = (complex(z) for z in betas(v, float(tau_r_over_g), float(sigma_r_over_g), nu))
    alpha = np.pi * abs(v)
    a = np.tan(alpha / 2)

    def sigma_ratio(rr):
        eta = e * (alpha + 2.0 * alpha * rr)
        q = a / np.tan(eta / 2.0)  # 1/p
        z = -4j * k1 * np.exp(1j * om * np.log((1 + q) / (1 - q))) * (b0 * q + b1) / np.sqrt(1 - q * q)
        return z.real / float(sigma_r_over_g)

    out = np.empty(xi_arr.size)
    for i, x in enumerate(xi_arr.ravel()):
        above = f >= x
        if above[-1]:
            out[i] = np.inf
            continue
        if not above.any():
            out[i] = 0.0
            continue
        j = len(f) - 1 - int(np.argmax(above[::-1]))  # last r with σ >= ξσ_r
        out[i] = brentq(lambda rr: sigma_ratio(rr) - x, r[j], r[j + 1], xtol=1e-15, rtol=1e-13)
    out = out.reshape(xi_arr.shape)
    return float(out) if out.ndim == 0 else out


def incompressible_process_zone_size(xi, v0_over_c=0.1):
    """ν = 0.5 closed form ``r_c/Δx = (2 atan(a p_c) − α)/(2α)``, ``p_c² = ξ²/(ξ² − 1 − a²)``.

    Examples
    --------
    >>> round(incompressible_process_zone_size(1e3, 1e-6) * 4e6, 3)   # Δx/(4ξ²)
    1.0
    """
    xi = check_finite("xi", xi)
    v = float(check_v0_over_c(v0_over_c))
    alpha = np.pi * abs(v)
    a = np.tan(alpha / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        pc = np.sqrt(xi * xi / (xi * xi - 1 - a * a))
        out = np.where(xi * xi <= 1 + a * a, np.inf, (2 * np.arctan(a * pc) - alpha) / (2 * alpha))
    return float(out) if out.ndim == 0 else out


def process_zone_table(nus=None, xis=(1.5, 2.0, 3.0), v0_over_c=0.1, tau_r_over_g=0.5,
                       sigma_r_over_g=0.1):
    """``r_c/Δx`` on a ν grid for several cut-offs (data of Fig. processZone).

    Returns
    -------
    pandas.DataFrame, columns ``nu`` and ``rc_xi_<ξ>`` per cut-off.

    Examples
    --------
    >>> t = process_zone_table(nus=[0.2, 0.5], xis=(2.0,))
    >>> list(t.columns)
    ['nu', 'rc_xi_2']
    """
    import pandas as pd

    if nus is None:
        nus = np.linspace(0.0, 0.5, 26)
    nus = np.asarray(nus, float)
    data = {"nu": nus}
    for x in xis:
        data[f"rc_xi_{x:g}"] = [process_zone_size(x, n, v0_over_c, tau_r_over_g, sigma_r_over_g) for n in nus]
    return pd.DataFrame(data)
