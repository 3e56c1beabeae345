"""Link measured waves to the elastodynamic theory.

For every wave of a :class:`pipeline.measure.Measurement` this module computes
the theory's wave parameters from the observation (paper, Sec. "Mechanics"):

* ``V0/c`` signed by the branch (c is signed along V0), ``α = π|V0/c|``,
  ``k = 2π|V0/c|/Δx`` and ``a = tan(α/2)``;
* ``τ_r/G`` from the shear-force trace, when given (mean stress over the stick
  phase before the wave, :func:`pipeline.forcetrace.stick_phase_stress`);
* ``τ_r/G`` fitted to the observed slip profile u_x(t): the theory's
  ``u_x/Δx`` as a function of ``η = k(x − c t)`` (``theory.solve``) has a shape
  that depends on τ_r/G; bounded least squares over ``τ_r/G ∈ [0, 4/π)`` and a
  time offset;
* whether the wave is admissible on its branch with the τ_r/G available (the
  force trace's if given, else the fit's) and its margin to the existence
  boundary (``theory.existence``);
* the RMSE of the observed against the predicted slip profile (at the τ_r/G
  used: the force trace's, an independent test, else the fit's), in units of Δx,
  and the RMSE of the free fit.

The slip-profile fit and the wave geometry are :mod:`pipeline.link.slip_fit`;
the theory package is imported lazily so that a measurement can be linked
(with missing verdicts, and a reason) even where part of it is unavailable.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import pandas as pd

from .. import schema
from .slip_fit import MIN_SAMPLES_DURING_SLIP, TAU_MAX, SlipFit, fit_slip_profile, predict_slip, wave_geometry

__all__ = [
    "LINK_COLUMNS",
    "TAU_MAX",
    "TAU_FIT_SYSTEMATIC_STDERR",
    "wave_geometry",
    "SlipFit",
    "fit_slip_profile",
    "predict_slip",
    "verdict",
    "tau_admissible_max",
    "link_waves",
]

#: Systematic error of τ_r/G fitted to a slip profile, added in quadrature to its statistical
#: error for the verdict: fits of synthetic waves of known τ_r/G miss it by 0.25 RMS (up to 0.4),
#: far beyond their statistical errors (scripts/verdict_check.py, docs/verdicts.md).
TAU_FIT_SYSTEMATIC_STDERR = 0.25

#: Columns :func:`link_waves` adds to the measured ones, in this order (documented in :mod:`pipeline.schema`).
LINK_COLUMNS = schema.names("waves.csv", producer=schema.LINK)



def verdict(v0_over_c: float, tau_r_over_g: float, nu: float, sigma_r_over_g: float = 0.0,
            tip_zone: float | None = None) -> dict[str, Any]:
    """Admissibility of a wave on its branch and its margin to the existence boundary.

    The verdict is one theory call (:func:`pipeline.verdict.theory_point`, i.e.
    ``theory.existence.classify``): its slip condition and margin; the bound at
    this τ_r/G is ``theory.existence.max_abs_v0_over_c``.

    Returns
    -------
    dict
        ``admissible`` (bool or None), ``max_abs_v0_over_c`` (the boundary at this
        τ_r/G), ``margin`` (as ``theory.existence.margin``: > 0 inside the
        admissible region), ``note``, and ``point`` (the theory's
        ``WaveVerdict``, None when there is none).

    Examples
    --------
    >>> v = verdict(0.1, 0.5, nu=0.5)
    >>> v["admissible"], round(v["max_abs_v0_over_c"], 3)
    (True, 0.809)
    """
    out: dict[str, Any] = {"admissible": None, "max_abs_v0_over_c": math.nan, "margin": math.nan, "note": "",
                           "point": None}
    if not (math.isfinite(v0_over_c) and math.isfinite(tau_r_over_g)):
        out["note"] = "no τ_r/G available" if math.isfinite(v0_over_c) else "V0/c unknown"
        return out
    try:
        from theory import existence

        from ..verdict import theory_point
    except ImportError as exc:  # pragma: no cover - theory not installed
        out["note"] = f"theory.existence unavailable ({exc})"
        return out
    kw = dict(nu=nu, sigma_r_over_g=sigma_r_over_g)
    branch = "+" if v0_over_c > 0 else "-"
    try:
        out["max_abs_v0_over_c"] = float(existence.max_abs_v0_over_c(
            tau_r_over_g, branch=branch, **kw, **({} if tip_zone is None else {"tip_zone": float(tip_zone)})))
        point = theory_point(v0_over_c, tau_r_over_g, tip_zone=tip_zone, **kw)
        out.update(admissible=bool(point.slip_ok), margin=float(point.margin_slip), point=point)
    except ValueError as exc:  # e.g. |V0/c| >= 1: no theory wave at all
        out["note"] = f"theory: {' '.join(str(exc).split())}"
        if abs(v0_over_c) >= 1:
            out["admissible"] = False
    return out


def tau_admissible_max(v0_over_c: float, nu: float, sigma_r_over_g: float = 0.0,
                       tip_zone: float | None = None) -> float:
    """Largest τ_r/G at which the theory admits a wave with this signed V0/c (NaN if unknown).

    A verdict that needs no τ_r/G: the wave exists if the remote shear stress
    was at most this (``theory.existence.tau_range``).

    Examples
    --------
    >>> round(tau_admissible_max(0.1, 0.5), 3) > 1.0
    True
    """
    if not (math.isfinite(v0_over_c) and 0 < abs(v0_over_c) < 1):
        return 0.0 if math.isfinite(v0_over_c) and abs(v0_over_c) >= 1 else math.nan
    from theory import existence

    kw = {} if tip_zone is None else {"tip_zone": float(tip_zone)}
    try:
        lo, hi = existence.tau_range(v0_over_c, nu=nu, sigma_r_over_g=sigma_r_over_g, **kw)
    except ValueError:
        return math.nan
    lo, hi = float(np.asarray(lo)), float(np.asarray(hi))
    return hi if hi >= max(lo, 0.0) else 0.0


def _v0_over_c_stderr(v0_m_s: float, v0_stderr_m_s: float, c_m_s: float, c_stderr_m_s: float) -> float:
    """Standard error of V0/c from those of V0 and c (first order, independent errors)."""
    if not (math.isfinite(v0_m_s) and math.isfinite(c_m_s) and c_m_s != 0):
        return math.nan
    rel = sum((se / abs(val)) ** 2 for se, val in ((v0_stderr_m_s, v0_m_s), (c_stderr_m_s, c_m_s))
              if math.isfinite(se) and val != 0)
    return abs(v0_m_s / c_m_s) * math.sqrt(rel)


@dataclass(frozen=True)
class _LinkInputs:
    """What :func:`link_waves` links every wave with."""

    profiles: Mapping[Any, pd.DataFrame]
    force: Mapping[Any, float]
    force_se: Mapping[Any, float]
    v0_m_s: float
    v0_stderr_m_s: float
    nu: float
    sigma_r_over_g: float
    tip_length_m: float | None
    sliding_sign: int


def _tau_used(wave_id: Any, fit: SlipFit, inp: _LinkInputs, notes: list[str]) -> tuple[float, str, float, float]:
    """(τ_r/G used, its source, its standard error, the force trace's τ_r/G): the force trace's
    if it covers the wave's stick phase, else the slip fit's (with its systematic error)."""
    tau_force = float(inp.force.get(wave_id, math.nan))
    if wave_id in inp.force and not math.isfinite(tau_force):
        notes.append("force: the trace has no sample in the stick phase before this wave")
    if math.isfinite(tau_force):
        return tau_force, "force", float(inp.force_se.get(wave_id, math.nan)), tau_force
    if math.isfinite(fit.tau_r_over_g):
        return fit.tau_r_over_g, "fit", math.hypot(fit.tau_stderr, TAU_FIT_SYSTEMATIC_STDERR), tau_force
    return math.nan, "none", math.nan, tau_force


def _link_one(w: Any, inp: _LinkInputs) -> dict[str, Any]:
    """The link columns of one wave before its verdict: geometry, τ_r/G (fit, force, used), the
    prediction's RMSE; ``_notes``, ``_dx_m``, ``_fit_note``, ``_fit`` for the verdict step."""
    wave_id = getattr(w, "wave_id")
    c = float(getattr(w, "c_m_s"))
    dx_m = float(getattr(w, "dx_um")) * 1e-6
    geo = wave_geometry(inp.v0_m_s, c, dx_m)
    notes: list[str] = []
    kw = dict(c_m_s=c, dx_m=dx_m, v0_m_s=inp.v0_m_s, nu=inp.nu, sigma_r_over_g=inp.sigma_r_over_g,
              sliding_sign=inp.sliding_sign)
    fit = fit_slip_profile(inp.profiles.get(wave_id), **kw) if math.isfinite(geo["v0_over_c"]) \
        else SlipFit(note="V0 unknown")
    if fit.note:
        notes.append(f"fit: {fit.note}")
    tau_used, source, tau_se, tau_force = _tau_used(wave_id, fit, inp, notes)
    # the theory's prediction at the τ_r/G used (from the force trace: an independent test of the theory)
    pred = fit if source == "fit" else SlipFit()
    if source == "force" and wave_id in inp.profiles:
        pred = fit_slip_profile(inp.profiles.get(wave_id), tau_fixed=tau_force, **kw)
        if pred.note:
            notes.append(f"prediction: {pred.note}")
    elif source == "fit" and fit.n_inside < MIN_SAMPLES_DURING_SLIP:
        notes.append(f"no RMSE: {fit.n_inside} slip samples inside the slip ramp (need {MIN_SAMPLES_DURING_SLIP})")
    c_se = float(getattr(w, "c_stderr_m_s", math.nan))
    return {
        "v0_m_s": inp.v0_m_s, **geo,
        "tau_r_over_g_fit": fit.tau_r_over_g,
        "tau_r_over_g_fit_stderr": fit.tau_stderr if math.isfinite(fit.tau_r_over_g) else math.nan,
        "fit_time_offset_s": fit.time_offset_s,
        "tau_r_over_g_force": tau_force, "tau_r_over_g_used": tau_used, "tau_source": source,
        "slip_profile_rmse": pred.rmse_ramp, "slip_fit_rmse": fit.rmse,
        "slip_profile_points": max(fit.n_points, pred.n_points),
        "v0_over_c_stderr": _v0_over_c_stderr(inp.v0_m_s, inp.v0_stderr_m_s, c, c_se),
        "tau_r_over_g_force_stderr": float(inp.force_se.get(wave_id, math.nan)),
        "tau_r_over_g_used_stderr": tau_se,
        "slip_ramp_points": pred.n_inside if source == "force" else fit.n_inside,
        "_notes": notes, "_dx_m": dx_m, "_fit_note": bool(fit.note), "_fit": {"fit": fit, "prediction": pred},
    }


def _judge(r: dict[str, Any], inp: _LinkInputs) -> None:
    """Add the verdict columns to one wave's row of :func:`_link_one` (the theory's point verdict
    once, its uncertainty, the gap condition and the tip rule, each wave with its own δ = 2ℓ/Δx)."""
    from ..verdict import gap_and_tip, tip_zone_of, uncertain_verdict

    notes = r.pop("_notes")
    fit_note = r.pop("_fit_note")
    dx_m = r.pop("_dx_m")
    nu, sigma = inp.nu, inp.sigma_r_over_g
    v0c, tau = r["v0_over_c"], r["tau_r_over_g_used"]
    delta = tip_zone_of(dx_m, inp.tip_length_m)
    v = verdict(v0c, tau, nu, sigma, tip_zone=delta)
    tm = tau_admissible_max(v0c, nu, sigma, tip_zone=delta)
    if v["note"] and not (fit_note and r["tau_source"] == "none"):  # the fit's note already says why
        # in the order of the per-wave code: fit note, force note, verdict note, prediction note
        at = len(notes) - (1 if notes and notes[-1].startswith("prediction: ") else 0)
        notes.insert(at, v["note"])
    u = uncertain_verdict(v0c, tau, v0_over_c_stderr=r["v0_over_c_stderr"],
                          tau_r_over_g_stderr=r["tau_r_over_g_used_stderr"], nu=nu, sigma_r_over_g=sigma,
                          tip_zone=delta, point=v["point"]) \
        if v["admissible"] is not None or math.isfinite(tau) else None
    r.update(gap_and_tip(v0c, tau, delta, dx_m, nu, sigma, point=v["point"]))
    if u is None:
        cls, p, mar, mar_se = ("no" if v["admissible"] is False else "undecided"), math.nan, v["margin"], math.nan
    else:
        cls, p, mar, mar_se = u.admissible, u.p_admissible, u.margin, u.margin_stderr
    r.update({"max_abs_v0_over_c": v["max_abs_v0_over_c"], "tau_r_over_g_admissible_max": tm,
              "admissible": cls, "p_admissible": p, "margin": mar, "margin_stderr": mar_se,
              "link_note": "; ".join(notes)})


def link_waves(
    waves: pd.DataFrame,
    slip_profiles: Mapping[Any, pd.DataFrame] | None,
    *,
    v0_m_s: float,
    nu: float,
    sigma_r_over_g: float = 0.0,
    tau_r_over_g_force: Mapping[Any, float] | None = None,
    tau_r_over_g_force_stderr: Mapping[Any, float] | None = None,
    v0_stderr_m_s: float = 0.0,
    tip_length_m: float | None = None,
    sliding_sign: int = +1,
    progress: bool = False,
) -> pd.DataFrame:
    """Add the theory link columns (:data:`LINK_COLUMNS`) to a table of measured waves.

    Parameters
    ----------
    waves : DataFrame
        One row per wave with at least ``wave_id, c_m_s, dx_um`` (and
        ``c_stderr_m_s`` for the verdict's uncertainty).
    slip_profiles : mapping wave_id -> DataFrame(t_s, x_m, ux_m), optional
    v0_m_s : float
        Sliding speed magnitude (m/s); NaN if unknown.
    nu, sigma_r_over_g : float
        Material and loading parameters for the theory.
    tau_r_over_g_force : mapping wave_id -> float, optional
        τ_r/G from the shear-force trace.
    tau_r_over_g_force_stderr : mapping wave_id -> float, optional
        Its standard errors.
    v0_stderr_m_s : float
        Standard error of V0 (0 for a given V0).
    tip_length_m : float, optional
        Tip length ℓ of the theory's tip rule, δ = 2ℓ/Δx per wave
        (default ``theory.verdict.DEFAULT_TIP_LENGTH_M``).
    sliding_sign : {+1, -1}
        Direction of V0 in the image.
    progress : bool
        Show a tqdm bar on stderr.

    Returns
    -------
    DataFrame
        ``waves`` with the link columns appended (same row order); ``admissible``
        is one of ``pipeline.verdict.VERDICT_CLASSES``.

    Examples
    --------
    >>> w = pd.DataFrame({"wave_id": [0], "c_m_s": [0.01], "dx_um": [50.0]})
    >>> out = link_waves(w, None, v0_m_s=1e-3, nu=0.5)
    >>> round(float(out.alpha[0]), 6), out.admissible[0]
    (0.314159, 'undecided')
    """
    inp = _LinkInputs(profiles=slip_profiles or {}, force=tau_r_over_g_force or {},
                      force_se=tau_r_over_g_force_stderr or {}, v0_m_s=v0_m_s, v0_stderr_m_s=v0_stderr_m_s,
                      nu=nu, sigma_r_over_g=sigma_r_over_g, tip_length_m=tip_length_m, sliding_sign=sliding_sign)
    iterator = waves.itertuples(index=False)
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(iterator, total=len(waves), desc="theory link", unit="wave", leave=False)
    # every fit first, then every verdict: the order of the theory's warnings in summary.json
    rows = [_link_one(w, inp) for w in iterator]
    for r in rows:
        _judge(r, inp)
    extra = pd.DataFrame(rows, index=waves.index) if rows else pd.DataFrame(columns=[*LINK_COLUMNS, "_fit"], index=waves.index)
    out = waves.copy()
    for col in LINK_COLUMNS:
        out[col] = extra[col] if col in extra else pd.Series(dtype=object)
    out.attrs["fits"] = {wid: f for wid, f in zip(waves["wave_id"].tolist(), extra["_fit"].tolist())} if rows else {}
    return out
