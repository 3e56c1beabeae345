"""theory.figures: each figure builds, shows the data it claims, and saves as PNG."""
import numpy as np
import pytest
from matplotlib.figure import Figure

from theory import existence, figures


def _lines(fig):
    return [ln for ax in fig.axes for ln in ax.get_lines()]


def test_bif_dig_draws_the_exact_boundary():
    """The drawn '+' curve is τ_max(V0/c) = 2(V0/c)/tan(πV0/2c) (ν = 0.5 closed form)."""
    fig = figures.bif_dig()
    plus = [ln for ln in _lines(fig) if "+ branch" in str(ln.get_label())][0]
    t, v = plus.get_data()
    np.testing.assert_allclose(t, 2 * v / np.tan(np.pi * v / 2), rtol=1e-9, atol=1e-11)
    assert isinstance(fig, Figure)


def test_interface_disp_goes_from_zero_ahead_to_one_behind_on_both_branches():
    fig = figures.interface_disp()
    left, right = fig.axes[:2]
    for ax, ahead_is_right in ((left, True), (right, False)):
        x, u = ax.get_lines()[0].get_data()
        ahead = u[np.argmax(x)] if ahead_is_right else u[np.argmin(x)]
        behind = u[np.argmin(x)] if ahead_is_right else u[np.argmax(x)]
        assert ahead == 0.0 and behind == 1.0


def test_stress_figures_have_no_line_across_the_detached_zone():
    alpha = np.pi * figures.V0_OVER_C
    for fn in (figures.norm_st, figures.shear_st):
        fig = fn()
        for ln in fig.axes[0].get_lines():
            x, y = (np.asarray(z, float) for z in ln.get_data())
            if len(x) < 10:
                continue
            inside = np.abs(x * np.pi) < alpha * 0.999
            assert not np.any(np.isfinite(y[inside]))


@pytest.mark.parametrize("name", ["bifDig", "phaseDig", "velX"])
def test_save_all_writes_png(tmp_path, name):
    (path,) = figures.save_all(tmp_path, [name])
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size < 400_000


def test_save_all_rejects_unknown_names(tmp_path):
    with pytest.raises(ValueError, match="names"):
        figures.save_all(tmp_path / "new", ["nope"])
    assert not (tmp_path / "new").exists()


# --------------------------------------------------------------------------- paper claims
# Claims of the theory sections about the fields drawn in the figures, decided on
# THEORY-A's exact solution (theory.solve) at the paper's α = π/10, τ_r = 5σ_r,
# σ_r/G = 0.1 (docs/theory.md cites these tests).
from theory import solve  # noqa: E402

ALPHA = np.pi * figures.V0_OVER_C
ETA_IN = ALPHA * np.linspace(-0.98, 0.98, 4901)


def _fields(nu, v=figures.V0_OVER_C):
    return solve(nu, v, figures.TAU_R_OVER_G, figures.SIGMA_R_OVER_G)


def _zeros(y):
    i = np.flatnonzero(np.diff(np.sign(y)) != 0)
    return ETA_IN[i] / ALPHA


def test_claim_velz_stationary_point_at_zero_for_half_and_antisymmetric():
    """ν = 0.5: u̇_z antisymmetric, zero exactly at η = 0, for either branch and any V0."""
    for v in (0.1, -0.1, 0.4):
        s = solve(0.5, v, 0.7, 0.2)
        y = s.uz_velocity_over_v0_eta(ETA_IN)
        np.testing.assert_allclose(y, -y[::-1], atol=1e-12 * np.max(np.abs(y)))
        assert abs(float(s.uz_velocity_over_v0_eta(np.array([0.0]))[0])) < 1e-14


def test_claim_velz_stationary_point_moves_left_for_plus_right_for_minus():
    """As ν decreases the stationary point moves left for c > 0; it is right of 0 for c < 0."""
    z = {nu: _zeros(_fields(nu).uz_velocity_over_v0_eta(ETA_IN)) for nu in (0.2, 0.35, 0.5)}
    assert z[0.2][0] < z[0.35][0] < z[0.5][0] < 1e-3
    zm = {nu: _zeros(_fields(nu, -figures.V0_OVER_C).uz_velocity_over_v0_eta(ETA_IN))
          for nu in (0.2, 0.35)}
    assert zm[0.2][0] > 0.5 and zm[0.35][0] > 0.5
    # ... but on the − branch it is not monotone in ν (0.674 at ν = 0.35, 0.618 at ν = 0.2)
    assert zm[0.2][0] < zm[0.35][0]


def test_claim_velz_near_crossing_is_not_at_plus_0p3():
    """'all three u̇_z curves very close near η ≈ 0.3': here the pairwise crossings are near −0.43α."""
    y = {nu: _fields(nu).uz_velocity_over_v0_eta(ETA_IN) for nu in (0.2, 0.35, 0.5)}
    crossings = [_zeros(y[a] - y[b]) for a, b in ((0.2, 0.35), (0.2, 0.5), (0.35, 0.5))]
    for c in crossings:
        assert c.size == 1 and -0.5 < c[0] < -0.38
    spread = np.ptp(np.stack(list(y.values())), axis=0)
    assert -0.5 < ETA_IN[np.argmin(spread)] / ALPHA < -0.38


def test_claim_velx_curves_nearly_cross_near_0p3_alpha_but_not_at_one_point():
    y = {nu: _fields(nu).ux_velocity_over_v0_eta(ETA_IN) for nu in (0.2, 0.35, 0.5)}
    crossings = [_zeros(y[a] - y[b])[0] for a, b in ((0.2, 0.35), (0.2, 0.5), (0.35, 0.5))]
    assert all(0.28 < c < 0.47 for c in crossings)
    assert np.ptp(crossings) > 0.1  # pairwise crossings differ: no common point
    rel = np.ptp(np.stack(list(y.values())), axis=0) / np.mean(np.stack(list(y.values())), axis=0)
    assert rel.min() < 0.02


