"""summary.json of an analysis: counts, frequencies, V0, verdicts, parameters, warnings.

:func:`build_summary` assembles it from the linked waves table and the
measurement's own summary; :func:`v0_estimates` decides which V0 the theory
link uses; :func:`plausibility_warnings` names what a plausible mistake (a
wrong unit, a wrong direction, a wrong V0) would look like in the results,
each as one line naming the flag or key to check.
"""
from __future__ import annotations

import math
import os
import warnings
from typing import Any, Mapping

import numpy as np
import pandas as pd

from . import schema
from .errors import DetwaveWarning

__all__ = ["v0_estimates", "plausibility_warnings", "build_summary", "COLUMN_DOC", "SCHEMA"]

SCHEMA = "detwave.summary/2"

#: Density of PDMS (kg/m³) for the shear-wave speed √(G/ρ) (Sylgard 184: 965–1030).
RHO_PDMS = 1000.0
#: A wave faster than this is no detachment wave in a soft solid whatever G is (m/s).
C_IMPLAUSIBLE_M_S = 5.0
#: Standard errors two estimates may differ by before they are said to disagree.
DISAGREE_SIGMAS = 3.0
#: n·Δx/V0 outside this range (beyond its errors) is named as an inconsistency.
N_DX_RANGE = (0.5, 2.0)

#: waves.csv columns that summary.json["columns"] leaves out (none: every column is documented).
SUMMARY_UNDOCUMENTED = ()

#: Meaning of every waves.csv column (:mod:`pipeline.schema`): the measured ones, then the link's.
COLUMN_DOC = schema.meanings("waves.csv", exclude=SUMMARY_UNDOCUMENTED)


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(float(v))


def _num(v: Any) -> float:
    return float(v) if _finite(v) else math.nan


def v0_estimates(msum: Mapping[str, Any], given_m_s: float | None, given_source: str | None) -> dict:
    """The V0 estimates of a recording and the one the theory link uses.

    Two estimates come from the images: the texture's drift over whole cycles
    (``measured_m_s``) and the waves' slip, V0 = Σ n·Δx (``from_n_dx_m_s``);
    ``agreement_sigmas`` is their difference over its standard error. The link
    uses a given V0, else the drift, else n·Δx (``used_source``: the parameter's
    source, ``"texture drift"`` or ``"n·dx"``).

    Examples
    --------
    >>> v = v0_estimates({"v0_measured_m_s": 2.5e-4, "v0_measured_stderr_m_s": 1e-6,
    ...                   "v0_from_n_dx_m_s": 2.49e-4, "v0_from_n_dx_m_s_stderr": 2e-6}, None, None)
    >>> v["used_source"], round(v["agreement_sigmas"], 2)
    ('texture drift', 0.45)
    """
    drift, drift_se = _num(msum.get("v0_measured_m_s")), _num(msum.get("v0_measured_stderr_m_s"))
    drift = abs(drift) if _finite(drift) and drift != 0 else math.nan
    ndx, ndx_se = _num(msum.get("v0_from_n_dx_m_s")), _num(msum.get("v0_from_n_dx_m_s_stderr"))
    ndx = ndx if _finite(ndx) and ndx > 0 else math.nan
    se = math.hypot(drift_se, ndx_se) if _finite(drift_se) and _finite(ndx_se) else math.nan
    agree = abs(drift - ndx) / se if math.isfinite(drift) and math.isfinite(ndx) and se > 0 else math.nan
    if given_m_s is not None:
        used, used_se, source = float(given_m_s), 0.0, given_source
    elif math.isfinite(drift):
        used, used_se, source = drift, drift_se if math.isfinite(drift_se) else 0.0, "texture drift"
    elif math.isfinite(ndx):
        used, used_se, source = ndx, ndx_se if math.isfinite(ndx_se) else 0.0, "n·dx"
    else:
        used, used_se, source = math.nan, math.nan, None
    return {"given_m_s": given_m_s, "given_source": given_source, "measured_m_s": drift,
            "measured_stderr_m_s": drift_se, "from_n_dx_m_s": ndx, "from_n_dx_stderr_m_s": ndx_se,
            "agreement_sigmas": agree, "used_m_s": used, "used_stderr_m_s": used_se, "used_source": source}


