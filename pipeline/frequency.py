"""Wave frequency per branch, V0 from the long-time drift of the texture, and the check n·Δx = V0.

Each wave slips the interface by Δx, so waves of one branch repeat at
``n = V0 / Δx``. The frequency is measured from the times the waves cross the
centre of the view; V0 from the displacement of the texture between the
beginning and the end of the recording (when it spans at least two waves).
"""
from __future__ import annotations

import numpy as np

from .drift import texture_drift_v0  # re-exported: V0 from the images lives in pipeline.drift

__all__ = ["branch_frequency", "texture_drift_v0", "frequency_summary"]


def branch_frequency(t_centre_s: np.ndarray) -> float:
    """Frequency (Hz) of a train of waves from their centre-crossing times (NaN if < 2).

    ``(N - 1) / (t_last - t_first)``: the mean period of the train.

    Examples
    --------
    >>> branch_frequency(np.array([0.1, 0.35, 0.6]))
    4.0
    """
    t = np.sort(np.asarray(t_centre_s, float))
    t = t[np.isfinite(t)]
    if t.size < 2 or t[-1] <= t[0]:
        return float("nan")
    return float((t.size - 1) / (t[-1] - t[0]))


def frequency_summary(waves_df, v0_m_s: float | None, v0_measured_m_s: float | None) -> dict:
    """Frequencies per branch and the check n·Δx / V0 (1 when consistent)."""
    out = {}
    for br, key in (("+", "frequency_plus_hz"), ("-", "frequency_minus_hz")):
        sub = waves_df[waves_df["branch"] == br] if len(waves_df) else waves_df
        out[key] = branch_frequency(sub["t_center_s"].to_numpy()) if len(sub) else float("nan")
    v0 = v0_m_s if v0_m_s is not None else v0_measured_m_s
    checks = {}
    for br, key in (("+", "frequency_plus_hz"), ("-", "frequency_minus_hz")):
        n = out[key]
        if len(waves_df) and np.isfinite(n) and v0 is not None and np.isfinite(v0) and v0 != 0:
            dx = float(np.nanmedian(waves_df.loc[waves_df["branch"] == br, "dx_um"])) * 1e-6
            checks[br] = float(n * dx / v0) if np.isfinite(dx) else float("nan")
    out["n_dx_over_v0"] = checks
    out["v0_used_for_check_m_s"] = v0
    return out
