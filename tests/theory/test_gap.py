"""The gap (non-interpenetration) condition: theory.gap and the condition= of theory.existence.

Independent references used here:
* plane-strain elasticity of a half-space, a Fourier mode built from Navier's
  equations (checked by finite differences), for the sign convention;
* the Griffith/Rice–Sih opening of a crack on a rigid-bonded interface, ν = 0.5;
* THEORY-A's ``theory.solve(...).uz_over_dx`` (Chebyshev antiderivative, tested
  against QUADPACK), evaluated on dense p-grids (brute-force sign checks).
"""
import numpy as np
import pytest

from theory import existence as ex
from theory import gap, solve


def _navier_mode(nu, k, ux0, uz0, solid_below=True):
    """Surface tractions (σ_zz, σ_xz) of the decaying plane-strain mode with surface displacement (ux0, uz0)e^{ikx}.

    Solid in z < 0 (``solid_below``) or z > 0. Returns also the Navier residual
    (finite differences), which must vanish for the field to be elastic.
    """
    g, lam = 1.0, 2 * nu / (1 - 2 * nu)
    kap = 3 - 4 * nu
    q = k if solid_below else -k  # e^{qz} decays away from the surface on the solid's side
    # (A + Bz, C + Dz) e^{ikx + qz}: Navier's equations give D = −i(k/q)B... solved numerically below
    A, C = ux0, uz0
    # unknowns B, D from the two z-independent Navier conditions (least squares on a 2x2 system)
    h = 1e-4

    def field(B, D):
        ux = lambda x, z: (A + B * z) * np.exp(1j * k * x + q * z)  # noqa: E731
        uz = lambda x, z: (C + D * z) * np.exp(1j * k * x + q * z)  # noqa: E731
        return ux, uz

    def d(f, x, z, dx, dz):
        return (f(x + dx, z + dz) - f(x - dx, z - dz)) / (2 * h)

    def residual(B, D, x0=0.3, z0=None):
        z0 = -0.2 if solid_below else 0.2
        ux, uz = field(B, D)
        lap = lambda f: (f(x0 + h, z0) + f(x0 - h, z0) + f(x0, z0 + h) + f(x0, z0 - h) - 4 * f(x0, z0)) / h**2  # noqa: E731
        div = lambda x, z: d(ux, x, z, h, 0) + d(uz, x, z, 0, h)  # noqa: E731
        return np.array([g * lap(ux) + (lam + g) * d(div, x0, z0, h, 0),
                         g * lap(uz) + (lam + g) * d(div, x0, z0, 0, h)])

    # the residual is linear in (B, D): solve it
    r0 = residual(0, 0)
    m = np.stack([residual(1, 0) - r0, residual(0, 1) - r0], axis=1)
    B, D = np.linalg.solve(m, -r0)
    ux, uz = field(B, D)
    div0 = d(ux, 0, 0, h, 0) + d(uz, 0, 0, 0, h)
    szz = lam * div0 + 2 * g * d(uz, 0, 0, 0, h)
    sxz = g * (d(ux, 0, 0, 0, h) + d(uz, 0, 0, h, 0))
    return szz, sxz, np.abs(residual(B, D)).max(), kap


def _paper_operator(nu, k, ux0, uz0):
    """The paper's SIE traction operator on e^{ikx}: σ = 2Gk1 H[u_z'] − 2Gk2 u_x', τ = 2Gk1 H[u_x'] + 2Gk2 u_z'.

    (Eq. governingSIE with (1+a²p²)Φ = −u_z', (1+a²p²)Ψ = −u_x' and the cot kernel, H ↔ −i sgn k.)
    """
    k1 = 2 * (1 - nu) / (3 - 4 * nu)
    k2 = (1 - 2 * nu) / (3 - 4 * nu)
    hil = -1j * np.sign(k)
    return (2 * k1 * hil * 1j * k * uz0 - 2 * k2 * 1j * k * ux0,
            2 * k1 * hil * 1j * k * ux0 + 2 * k2 * 1j * k * uz0)


