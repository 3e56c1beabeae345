"""Phase diagram, theory.phase: Eqs. pd1, pd2 solved independently here."""
import numpy as np
import pytest

from theory import phase


def test_thresholds_solve_pd1_pd2():
    """(T_wave + 4/π)√(πD/2) = 1 and T_crack √(πD/2) = 1 (Γ = G = 1 units)."""
    d = np.logspace(-3, 1, 50)
    tw, tc = phase.thresholds(d)
    np.testing.assert_allclose((tw + 4 / np.pi) * np.sqrt(np.pi * d / 2), 1.0, rtol=1e-14)
    np.testing.assert_allclose(tc * np.sqrt(np.pi * d / 2), 1.0, rtol=1e-14)


def test_critical_slip_is_where_wave_threshold_meets_existence_limit():
    dc = phase.critical_slip()
    tw, _ = phase.thresholds(dc)
    assert abs(tw - 4 / np.pi) < 1e-12
    # dimensional: Δx_C = π Γ²/(32 G²)
    assert abs(phase.critical_slip_m(2e6, 5e2) - np.pi * 5e2 ** 2 / (32 * 4e12)) < 1e-20


def test_onset_mode_and_classification_are_consistent():
    dc = phase.critical_slip()
    assert list(phase.onset_mode([dc / 2, 2 * dc])) == ["steady sliding", "stick-slip"]
    # below D_C no 'waves' point exists at any τ_r; above it some do
    t = np.linspace(0.0, 5.0, 2001)
    assert not np.any(phase.classify(t, dc / 2) == "waves")
    assert np.any(phase.classify(t, 2 * dc) == "waves")
    # 'sliding' starts exactly at the crack threshold
    _, tc = phase.thresholds(2 * dc)
    lab = phase.classify([tc * (1 - 1e-9), tc], 2 * dc)
    assert lab[1] == "sliding" and lab[0] != "sliding"


def test_bad_input():
    with pytest.raises(ValueError, match="dx_scaled"):
        phase.thresholds(-1.0)
    with pytest.raises(ValueError, match="shear_modulus_pa"):
        phase.critical_slip_m(0.0, 1.0)
