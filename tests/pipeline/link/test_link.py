"""pipeline.link: verdicts and the linked waves table.

Independent references: the ν = 0.5 existence condition tan(x)/x ≤ 4G/(π τ_r),
x = π|V0/c|/2, solved here with a root finder; theory.existence called
directly; and profiles drawn at a known τ_r/G (tests/slip_profile_render.py).
"""
import math

import pandas as pd
import pytest
from scipy.optimize import brentq
from slip_profile_render import theory_profile

from pipeline.link import LINK_COLUMNS, TAU_MAX, link_waves, verdict
from theory import existence


def _incompressible_bound(tau):
    """max |V0/c| at ν = 0.5: root of tan(x)/x = 4/(π τ), x = π|V0/c|/2."""
    rhs = 4 / (math.pi * tau)
    x = brentq(lambda x: math.tan(x) / x - rhs, 1e-9, math.pi / 2 - 1e-12)
    return 2 * x / math.pi


@pytest.mark.parametrize("v0_over_c,tau", [(0.3, 0.5), (0.9, 0.5), (-0.2, 1.0), (-0.6, 1.0), (0.1, 1.3)])
def test_verdict_at_nu_half_matches_closed_form(v0_over_c, tau):
    v = verdict(v0_over_c, tau, nu=0.5)
    if tau >= TAU_MAX:
        assert v["admissible"] is False
        return
    bound = _incompressible_bound(tau)
    assert v["max_abs_v0_over_c"] == pytest.approx(bound, abs=1e-6)
    assert v["admissible"] is (abs(v0_over_c) <= bound)
    assert v["margin"] == pytest.approx(bound - abs(v0_over_c), abs=1e-6)


def test_verdict_without_tau_is_undecided():
    v = verdict(0.1, float("nan"), nu=0.46)
    assert v["admissible"] is None and "τ_r/G" in v["note"]


def test_link_waves_columns_and_force_precedence():
    prof0, c0 = theory_profile(0.46, 0.05, 0.6, 40e-6, 0.01, noise=0.005)
    prof1, c1 = theory_profile(0.46, -0.1, 0.4, 30e-6, 0.02, noise=0.005, seed=1)
    waves = pd.DataFrame({"wave_id": [7, 8], "branch": ["+", "-"], "c_m_s": [c0, c1], "dx_um": [40.0, 30.0]})
    out = link_waves(waves, {7: prof0, 8: prof1}, v0_m_s=0.5e-3, nu=0.46, tau_r_over_g_force={8: 1.2})
    assert list(out.columns) == list(waves.columns) + list(LINK_COLUMNS)
    assert out.loc[0, "tau_source"] == "fit" and out.loc[1, "tau_source"] == "force"
    assert out.loc[0, "tau_r_over_g_fit"] == pytest.approx(0.6, abs=0.03)
    assert out.loc[1, "tau_r_over_g_used"] == 1.2
    for _, r in out.iterrows():
        # independent recomputation with theory.existence and the paper's α = π|V0/c|
        assert r["admissible"] == ("yes" if existence.is_admissible(r["v0_over_c"], r["tau_r_over_g_used"], nu=0.46,
                                                                    tip_zone=r["tip_zone_delta"]) else "no")
        assert r["alpha"] == pytest.approx(math.pi * abs(0.5e-3 / r["c_m_s"]))
        assert math.copysign(1, r["v0_over_c"]) == (1 if r["branch"] == "+" else -1)


def test_prediction_at_force_tau_is_an_independent_check():
    """At the τ_r/G the profile was drawn with, the prediction matches (RMSE ≈ noise);
    at a wrong τ_r/G from a force trace, the residual grows while the free fit stays good."""
    prof, c = theory_profile(0.46, 0.05, 0.7, 40e-6, 0.01, noise=0.0)
    waves = pd.DataFrame({"wave_id": [0, 1], "branch": ["+", "+"], "c_m_s": [c, c], "dx_um": [40.0, 40.0]})
    out = link_waves(waves, {0: prof, 1: prof}, v0_m_s=0.5e-3, nu=0.46, tau_r_over_g_force={0: 0.7, 1: 0.1})
    assert (out["tau_source"] == "force").all()
    assert out.loc[0, "slip_profile_rmse"] < 1e-4          # only the offset search tolerance
    assert out.loc[1, "slip_profile_rmse"] > 0.02
    assert out.loc[1, "slip_fit_rmse"] < 1e-4 and out.loc[1, "tau_r_over_g_fit"] == pytest.approx(0.7, abs=1e-4)


def test_each_wave_is_judged_with_its_own_tip_length():
    """The tip rule's δ = 2ℓ/Δx is per wave: the bound and verdict equal theory.existence's at that δ
    (independent call), and a wave's δ follows its Δx."""
    from theory import existence

    prof, c = theory_profile(0.35, 0.05, 0.9, 40e-6, 0.01, noise=0.0)
    waves = pd.DataFrame({"wave_id": [0, 1], "branch": ["+", "+"], "c_m_s": [c, c], "dx_um": [40.0, 4.0]})
    out = link_waves(waves, {}, v0_m_s=c * 0.05, nu=0.35, tau_r_over_g_force={0: 0.9, 1: 0.9}, tip_length_m=1e-7)
    assert out["tip_zone_delta"].tolist() == pytest.approx([0.005, 0.05])
    for _, r in out.iterrows():
        bound = existence.max_abs_v0_over_c(0.9, nu=0.35, branch="+", tip_zone=r["tip_zone_delta"])
        assert r["max_abs_v0_over_c"] == pytest.approx(float(bound))
        assert r["margin"] == pytest.approx(float(existence.margin(0.05, 0.9, nu=0.35, tip_zone=r["tip_zone_delta"])))