@pytest.mark.parametrize("nu", [0.2, 0.35, 0.46])
def test_sie_is_the_half_space_below_the_interface_with_tension_positive(nu):
    """Convention: the SIE equals plane-strain elasticity of a solid in z < 0, σ = σ_zz (tension +), τ = σ_xz.

    So u_z > 0 points from the polymer towards the indenter and the opening is
    g = −u_z. The reading of the paper's text (solid in z > 0) gives the
    opposite sign of the shear–normal coupling (k2 terms) and fails.
    """
    k = 1.3
    modes = ((1.0, 0.0), (0.0, 1.0))
    for ux0, uz0 in modes:
        szz, sxz, res, _ = _navier_mode(nu, k, ux0, uz0, solid_below=True)
        sp, tp = _paper_operator(nu, k, ux0, uz0)
        assert res < 1e-5  # finite-difference truncation (h = 1e-4, second differences) on an O(1) field
        # 1e-6: the finite differences of the tractions (O(h²) = 1e-8) and of the solve for B, D
        assert abs(szz - sp) < 1e-6 and abs(sxz - tp) < 1e-6
    # u_z measured away from the indenter (the solid above it, as the text says): no choice of the
    # signs of σ and τ reproduces the SIE for both modes (the k2 coupling has the other sign)
    for s_sig in (1, -1):
        for s_tau in (1, -1):
            worst = 0.0
            for ux0, uz0 in modes:
                szz, sxz, _, _ = _navier_mode(nu, k, ux0, uz0, solid_below=False)
                sp, tp = _paper_operator(nu, k, ux0, uz0)
                worst = max(worst, abs(s_sig * szz - sp), abs(s_tau * sxz - tp))
            assert worst > 0.05
    assert gap.OPENING_SIGN == -1.0


def test_tension_opens_the_zone_like_a_crack_on_a_rigid_substrate():
    """Physically obvious: remote tension opens a detached zone, compression would make it overlap.

    Small zone (|V0/c| = 1e-3, ν = 0.5): the opening equals the Griffith crack on a
    rigid-bonded interface, g = (σ_r/2G)√(l² − x²), l = Δx/2 (Rice–Sih, second
    Dundurs parameter 0), i.e. g/Δx = (σ_r/G)√(1 − p²)/4.
    """
    p = np.linspace(-0.999, 0.999, 2001)
    sol = solve(0.5, 1e-3, 0.3, 0.1)
    g = gap.OPENING_SIGN * sol.uz_over_dx(p)
    # the zone is p = x/l up to O(a²) = 2.5e-6 relative
    np.testing.assert_allclose(g, 0.1 * np.sqrt(1 - p * p) / 4, rtol=1e-5, atol=1e-12)
    assert ex.is_admissible(1e-3, 0.3, 0.5, 0.1, condition="gap")
    assert not ex.is_admissible(1e-3, 0.3, 0.5, -0.1, condition="gap")
    w = ex.classify(1e-3, 0.3, nu=0.5, sigma_r_over_g=-0.1)
    assert w.slip_ok and not w.gap_ok and w.binding == "gap" and w.min_gap_over_dx < 0
    assert "overlap the indenter" in w.sentence


@pytest.mark.parametrize("nu, v, tau, sig", [(0.46, 0.1, 0.5, 0.0), (0.35, -0.3, 0.2, 0.1), (0.2, 0.8, 0.1, -0.2),
                                             (0.0, 1e-5, 0.3, 0.1), (0.46, 0.999, 0.01, 0.0),
                                             (0.35, -0.99999, 0.001, 0.1)])