def _flag(name: str, source: str | None) -> str:
    """How the user sets a parameter, for a warning: the flag and the recording.toml key."""
    flags = {"v0": ("--v0-mm-s", "v0_mm_s"), "px": ("--pixel-size-um", "pixel_size_um"),
             "dt": ("--frame-interval-ms", "frame_interval_ms"),
             "dir": ("--sliding-direction", "sliding_direction"), "g": ("--shear-modulus-mpa", "shear_modulus_mpa")}
    flag, key = flags[name]
    if source in ("config", "sidecar"):
        return f"{key} in recording.toml"
    return f"{flag} (or {key} in recording.toml)"


def plausibility_warnings(waves: pd.DataFrame, v0: Mapping[str, Any], freq: Mapping[str, Any],
                          values: Mapping[str, Any], sources: Mapping[str, Any]) -> list[str]:
    """What in the results points at a wrong parameter, one line each naming what to check.

    * a given V0 and a measured one that disagree beyond :data:`DISAGREE_SIGMAS` errors
      (and by more than 20 %);
    * n·Δx/V0 outside :data:`N_DX_RANGE` beyond its errors;
    * |c| beyond the shear-wave speed √(G/ρ) (G known) or beyond :data:`C_IMPLAUSIBLE_M_S`;
    * unit slips against the stated sliding direction (Δx is along V0 on both branches);
    * a "wave" moving with the material at V0 (a mark carried by steady sliding).

    Examples
    --------
    >>> w = pd.DataFrame({"wave_id": [0], "c_m_s": [50.0]})       # 50 m/s: no detachment wave
    >>> plausibility_warnings(w, {"used_m_s": 5e-4}, {}, {}, {})[0][:36]
    '1 wave(s) faster than 5 m/s, far bey'
    """
    out: list[str] = []
    given = v0.get("given_m_s")
    for name, key, se_key in (("texture drift", "measured_m_s", "measured_stderr_m_s"),
                              ("n·Δx of the waves", "from_n_dx_m_s", "from_n_dx_stderr_m_s")):
        m, se = _num(v0.get(key)), _num(v0.get(se_key))
        if given is None or not math.isfinite(m):
            continue
        tol = max(DISAGREE_SIGMAS * (se if math.isfinite(se) else 0.0), 0.2 * m)
        if abs(given - m) > tol:
            out.append(f"the given V0 = {given * 1e3:.4g} mm/s disagrees with the V0 = {m * 1e3:.4g} mm/s "
                       f"measured from the {name}: check {_flag('v0', sources.get('v0_m_s'))} "
                       f"(a factor {given / m:.3g})")
            break
    for br, b in (freq.get("branches") or {}).items():
        r, se = _num(b.get("n_dx_over_v0")), _num(b.get("n_dx_over_v0_stderr"))
        # judged only where its error is known (three waves or more): two waves give one interval
        if v0.get("used_source") == "n·dx" or not (math.isfinite(r) and math.isfinite(se)):
            continue
        lo, hi = N_DX_RANGE
        s = DISAGREE_SIGMAS * se
        if r + s < lo or r - s > hi:
            out.append(f"n·Δx/V0 = {r:.3g} ± {se:.2g} on the {br} branch (1 for a steady stick-slip train): "
                       f"check {_flag('v0', sources.get('v0_m_s'))}, {_flag('px', sources.get('pixel_size_m'))} "
                       f"and {_flag('dt', sources.get('frame_interval_s'))}")
    if len(waves) and "c_m_s" in waves:
        c = np.abs(waves["c_m_s"].to_numpy(float))
        g = values.get("shear_modulus_pa")
        cs = math.sqrt(g / RHO_PDMS) if _finite(g) and g > 0 else math.nan
        limit, what = ((cs, f"the shear-wave speed √(G/ρ) = {cs:.3g} m/s") if math.isfinite(cs)
                       else (C_IMPLAUSIBLE_M_S, f"{C_IMPLAUSIBLE_M_S:g} m/s, far beyond any detachment wave"))
        fast = np.flatnonzero(c > limit)
        if fast.size:
            out.append(f"{fast.size} wave(s) faster than {what} (up to |c| = {np.nanmax(c):.3g} m/s): check "
                       f"{_flag('px', sources.get('pixel_size_m'))} and {_flag('dt', sources.get('frame_interval_s'))}")
    v_used = _num(v0.get("used_m_s"))
    if len(waves) and "c_m_s" in waves and math.isfinite(v_used) and v_used > 0:
        # a dark feature carried by the material moves at V0 along V0: a mark, not a detachment wave
        c = waves["c_m_s"].to_numpy(float)
        se = waves["c_stderr_m_s"].to_numpy(float) if "c_stderr_m_s" in waves else np.zeros_like(c)
        near = np.isfinite(c) & (np.abs(c - v_used) <= np.maximum(3 * np.nan_to_num(se), 0.05 * v_used))
        for k in np.flatnonzero(near):
            out.append(f"wave {waves['wave_id'].iloc[k]} moves with the material (c = {c[k] * 1e3:.4g} mm/s, "
                       f"V0 = {v_used * 1e3:.4g} mm/s): probably a mark carried by steady sliding, not a "
                       "detachment wave; check the recording and --v0-mm-s")
    if len(waves) and "dx_um" in waves:
        dx = waves["dx_um"].to_numpy(float)
        se = waves["dx_stderr_um"].to_numpy(float) if "dx_stderr_um" in waves else np.zeros_like(dx)
        against = np.isfinite(dx) & (dx + 3 * np.nan_to_num(se) < 0)
        if against.sum() > 0.5 * np.isfinite(dx).sum():
            out.append(f"{int(against.sum())} of {int(np.isfinite(dx).sum())} wave(s) slip against the stated "
                       f"sliding direction {values.get('sliding_direction')} (Δx < 0; the unit slip is along V0 "
                       f"on both branches): check {_flag('dir', sources.get('sliding_direction'))}")
    return out


