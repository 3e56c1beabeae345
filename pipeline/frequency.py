"""Wave frequency per branch, V0 from the long-time drift of the texture, and the check n·Δx = V0.

Each wave slips the interface by Δx, so waves of one branch repeat at
``n = V0 / Δx``. The frequency is measured from the times the waves cross the
centre of the view; V0 from the displacement of the texture between the
beginning and the end of the recording (when it spans at least two waves).
"""
from __future__ import annotations

import math

import numpy as np

from .drift import texture_drift_v0  # re-exported: V0 from the images lives in pipeline.drift

__all__ = ["branch_frequency", "train_frequency", "texture_drift_v0", "frequency_summary"]


#: An interval this many times the train's median interval holds missed waves (if the rest agree).
MISSED_WAVE_RATIO = 1.6


def branch_frequency(t_centre_s: np.ndarray) -> float:
    """Frequency (Hz) of a train of waves from their centre-crossing times (NaN if < 2).

    The value of :func:`train_frequency` (the one definition), without its error.

    Examples
    --------
    >>> branch_frequency(np.array([0.1, 0.35, 0.6]))
    4.0
    """
    return train_frequency(t_centre_s)["frequency_hz"]


def train_frequency(t_centre_s: np.ndarray) -> dict:
    """Frequency n of a train of waves, with its standard error, from the intervals between them.

    ``t_centre_s`` are the times the waves cross the centre of the view (a wave
    cut off by the recording's ends before it gets there has none, NaN, and is
    not used). n is the inverse of the mean interval between consecutive waves,
    ``(N − 1)/(t_N − t_1)``; its standard error that of a renewal process,
    ``n · sd(interval) / (mean(interval) √(N − 1))`` (NaN with one interval).
    When a few intervals are whole multiples (≥ :data:`MISSED_WAVE_RATIO`) of
    the others, waves were missed there: they are counted as k intervals of
    the train and reported in ``missed``.

    Returns
    -------
    dict
        ``frequency_hz``, ``stderr_hz``, ``n_waves_used``, ``missed`` (list of
        (t_from, t_to, n_missed)).

    Examples
    --------
    >>> out = train_frequency(np.array([0.0, 0.2, 0.4, 0.8, 1.0]))   # one wave missed near 0.6 s
    >>> round(out["frequency_hz"], 6), out["missed"]
    (5.0, [(0.4, 0.8, 1)])
    """
    t = np.sort(np.asarray(t_centre_s, float))
    t = t[np.isfinite(t)]
    out = {"frequency_hz": float("nan"), "stderr_hz": float("nan"), "n_waves_used": int(t.size), "missed": []}
    d = np.diff(t)
    if d.size == 0 or not np.all(d > 0):
        return out
    k = np.ones(d.size)
    if d.size >= 3:
        med = float(np.median(d))
        ratio = d / med
        multiple = np.round(ratio)
        long = (ratio >= MISSED_WAVE_RATIO) & (np.abs(ratio - multiple) < 0.25)
        # only when the intervals other than the long ones agree (a train, not a random sequence)
        if long.any() and np.sum(~long) >= 2 and float(np.std(d[~long]) / np.mean(d[~long])) < 0.25:
            k = np.where(long, multiple, 1.0)
            out["missed"] = [(float(t[i]), float(t[i + 1]), int(k[i] - 1)) for i in np.flatnonzero(long)]
    period = d / k
    mean = float(np.sum(d) / np.sum(k))
    out["frequency_hz"] = 1.0 / mean
    if period.size >= 2:
        out["stderr_hz"] = float(np.std(period, ddof=1) / mean / math.sqrt(np.sum(k)) / mean)
    return out


def _mean_and_stderr(values: np.ndarray, stderrs: np.ndarray) -> tuple[float, float]:
    """Mean of per-wave values and its standard error (their scatter; one wave: its own error)."""
    ok = np.isfinite(values)
    v, se = values[ok], stderrs[ok]
    if v.size == 0:
        return float("nan"), float("nan")
    if v.size == 1:
        return float(v[0]), float(se[0]) if np.isfinite(se[0]) else float("nan")
    return float(np.mean(v)), float(np.std(v, ddof=1) / math.sqrt(v.size))


def _ratio_stderr(value: float, *pairs: tuple[float, float]) -> float:
    """Standard error of a product/quotient from the relative errors of its factors (NaN if one is unknown)."""
    if not np.isfinite(value) or any(not np.isfinite(se) for _, se in pairs):
        return float("nan")     # an unknown error leaves the product's error unknown
    return abs(value) * math.sqrt(sum((se / x) ** 2 for x, se in pairs if x))