def test_opening_basis_matches_the_exact_solution(nu, v, tau, sig):
    """g at the check points from theory.gap equals −u_z of theory.solve (another quadrature), any |V0/c| < 1."""
    s = np.array([abs(v)])
    u0, u1 = gap.opening_basis(s, nu, 0.01)
    b0, b1 = ex.edge_coefficients(v, tau, nu, sig)
    g = gap.opening_from_basis(np.atleast_1d(b0), np.atleast_1d(b1), u0, u1, s, nu)[0]
    ref = -solve(nu, v, tau, sig).uz_over_dx(gap.check_points(0.01))
    # 1e-11: both are ~1e-15 accurate for |V0/c| <= 0.9; solve's table loses digits as |V0/c| -> 1 (2e-12 at 0.99999)
    assert np.max(np.abs(g - ref)) < 1e-11 * np.max(np.abs(ref))


def _brute_gap_ok(nu, v, tau, sig, delta=0.01):
    """Sign of −u_z on 4000 points of |p| <= 1 − δ, uniform in u = 2 atanh p (theory.solve)."""
    ud = 2 * np.arctanh(1 - delta)
    g = -solve(nu, v, tau, sig).uz_over_dx(np.tanh(np.linspace(-ud, ud, 4001) / 2))
    return bool(np.all(g >= 0)), float(np.min(g)), float(np.max(np.abs(g)))


def test_gap_condition_agrees_with_brute_force_sign_check():
    """is_admissible(condition='gap') = sign check of u_z on a fine grid, random waves, away from the boundary."""
    rng = np.random.default_rng(7)
    n = 0
    for _ in range(60):
        nu = rng.choice([0.0, 0.2, 0.35, 0.46, 0.49, 0.5])
        v = rng.choice([-1, 1]) * rng.uniform(0.02, 0.95)
        tau, sig = rng.uniform(0, 1.2), rng.uniform(-0.15, 0.15)
        ok, gmin, gmax = _brute_gap_ok(nu, v, tau, sig)
        if abs(gmin) < 1e-4 * gmax:  # within the discretisation of either check of the boundary
            continue
        assert ex.is_admissible(v, tau, nu, sig, condition="gap") == ok, (nu, v, tau, sig)
        n += 1
    assert n > 45


@pytest.mark.parametrize("nu, sig, branch, tau", [(0.46, 0.0, "+", 0.2), (0.46, 0.0, "+", 0.5),
                                                  (0.35, 0.0, "+", 0.3), (0.49, 0.0, "+", 0.5)])
def test_gap_boundary_against_brute_force(nu, sig, branch, tau):
    """On the gap boundary s*(τ) the brute-force sign of u_z changes: open just inside, overlap just outside.

    (Cases where an interior point of the zone closes first; where the frozen tip
    term binds, see test_frozen_tip_terms_are_the_leading_opening_terms.)
    """
    b = 1 if branch == "+" else -1
    s2 = float(ex.v0_over_c_interval(tau, nu, sig, branch=branch, condition="gap")[1])
    assert 1e-3 < s2 < 0.99
    assert _brute_gap_ok(nu, b * s2 * (1 - 1e-4), tau, sig)[0]
    assert not _brute_gap_ok(nu, b * s2 * (1 + 1e-4), tau, sig)[0]


@pytest.mark.parametrize("nu, v, tau, sig", [(0.46, 0.3, 0.8, 0.0), (0.2, -0.2, 0.4, 0.1), (0.35, 0.6, 0.1, -0.05)])
def test_frozen_tip_terms_are_the_leading_opening_terms(nu, v, tau, sig):
    """edge_rows: g(±(1 − ε)) of theory.solve equals the leading term with the (unfrozen) phase at ε, to O(ε)."""
    b0, b1 = ex.edge_coefficients(v, tau, nu, sig)
    s = abs(v)
    a = np.tan(np.pi * s / 2)
    om = ex.constants(nu)[3]
    k = (a / (np.pi * s)) * 2 * np.cosh(np.pi * om) / (np.sqrt(2) * (1 + a * a))
    sol = solve(nu, v, tau, sig)
    for eps in (1e-4, 1e-6):
        ep, em = gap.edge_rows(nu, eps)  # frozen at δ = ε: the exact leading term there
        g_hi = -sol.uz_over_dx(1 - eps)
        g_lo = -sol.uz_over_dx(-1 + eps)
        # 5 ε: the next term of the expansion is O(ε) relative
        assert abs(g_hi - k * np.sqrt(eps) * np.imag(ep * (b0 + b1))) < 5 * eps * abs(g_hi) + 1e-14
        assert abs(g_lo - k * np.sqrt(eps) * np.imag(em * (b0 - b1))) < 5 * eps * abs(g_lo) + 1e-14