def _verdicts(linked: pd.DataFrame, frame_interval_s: float | None) -> list[dict]:
    from .verdict import wave_sentence

    out = []
    for row in linked.to_dict("records"):
        out.append({
            "wave_id": row.get("wave_id"), "branch": row.get("branch"), "admissible": row.get("admissible"),
            "p_admissible": row.get("p_admissible"), "v0_over_c": row.get("v0_over_c"),
            "v0_over_c_stderr": row.get("v0_over_c_stderr"), "tau_r_over_g": row.get("tau_r_over_g_used"),
            "tau_r_over_g_stderr": row.get("tau_r_over_g_used_stderr"), "tau_source": row.get("tau_source"),
            "margin": row.get("margin"), "margin_stderr": row.get("margin_stderr"),
            "slip_profile_rmse": row.get("slip_profile_rmse"), "complete": row.get("complete"),
            "text": wave_sentence(row, frame_interval_s=frame_interval_s),
        })
    return out


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def overall_sentence(verdicts: list[dict], n_plus: int, n_minus: int, reason: str | None = None) -> str:
    """The one-line result: counts per branch and per verdict class.

    Examples
    --------
    >>> overall_sentence([{"admissible": "yes"}, {"admissible": "marginal"}], 2, 0)
    '2 waves: 2 Schallamach (+), 0 separation (−); 1 admitted by the theory, 0 not admitted, 1 marginal, 0 undecided.'
    """
    if not verdicts:
        return "No wave was found, so there is nothing to compare with the theory." + (f" ({reason})" if reason else "")
    count = {c: sum(1 for v in verdicts if v["admissible"] == c) for c in ("yes", "no", "marginal", "undecided")}
    return (f"{_plural(len(verdicts), 'wave')}: {n_plus} Schallamach (+), {n_minus} separation (−); "
            f"{count['yes']} admitted by the theory, {count['no']} not admitted, {count['marginal']} marginal, "
            f"{count['undecided']} undecided.")


