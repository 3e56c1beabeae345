"""pipeline.frequency: the one definition of n and n·Δx/V0, with their errors.

Checked against trains built with a known period: the frequency must be the
inverse period, its standard error must cover the error (over many random
trains, as often as a normal error would), a missed wave must not bias n, and
n·Δx/V0 must be 1 for a train whose waves carry V0.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from pipeline.frequency import frequency_summary, train_frequency


def _train(n_hz, n_waves, jitter_s, seed):
    rng = np.random.default_rng(seed)
    return np.arange(n_waves) / n_hz + rng.normal(0, jitter_s, n_waves)


def test_regular_train_and_the_coverage_of_its_error():
    n_true, z = 6.25, []
    for seed in range(300):
        out = train_frequency(_train(n_true, 18, 0.004, seed))
        z.append((out["frequency_hz"] - n_true) / out["stderr_hz"])
    z = np.asarray(z)
    # jitter of the crossing times makes neighbouring intervals anti-correlated, so the renewal
    # formula over-states the error a little: it must cover at least a normal error's 95 %
    assert np.mean(np.abs(z) < 1.96) >= 0.95
    assert abs(np.mean(z)) < 0.2


def test_a_missed_wave_does_not_bias_n():
    t = np.delete(_train(6.25, 18, 0.002, 3), 9)
    out = train_frequency(t)
    assert out["frequency_hz"] == pytest.approx(6.25, rel=0.01)
    assert len(out["missed"]) == 1 and out["missed"][0][2] == 1
    # (N − 1)/span over the waves kept would be 5.9 % low
    assert (len(t) - 1) / (t[-1] - t[0]) == pytest.approx(6.25 * 16 / 17, rel=0.01)


def test_irregular_sequence_is_not_taken_for_missed_waves():
    t = np.cumsum(np.random.default_rng(5).exponential(0.16, 20))
    out = train_frequency(t)
    assert out["missed"] == []
    assert out["frequency_hz"] == pytest.approx((t.size - 1) / (t[-1] - t[0]))


def test_too_few_waves():
    assert math.isnan(train_frequency(np.array([0.3]))["frequency_hz"])
    two = train_frequency(np.array([0.1, 0.3]))
    assert two["frequency_hz"] == pytest.approx(5.0) and math.isnan(two["stderr_hz"])


def test_n_dx_over_v0_is_one_for_a_consistent_train_with_its_error():
    n_hz, dx_um, v0 = 6.25, 40.0, 6.25 * 40e-6
    t = _train(n_hz, 18, 0.002, 1)
    rng = np.random.default_rng(2)
    waves = pd.DataFrame({"branch": "+", "t_center_s": t, "dx_um": dx_um + rng.normal(0, 0.3, t.size),
                          "dx_stderr_um": 0.3})
    out = frequency_summary(waves, v0, 0.0)
    b = out["branches"]["+"]
    assert b["n_dx_over_v0"] == pytest.approx(1.0, abs=4 * b["n_dx_over_v0_stderr"])
    assert 0 < b["n_dx_over_v0_stderr"] < 0.02
    assert out["v0_from_n_dx_m_s"] == pytest.approx(v0, abs=4 * out["v0_from_n_dx_m_s_stderr"])
    # a wave cut off before the centre (no crossing time) is not used
    waves.loc[0, "t_center_s"] = np.nan
    assert frequency_summary(waves, v0)["branches"]["+"]["n_waves_used"] == 17


def test_both_branches_share_the_slip():
    t_plus, t_minus = _train(5.0, 10, 0.001, 1), _train(5.0, 10, 0.001, 2) + 0.1
    waves = pd.DataFrame({"branch": ["+"] * 10 + ["-"] * 10, "t_center_s": np.r_[t_plus, t_minus],
                          "dx_um": 20.0, "dx_stderr_um": 0.1})
    out = frequency_summary(waves, 2e-4)
    # each branch carries half of V0 = 2 · 5 Hz · 20 µm
    assert out["n_dx_over_v0"]["+"] == pytest.approx(0.5, rel=0.02)
    assert out["v0_from_n_dx_m_s"] == pytest.approx(2e-4, rel=0.02)


def test_a_regular_train_checks_exactly():
    from pipeline.frequency import branch_frequency

    assert abs(branch_frequency(np.array([0.1, 0.35, 0.6])) - 4.0) < 1e-12
    assert np.isnan(branch_frequency(np.array([0.2])))
    df = pd.DataFrame({"branch": ["+", "+", "+"], "t_center_s": [0.0, 0.1, 0.2], "dx_um": [50.0, 50.0, 50.0]})
    out = frequency_summary(df, 0.5e-3)
    # n = 10 Hz, n dx = 0.5 mm/s = V0: the check is 1 to rounding
    assert abs(out["frequency_plus_hz"] - 10.0) < 1e-9
    assert abs(out["n_dx_over_v0"]["+"] - 1.0) < 1e-9
