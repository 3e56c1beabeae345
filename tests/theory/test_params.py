"""Parameters of the detachment-wave problem (theory.params) and input validation.

Reference values are computed by hand from the paper's definitions
(alpha = pi|V0/c|, k = (2 pi/dx)|V0/c|, a = tan(alpha/2), k1, k2, m, omega)."""
import math

import numpy as np
import pytest

from theory import WaveParameters, solve
from theory.params import (
    branch_of,
    elastic_constants,
    eta_from_p,
    p_from_eta,
    wavenumber,
    zone_half_width,
)


def test_elastic_constants_known_values():
    """nu = 0.5: k1 = 1, k2 = 0, m = omega = 0; nu = 0: k1 = 2/3, k2 = 1/3, m = 1/2,
    omega = ln 3/(2 pi); nu = 0.25: k1 = 3/4, k2 = 1/4, m = 1/3, omega = ln 2/(2 pi)."""
    assert elastic_constants(0.5) == (1.0, 0.0, 0.0, 0.0)
    k1, k2, m, om = elastic_constants(0.0)
    assert (k1, k2, m) == pytest.approx((2 / 3, 1 / 3, 0.5), rel=1e-15)
    assert om == pytest.approx(math.log(3) / (2 * math.pi), rel=1e-14)
    k1, k2, m, om = elastic_constants(0.25)
    assert (k1, k2, m) == pytest.approx((0.75, 0.25, 1 / 3), rel=1e-15)
    assert om == pytest.approx(math.log(2) / (2 * math.pi), rel=1e-14)


@pytest.mark.parametrize("nu", np.linspace(0, 0.5, 11))
def test_m_is_k2_over_k1_and_jump(nu):
    """m = k2/k1 (two formulas of the paper agree) and exp(2 pi omega) = (1+m)/(1-m)."""
    k1, k2, m, om = elastic_constants(nu)
    assert m == pytest.approx(k2 / k1, rel=1e-14, abs=1e-16)
    assert math.exp(2 * math.pi * om) == pytest.approx((1 + m) / (1 - m), rel=1e-14)


def test_zone_and_wavenumber():
    alpha, a = zone_half_width(-0.25)
    assert alpha == pytest.approx(math.pi / 4)
    assert a == pytest.approx(math.tan(math.pi / 8))
    # k = 2 pi |V0/c| / dx, and alpha/k = dx/2 (the detached zone equals the slip)
    k = wavenumber(-0.25, 2e-6)
    assert k == pytest.approx(2 * math.pi * 0.25 / 2e-6)
    assert alpha / k == pytest.approx(1e-6)


def test_p_eta_round_trip_and_ends():
    a = math.tan(0.3)
    eta = np.linspace(-math.pi + 1e-9, math.pi - 1e-9, 101)
    assert np.allclose(eta_from_p(p_from_eta(eta, a), a), eta, rtol=0, atol=1e-12)
    # eta = +-alpha  <=>  p = +-1
    assert p_from_eta(0.6, a) == pytest.approx(1.0)
    assert p_from_eta(-0.6, a) == pytest.approx(-1.0)
    assert p_from_eta(math.pi, a) == np.inf and p_from_eta(-math.pi, a) == -np.inf


def test_branch():
    assert branch_of(0.2) == "+" and branch_of(-0.2) == "-"
    wp = WaveParameters(nu=0.3, v0_over_c=-0.2, tau_r_over_g=0.1)
    assert wp.branch == "-" and wp.sign == -1 and wp.c_over_v0 == pytest.approx(-5)
    assert wp.xi == complex(-0.5, -wp.omega) and wp.zeta == complex(-0.5, wp.omega)


def test_dataclass_is_frozen():
    wp = WaveParameters(nu=0.3, v0_over_c=0.2, tau_r_over_g=0.1)
    with pytest.raises(Exception):
        wp.nu = 0.1


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(nu=0.6), "nu"),
        (dict(nu=-0.01), "nu"),
        (dict(nu=float("nan")), "nu"),
        (dict(v0_over_c=1.0), "v0_over_c"),
        (dict(v0_over_c=-1.5), "v0_over_c"),
        (dict(v0_over_c=0.0), "v0_over_c"),
        (dict(v0_over_c=float("inf")), "v0_over_c"),
        (dict(tau_r_over_g=float("nan")), "tau_r_over_g"),
        (dict(sigma_r_over_g=float("-inf")), "sigma_r_over_g"),
        (dict(sigma_r_over_g="x"), "sigma_r_over_g"),
        (dict(method="galerkin"), "method"),
        (dict(method="jacobi", n_terms=0), "n_terms"),
        (dict(method="jacobi", n_terms=2.5), "n_terms"),
    ],
)
def test_validation_names_parameter(kwargs, name):
    """Bad input raises ValueError whose message starts with the parameter name."""
    args = dict(nu=0.3, v0_over_c=0.2, tau_r_over_g=0.5, sigma_r_over_g=0.1)
    args.update(kwargs)
    with pytest.raises(ValueError) as exc:
        solve(**args)
    assert str(exc.value).startswith(name + ":")


def test_wavenumber_validation():
    with pytest.raises(ValueError, match="^dx:"):
        wavenumber(0.2, -1.0)


def test_eta_from_xt():
    """eta = k (x - c t) wrapped to (-pi, pi]; the zone edges eta = +-alpha sit at
    x - c t = +-dx/2 (alpha/k = dx/2), and the wave advances with speed c."""
    from theory.params import eta_from_xt

    r, dx, c = -0.2, 1e-5, -2e-3  # '-' branch, V0 = 0.4 mm/s along +x
    alpha = math.pi * abs(r)
    assert eta_from_xt(dx / 2, 0.0, c, r, dx) == pytest.approx(alpha)
    t = 3e-3
    assert eta_from_xt(c * t - dx / 2, t, c, r, dx) == pytest.approx(-alpha)
    e = eta_from_xt(np.linspace(-1e-3, 1e-3, 1001), 0.7, c, r, dx)
    assert np.all(e > -math.pi) and np.all(e <= math.pi)
    with pytest.raises(ValueError, match="^c:"):
        eta_from_xt(0.0, 0.0, 0.0, r, dx)
