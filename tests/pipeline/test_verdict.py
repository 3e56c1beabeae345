"""pipeline.verdict: a wave's verdict with its uncertainty.

Compared with independent computations: at ν = 0.5 the admissible τ_r/G at a
fixed V0/c is known in closed form (τ_r/G ≤ 2|V0/c|/tan(π|V0/c|/2), the
paper's Eq. incomp_bifDig with the erratum "≤"), so with an error in τ_r/G
alone the probability of admission is the normal CDF at the boundary.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from pipeline.verdict import (CONFIDENCE, N_DRAWS, deciding_frame_rate, uncertain_verdict, wave_sentence)


def _tau_bound_incompressible(v):
    return 2 * abs(v) / math.tan(math.pi * abs(v) / 2)


@pytest.mark.parametrize("v, offset_se", [(0.05, -2.5), (0.05, -0.7), (0.1, 0.0), (-0.2, 0.9), (0.3, 3.0)])
def test_probability_equals_the_normal_cdf_at_the_closed_form_boundary(v, offset_se):
    se = 0.05
    bound = _tau_bound_incompressible(v)
    tau = bound + offset_se * se
    out = uncertain_verdict(v, tau, tau_r_over_g_stderr=se, nu=0.5)
    expected = norm.cdf((bound - tau) / se)
    # Monte-Carlo error of a fraction of N_DRAWS draws: 4 sigma of a binomial (plus a draw's worth)
    tol = 4 * math.sqrt(expected * (1 - expected) / N_DRAWS) + 1.0 / N_DRAWS
    assert out.p_admissible == pytest.approx(expected, abs=tol)


def test_classes_follow_the_95_percent_region():
    se = 0.05
    bound = _tau_bound_incompressible(0.1)
    tail = (1 - CONFIDENCE) / 2
    inside = uncertain_verdict(0.1, bound - 3 * se, tau_r_over_g_stderr=se, nu=0.5)
    outside = uncertain_verdict(0.1, bound + 3 * se, tau_r_over_g_stderr=se, nu=0.5)
    straddle = uncertain_verdict(0.1, bound + 0.5 * se, tau_r_over_g_stderr=se, nu=0.5)
    assert inside.admissible == "yes" and inside.p_admissible >= 1 - tail
    assert outside.admissible == "no" and outside.p_admissible <= tail
    assert straddle.admissible == "marginal"
    assert uncertain_verdict(0.1, float("nan"), nu=0.5).admissible == "undecided"


def test_exact_point_gives_the_theory_verdict():
    from theory import existence

    for v, tau in ((0.05, 0.5), (0.05, 1.3), (-0.3, 0.2), (0.9, 0.5)):
        out = uncertain_verdict(v, tau, nu=0.46)
        assert out.admissible == ("yes" if existence.is_admissible(v, tau, nu=0.46) else "no")
        assert out.margin == pytest.approx(float(existence.margin(v, tau, nu=0.46)))


def test_margin_error_from_an_error_in_v0_over_c_alone():
    # at ν = 0.5 inside the domain margin = max|V0/c|(τ) − |V0/c|: its error is that of |V0/c|
    out = uncertain_verdict(0.05, 0.5, v0_over_c_stderr=0.002, nu=0.5)
    assert out.margin_stderr == pytest.approx(0.002, rel=1e-6)


def test_same_input_same_verdict():
    a = uncertain_verdict(0.05, 1.17, tau_r_over_g_stderr=0.07, v0_over_c_stderr=1e-3, nu=0.46)
    b = uncertain_verdict(0.05, 1.17, tau_r_over_g_stderr=0.07, v0_over_c_stderr=1e-3, nu=0.46)
    assert a == b


def test_deciding_frame_rate_is_three_frames_across_the_zone():
    # 50 mm/s over a 40 µm zone: 0.8 ms per point; 3 frames in it
    assert deciding_frame_rate(0.05, 40e-6) == pytest.approx(3 / 0.8e-3)
    assert math.isnan(deciding_frame_rate(0.0, 40e-6))


def test_sentences_say_what_would_decide():
    row = {"wave_id": 1, "branch": "+", "admissible": "marginal", "v0_over_c": 0.05, "v0_over_c_stderr": 3e-4,
           "tau_r_over_g_used": 1.2, "tau_r_over_g_used_stderr": 0.1, "tau_source": "fit",
           "tau_r_over_g_admissible_max": 1.18, "p_admissible": 0.4, "margin": -0.01, "margin_stderr": 0.1,
           "c_m_s": 0.05, "dx_um": 50.0, "slip_ramp_points": 6}
    text = wave_sentence(row, frame_interval_s=2e-4)
    assert "cannot decide" in text and "shear-force trace" in text and "±0.01" in text
    und = dict(row, admissible="undecided", tau_r_over_g_used=np.nan, slip_ramp_points=2)
    text = wave_sentence(und, frame_interval_s=2e-4)
    # 2 samples in the ramp at 5 kfps: 4 need 10 kfps
    assert "undecided" in text and "≥ 10 kfps" in text and "now 5 kfps" in text