def test_conditions_default_and_combination():
    """The default is the paper's slip rule; 'both' is the conjunction; bad condition names are refused."""
    rng = np.random.default_rng(3)
    v = rng.choice([-1, 1], 300) * rng.uniform(0.02, 0.9, 300)
    tau = rng.uniform(0, 1.2, 300)
    for nu, sig in ((0.46, 0.0), (0.35, 0.1), (0.5, -0.05)):
        slip = ex.is_admissible(v, tau, nu, sig, condition="slip")
        gp = ex.is_admissible(v, tau, nu, sig, condition="gap")
        assert np.array_equal(ex.is_admissible(v, tau, nu, sig), slip)
        assert np.array_equal(ex.is_admissible(v, tau, nu, sig, condition="both"), slip & gp)
        grid = ex.admissibility_grid(np.array([0.3, 0.6]), np.array([-0.2, 0.2]), nu, sig, condition="gap")
        assert np.array_equal(grid, ex.is_admissible(np.array([[-0.2], [0.2]]), np.array([[0.3, 0.6]]),
                                                      nu, sig, condition="gap"))
    with pytest.raises(ValueError, match="^condition"):
        ex.is_admissible(0.1, 0.5, condition="open")


def test_minimum_tension_for_each_branch_at_paper_nu():
    """ν = 0.46, σ_r = 0, τ_r/G = 0.5, |V0/c| = 0.1: the '+' branch is open, the '−' branch overlaps (issue 13)."""
    assert ex.is_admissible(0.1, 0.5, 0.46, 0.0, condition="gap")
    assert not ex.is_admissible(-0.1, 0.5, 0.46, 0.0, condition="gap")
    # the mirror p -> −p maps (V0/c, τ, σ) to (−V0/c, τ, −σ) and the opening g to −g: a branch that is
    # open at σ_r is closed everywhere on the mirrored branch at −σ_r
    p = np.linspace(-0.99, 0.99, 7)
    for v, sig in ((0.1, 0.02), (0.3, -0.01)):
        np.testing.assert_allclose(solve(0.46, v, 0.5, sig).uz_over_dx(p),
                                   -solve(0.46, -v, 0.5, -sig).uz_over_dx(-p), rtol=1e-10, atol=1e-15)


def test_margin_on_samples_is_fast_and_consistent():
    """2000 Monte-Carlo samples of one wave: margin agrees in sign with is_admissible and with the exact path."""
    import time

    rng = np.random.default_rng(0)
    v = 0.1 + 0.005 * rng.standard_normal(2000)
    tau = 0.5 + 0.02 * rng.standard_normal(2000)
    for cond in ex.CONDITIONS:
        ex.margin(0.1, 0.5, 0.46, condition=cond)  # builds the cached bracket tables
        t0 = time.perf_counter()
        m = ex.margin(v, tau, 0.46, condition=cond)
        elapsed = time.perf_counter() - t0
        assert elapsed < 2.0  # ~0.1 s alone; generous for the shared machine
        adm = ex.is_admissible(v, tau, 0.46, condition=cond)
        assert np.array_equal(m > 0, adm)
        # the interpolated path against the exact one (64 samples or fewer are solved exactly)
        idx = rng.choice(2000, 20, replace=False)
        assert np.max(np.abs(ex.margin(v[idx], tau[idx], 0.46, condition=cond) - m[idx])) < 1e-7