def build_summary(rec, msum: Mapping[str, Any], linked: pd.DataFrame, values: Mapping[str, Any],
                  sources: Mapping[str, Any], files: Mapping[str, Any], v0: Mapping[str, Any], duration: float,
                  trace, parameters: Mapping[str, tuple]) -> dict:
    """summary.json (without ``provenance``, ``run`` and ``warnings``, which the job adds).

    ``parameters`` is the job's parameter table (name -> (unit, default, flag, toml key)).
    """
    from .frequency import frequency_summary

    n_plus = int((linked["branch"] == "+").sum()) if "branch" in linked else 0
    n_minus = int((linked["branch"] == "-").sum()) if "branch" in linked else 0
    check_v0 = v0.get("used_m_s") if v0.get("used_source") != "n·dx" else None
    freq = frequency_summary(linked, check_v0, v0.get("used_stderr_m_s")) if len(linked) else \
        {"frequency_plus_hz": math.nan, "frequency_minus_hz": math.nan, "branches": {}}
    md = rec.metadata
    verdicts = _verdicts(linked, md.frame_interval_s)
    classes = {c: sum(1 for v in verdicts if v["admissible"] == c) for c in ("yes", "no", "marginal", "undecided")}
    params = {}
    for name, (unit, _default, flag, key) in parameters.items():
        v = values.get(name)
        if name == "shear_force" and v is not None:
            v = trace.source if trace is not None else os.fspath(v)
        params[name] = {"value": v, "unit": unit, "source": sources.get(name), "flag": flag, "config_key": key}
    warnings_ = plausibility_warnings(linked, v0, freq, values, sources)
    for br, b in freq["branches"].items():
        for t_from, t_to, k in b.get("missed", []):
            warnings_.append(f"{_plural(k, 'wave')} of the {br} branch probably missed between t = {t_from:.4g} s and "
                             f"{t_to:.4g} s (an interval {k + 1}× the train's period): counted in n, not measured")
    for text in warnings_:
        warnings.warn(text, DetwaveWarning, stacklevel=2)
    return {
        "schema": SCHEMA,
        "recording": {
            "path": str(getattr(rec, "path", "")), "format": getattr(rec, "format", None),
            "n_frames": len(rec), "shape": list(rec.shape), "dtype": str(rec.dtype),
            "duration_s": duration, "pixel_size_m": md.pixel_size_m, "frame_interval_s": md.frame_interval_s,
            "bit_depth": md.bit_depth, "has_timestamps": md.has_timestamps,
            "dropped_frames": list(md.dropped_frames or []),
            "description": values.get("description"),
            "camera": dict(getattr(md, "camera", None) or {}),  # what the camera wrote (source "camera")
        },
        "counts": {"n_waves": len(verdicts), "n_plus": n_plus, "n_minus": n_minus,
                   **({"n_complete": int(linked["complete"].astype(bool).sum())} if "complete" in linked else {})},
        "frequency_hz": {"+": freq["frequency_plus_hz"], "-": freq["frequency_minus_hz"]},
        "frequency": freq["branches"],
        "v0": dict(v0),
        "n_dx_vs_v0": {br: {k: b[k] for k in ("frequency_hz", "stderr_hz", "mean_dx_m", "mean_dx_stderr_m",
                                              "n_dx_m_s", "n_dx_m_s_stderr", "v0_m_s", "n_dx_over_v0",
                                              "n_dx_over_v0_stderr")}
                       for br, b in freq["branches"].items()},
        "theory": {
            "nu": values.get("nu"), "sigma_r_over_g": values.get("sigma_r_over_g"),
            "n_admissible": classes["yes"], "n_not_admissible": classes["no"],
            "n_marginal": classes["marginal"], "n_undecided": classes["undecided"],
            "confidence": 0.95,
            "overall": overall_sentence(verdicts, n_plus, n_minus, msum.get("reason")),
            "verdicts": verdicts,
        },
        "parameters": params,
        "files": dict(files),
        "force_trace": None if trace is None else {
            "path": trace.source, "n_samples": len(trace), "t_first_s": float(trace.time_s[0]),
            "t_last_s": float(trace.time_s[-1]),
        },
        "measurement": dict(msum),
        "columns": COLUMN_DOC,
    }