def test_claim_velx_positive_except_in_oscillation_zone():
    """u̇_x/c > 0 on the figure's grid; for ν < 0.5 it changes sign only in tiny tip zones."""
    for nu, tip in ((0.5, 0.0), (0.35, 1e-7), (0.2, 3e-4)):
        s = _fields(nu)
        p = np.concatenate([np.linspace(-1, 1, 20001)[1:-1], 1 - np.logspace(-14, -1, 300),
                            -1 + np.logspace(-14, -1, 300)])
        u = s.ux_velocity_over_v0(p)
        assert np.all(u[np.abs(p) < 1 - tip] > 0)
        if nu < 0.5:
            assert np.any(u < 0)  # the oscillatory singularity (see docs)


def test_claim_trailing_edge_gradient_grows_as_nu_departs_from_half():
    """|du̇_x/dp| at 1 % from the trailing edge over that at the leading edge grows as ν decreases."""
    ratios = []
    for nu in (0.5, 0.35, 0.2):
        s = _fields(nu)
        h, q = 1e-6, 1 - 1e-2
        g = lambda p: (s.ux_velocity_over_v0(p + h) - s.ux_velocity_over_v0(p - h)) / (2 * h)
        ratios.append(abs(g(-q)) / abs(g(q)))  # + branch: trailing edge is p = −1
    assert 1 < ratios[0] < ratios[1] < ratios[2]


def test_claim_far_field_normal_stress_and_equilibrium():
    """'σ = σ_r far away' fails at finite a: σ(π)/σ_r = √(1+a²) at ν = 0.5, ≈0.52 at ν = 0.2;
    the period average of σ (and of τ) is exactly σ_r (τ_r): global equilibrium."""
    from scipy.integrate import quad

    a = np.tan(ALPHA / 2)
    for nu in (0.5, 0.2):
        s = _fields(nu)
        far = float(s.sigma_over_g_eta(np.array([np.pi]))[0]) / figures.SIGMA_R_OVER_G
        if nu == 0.5:
            assert abs(far - np.sqrt(1 + a * a)) < 1e-12
        else:
            assert abs(far - 1) > 0.3
        for fn, ref in ((s.sigma_over_g_eta, figures.SIGMA_R_OVER_G), (s.tau_over_g_eta, figures.TAU_R_OVER_G)):
            f = lambda e: float(fn(np.array([e]))[0])
            mean = (quad(f, ALPHA, np.pi, limit=200)[0] + quad(f, -np.pi, -ALPHA, limit=200)[0]) / (2 * np.pi)
            assert abs(mean / ref - 1) < 1e-7


def test_claim_normal_stress_deviates_over_larger_part_for_small_nu():
    eta = np.linspace(ALPHA * 1.001, np.pi, 3000)
    frac = {}
    for nu in (0.2, 0.5):
        sr = _fields(nu).sigma_over_g_eta(eta) / figures.SIGMA_R_OVER_G
        frac[nu] = np.mean(np.abs(sr - 1) > 0.1)
    assert frac[0.2] > frac[0.5] + 0.5


def test_claim_shear_stress_signs_zero_and_tail():
    """τ changes sign across the zone (opposite signs at ±α), has a zero ahead whose place
    depends on ν, differs little on the trailing side, and τ/τ_r → ≈1 at η = π.
    (Judged from 1e-3 α off the edge: at ν = 0.2 the oscillatory singularity flips
    the sign of τ within ~1e-4 α of the leading edge.)"""
    right = np.linspace(ALPHA * (1 + 1e-3), np.pi, 4000)
    left = -right
    zeros = []
    for nu in (0.2, 0.35, 0.5):
        s = _fields(nu)
        tr = s.tau_over_g_eta(right[:20]) / figures.TAU_R_OVER_G
        tl = s.tau_over_g_eta(left[:20]) / figures.TAU_R_OVER_G
        assert np.all(tr < 0) and np.all(tl > 0)
        y = s.tau_over_g_eta(right[20:])
        zeros.append(right[20:][np.argmax(y > 0)])
        assert abs(float(s.tau_over_g_eta(np.array([np.pi]))[0]) / figures.TAU_R_OVER_G - 1) < 0.02
    assert zeros[0] < zeros[1] < zeros[2]  # ν = 0.5 recovers slowest (decays slowest) ahead
    t = np.stack([_fields(nu).tau_over_g_eta(left[100:]) for nu in (0.2, 0.35, 0.5)])
    u = np.stack([_fields(nu).tau_over_g_eta(right[100:]) for nu in (0.2, 0.35, 0.5)])
    assert np.max(np.ptp(t, axis=0) / np.abs(t).mean(axis=0)) < 0.25  # trailing side: close
    assert np.max(np.ptp(u, axis=0) / np.abs(u).mean(axis=0)) > 1.0  # leading side: distinct


def test_claim_displacements_bounded_with_vertical_tangents():
    """u_x bounded (0..1) while du_x/dη → ∞ at both edges (ν = 0.5, both branches)."""
    for v in (0.1, -0.1):
        s = solve(0.5, v, figures.TAU_R_OVER_G, figures.SIGMA_R_OVER_G)
        eta = ALPHA * np.linspace(-1, 1, 20001)
        u = s.ux_over_dx_eta(eta)
        assert np.all((u >= -1e-12) & (u <= 1 + 1e-12))
        slope = np.abs(np.diff(u) / np.diff(eta))
        assert slope[0] > 20 * np.median(slope) and slope[-1] > 20 * np.median(slope)