def frequency_summary(waves_df, v0_m_s: float | None, v0_stderr_m_s: float | None = None) -> dict:
    """Frequency per branch, V0 from n·Δx, and the check n·Δx/V0 — the one home of all three.

    Per branch (``"+"``, ``"-"``): :func:`train_frequency` over the waves that
    cross the centre of the view, the mean unit slip Δx of the same waves and
    n·Δx (each with its standard error), and ``n_dx_over_v0`` = n·Δx/V0 with
    its error (V0 given or measured by the texture drift; NaN without V0). A
    consistent train has n·Δx/V0 = 1 when one branch carries all the slip; with
    both, their sum ``v0_from_n_dx_m_s`` = Σ n·Δx is the V0 the waves account for.

    Parameters
    ----------
    waves_df : DataFrame
        Columns ``branch, t_center_s, dx_um, dx_stderr_um``.
    v0_m_s, v0_stderr_m_s : float or None
        V0 to check against, and its standard error (None or 0: exact).

    Returns
    -------
    dict
        ``frequency_plus_hz``, ``frequency_minus_hz`` (as before), ``branches``
        {branch: {...}}, ``v0_from_n_dx_m_s`` and its ``_stderr``, ``n_dx_over_v0``
        {branch: ratio}, ``v0_used_for_check_m_s``.

    Examples
    --------
    >>> import pandas as pd
    >>> w = pd.DataFrame({"branch": ["+"] * 3, "t_center_s": [0.1, 0.2, 0.3], "dx_um": [50.0] * 3,
    ...                   "dx_stderr_um": [0.5] * 3})
    >>> out = frequency_summary(w, 5e-4)      # 10 Hz × 50 µm = 0.5 mm/s
    >>> out["frequency_plus_hz"], round(out["branches"]["+"]["n_dx_over_v0"], 12)
    (10.0, 1.0)
    """
    v0 = float(v0_m_s) if v0_m_s is not None and np.isfinite(v0_m_s) and v0_m_s > 0 else float("nan")
    v0_se = float(v0_stderr_m_s) if v0_stderr_m_s is not None and np.isfinite(v0_stderr_m_s) else 0.0
    out: dict = {"branches": {}, "n_dx_over_v0": {}}
    total, total_var = 0.0, 0.0
    for br, key in (("+", "frequency_plus_hz"), ("-", "frequency_minus_hz")):
        sub = waves_df[waves_df["branch"] == br] if len(waves_df) else waves_df
        if not len(sub):
            out[key] = float("nan")
            continue
        used = sub[np.isfinite(sub["t_center_s"].to_numpy(float))]
        freq = train_frequency(used["t_center_s"].to_numpy(float))
        se_col = used["dx_stderr_um"] if "dx_stderr_um" in used else np.full(len(used), np.nan)
        dx_um, dx_se_um = _mean_and_stderr(used["dx_um"].to_numpy(float), np.asarray(se_col, float))
        n, n_se = freq["frequency_hz"], freq["stderr_hz"]
        n_dx = n * dx_um * 1e-6
        n_dx_se = _ratio_stderr(n_dx, (n, n_se), (dx_um, dx_se_um))
        ratio = n_dx / v0 if np.isfinite(v0) else float("nan")
        out[key] = n
        out["branches"][br] = {
            **freq, "mean_dx_m": dx_um * 1e-6, "mean_dx_stderr_m": dx_se_um * 1e-6,
            "n_dx_m_s": n_dx, "n_dx_m_s_stderr": n_dx_se, "v0_m_s": v0,
            "n_dx_over_v0": ratio, "n_dx_over_v0_stderr": _ratio_stderr(ratio, (n_dx, n_dx_se), (v0, v0_se)),
        }
        out["n_dx_over_v0"][br] = ratio
        if np.isfinite(n_dx):
            total += n_dx
            total_var += n_dx_se ** 2 if np.isfinite(n_dx_se) else float("nan")
    has = any(np.isfinite(b["n_dx_m_s"]) for b in out["branches"].values())
    out["v0_from_n_dx_m_s"] = total if has else float("nan")
    out["v0_from_n_dx_m_s_stderr"] = math.sqrt(total_var) if has else float("nan")
    out["v0_used_for_check_m_s"] = v0 if np.isfinite(v0) else None
    return out
