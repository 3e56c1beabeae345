"""Wave and material parameters of the detachment-wave problem.

Symbols follow the paper (section "Mechanics of detachment wave propagation"):

* ``alpha = pi |V0/c|`` -- half-width of the detached zone in the co-moving
  angular coordinate ``eta = k (x - c t)``;
* ``k = (2 pi / dx) |V0/c|`` -- wavenumber, ``dx`` the unit slip;
* ``a = tan(alpha / 2)`` and ``p = tan(eta / 2) / a`` (so ``eta = 2 atan(a p)``;
  the detached zone ``|eta| < alpha`` is ``|p| < 1``);
* ``k1 = 2(1 - nu)/(3 - 4 nu)``, ``k2 = (1 - 2 nu)/(3 - 4 nu)``,
  ``m = k2/k1 = (1 - 2 nu)/(2 (1 - nu))``,
  ``omega = ln((1 + m)/(1 - m)) / (2 pi)``;
* Jacobi exponents ``xi = -1/2 - i omega``, ``zeta = -1/2 + i omega``.

``v0_over_c`` is signed: ``c/V0 > 0`` is the '+' (Schallamach) branch,
``c/V0 < 0`` the '-' (separation) branch.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._validate import check_nu, check_positive, check_real, check_v0_over_c_scalar

__all__ = [
    "WaveParameters",
    "make_parameters",
    "elastic_constants",
    "zone_half_width",
    "wavenumber",
    "p_from_eta",
    "eta_from_p",
    "branch_of",
    "eta_from_xt",
]


def elastic_constants(nu: float) -> tuple[float, float, float, float]:
    """Return ``(k1, k2, m, omega)`` for Poisson ratio ``nu`` in [0, 0.5].

    Examples
    --------
    >>> k1, k2, m, omega = elastic_constants(0.5)
    >>> (k1, k2, m, omega)
    (1.0, 0.0, 0.0, 0.0)
    """
    nu = check_nu(nu)
    k1 = 2.0 * (1.0 - nu) / (3.0 - 4.0 * nu)
    k2 = (1.0 - 2.0 * nu) / (3.0 - 4.0 * nu)
    m = (1.0 - 2.0 * nu) / (2.0 * (1.0 - nu))
    # atanh form: ln((1+m)/(1-m)) / (2 pi) without cancellation for small m
    omega = math.atanh(m) / math.pi
    return k1, k2, m, omega


def zone_half_width(v0_over_c: float) -> tuple[float, float]:
    """Return ``(alpha, a)``: ``alpha = pi |V0/c|`` and ``a = tan(alpha/2)``.

    Examples
    --------
    >>> alpha, a = zone_half_width(-0.5)
    >>> round(alpha, 12), round(a, 12)
    (1.570796326795, 1.0)
    """
    r = check_v0_over_c_scalar(v0_over_c)
    alpha = math.pi * abs(r)
    return alpha, math.tan(alpha / 2.0)


def wavenumber(v0_over_c: float, dx: float) -> float:
    """Wavenumber ``k = (2 pi / dx) |V0/c|`` (1/m when ``dx`` is in m).

    Examples
    --------
    >>> round(wavenumber(0.1, 2e-5), 6)   # (2π/Δx)|V0/c|
    31415.926536
    """
    r = check_v0_over_c_scalar(v0_over_c)
    dx = float(check_positive("dx", dx, "unit slip"))
    return 2.0 * math.pi / dx * abs(r)


def p_from_eta(eta, a: float):
    """``p = tan(eta/2) / a`` (vectorised). ``eta = +-pi`` maps to ``+-inf``.

    Examples
    --------
    >>> p_from_eta(np.array([0.0, np.pi]), 0.5).tolist()
    [0.0, inf]
    """
    eta = np.asarray(eta, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.tan(eta / 2.0) / a
    # tan(pi/2) is finite in floating point; make the ends exact
    p = np.where(np.abs(eta) == np.pi, np.copysign(np.inf, eta), p)
    return p


def eta_from_p(p, a: float):
    """``eta = 2 atan(a p)`` (vectorised), in (-pi, pi).

    Examples
    --------
    >>> bool(np.isclose(eta_from_p(p_from_eta(1.0, 0.3), 0.3), 1.0))
    True
    """
    return 2.0 * np.arctan(a * np.asarray(p, dtype=float))


def eta_from_xt(x, t, c: float, v0_over_c: float, dx: float):
    """Co-moving angle ``eta = k (x - c t)`` wrapped to ``(-pi, pi]`` (vectorised).

    ``x`` in m, ``t`` in s, ``c`` the signed wave speed in m/s, ``dx`` the unit
    slip in m; ``eta = 0`` is the centre of the detached zone, which is at
    ``x = c t``. With V0 along +x, ``c = V0 / v0_over_c``.

    Examples
    --------
    >>> float(eta_from_xt(0.0, 0.0, c=1e-3, v0_over_c=0.1, dx=1e-5))
    0.0
    """
    c = check_real("c", c)
    if c == 0:
        raise ValueError("c: wave speed must be non-zero")
    k = wavenumber(v0_over_c, dx)
    eta = k * (np.asarray(x, dtype=float) - c * np.asarray(t, dtype=float))
    wrapped = np.pi - np.mod(np.pi - eta, 2 * np.pi)  # in (-pi, pi]
    return wrapped


def branch_of(v0_over_c: float) -> str:
    """'+' for ``c/V0 > 0`` (Schallamach wave), '-' for ``c/V0 < 0`` (separation pulse).

    Examples
    --------
    >>> branch_of(0.1), branch_of(-0.1)
    ('+', '-')
    """
    return "+" if check_v0_over_c_scalar(v0_over_c) > 0 else "-"


@dataclass(frozen=True)
class WaveParameters:
    """Validated parameters of one steady detachment wave (all dimensionless).

    Parameters
    ----------
    nu : float
        Poisson ratio of the elastic body, in [0, 0.5].
    v0_over_c : float
        Signed ratio of remote sliding speed to wave speed, ``0 < |V0/c| < 1``.
    tau_r_over_g, sigma_r_over_g : float
        Remote shear and normal stress over the shear modulus G.

    Attributes
    ----------
    alpha, a, k1, k2, m, omega, xi, zeta, branch
        Derived constants (see module docstring).

    Examples
    --------
    >>> wp = WaveParameters(nu=0.5, v0_over_c=0.1, tau_r_over_g=0.5)
    >>> wp.branch, round(wp.alpha, 6)
    ('+', 0.314159)
    """

    nu: float
    v0_over_c: float
    tau_r_over_g: float
    sigma_r_over_g: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "nu", check_nu(self.nu))
        object.__setattr__(self, "v0_over_c", check_v0_over_c_scalar(self.v0_over_c))
        object.__setattr__(self, "tau_r_over_g", check_real("tau_r_over_g", self.tau_r_over_g))
        object.__setattr__(
            self, "sigma_r_over_g", check_real("sigma_r_over_g", self.sigma_r_over_g)
        )

    # derived quantities -------------------------------------------------
    @property
    def abs_v0_over_c(self) -> float:
        return abs(self.v0_over_c)

    @property
    def c_over_v0(self) -> float:
        return 1.0 / self.v0_over_c

    @property
    def sign(self) -> int:
        """+1 on the '+' branch (c/V0 > 0), -1 on the '-' branch."""
        return 1 if self.v0_over_c > 0 else -1

    @property
    def branch(self) -> str:
        return "+" if self.v0_over_c > 0 else "-"

    @property
    def alpha(self) -> float:
        return math.pi * abs(self.v0_over_c)

    @property
    def a(self) -> float:
        return math.tan(self.alpha / 2.0)

    @property
    def k1(self) -> float:
        return elastic_constants(self.nu)[0]

    @property
    def k2(self) -> float:
        return elastic_constants(self.nu)[1]

    @property
    def m(self) -> float:
        return elastic_constants(self.nu)[2]

    @property
    def omega(self) -> float:
        return elastic_constants(self.nu)[3]

    @property
    def xi(self) -> complex:
        return complex(-0.5, -self.omega)

    @property
    def zeta(self) -> complex:
        return complex(-0.5, self.omega)

    def wavenumber(self, dx: float) -> float:
        """``k = (2 pi/dx)|V0/c|`` for unit slip ``dx``."""
        return wavenumber(self.v0_over_c, dx)

    def p_from_eta(self, eta):
        return p_from_eta(eta, self.a)

    def eta_from_p(self, p):
        return eta_from_p(p, self.a)


def make_parameters(nu, v0_over_c, tau_r_over_g, sigma_r_over_g=0.0) -> WaveParameters:
    """Validate and bundle parameters (raises ``ValueError`` naming the parameter).

    Examples
    --------
    >>> make_parameters(0.5, 0.1, 0.5).branch
    '+'
    """
    return WaveParameters(nu, v0_over_c, tau_r_over_g, sigma_r_over_g)
