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

The theory package is imported lazily so that a measurement can be linked
(with missing verdicts, and a reason) even where part of it is unavailable.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import pandas as pd

from . import schema

__all__ = [
    "LINK_COLUMNS",
    "TAU_MAX",
    "wave_geometry",
    "SlipFit",
    "fit_slip_profile",
    "predict_slip",
    "verdict",
    "link_waves",
]

#: τ_r/G above which no wave exists on either branch (paper, Fig. bifDig).
TAU_MAX = 4.0 / math.pi

#: Fewer observed slip samples than this strictly between 5 % and 95 % of Δx: no τ_r/G fit.
MIN_SAMPLES_DURING_SLIP = 3

#: Largest standard error of a fitted τ_r/G that is still reported (the range is 0..4/π).
MAX_TAU_STDERR = 0.2

#: Systematic error of τ_r/G fitted to a slip profile, added in quadrature to its statistical
#: error for the verdict: fits of synthetic waves of known τ_r/G miss it by 0.25 RMS (up to 0.4),
#: far beyond their statistical errors (scripts/verdict_check.py, docs/verdicts.md).
TAU_FIT_SYSTEMATIC_STDERR = 0.25

#: Columns :func:`link_waves` adds to the measured ones, in this order (documented in :mod:`pipeline.schema`).
LINK_COLUMNS = schema.names("waves.csv", producer=schema.LINK)


def wave_geometry(v0_m_s: float, c_m_s: float, dx_m: float) -> dict[str, float]:
    """The theory's wave parameters from V0, the signed speed c and the slip Δx.

    Parameters
    ----------
    v0_m_s : float
        Sliding speed magnitude V0 (m/s).
    c_m_s : float
        Wave speed signed along V0 (m/s): > 0 on the + branch, < 0 on the −.
    dx_m : float
        Unit slip Δx (m).

    Returns
    -------
    dict
        ``v0_over_c`` (signed), ``alpha = π|V0/c|``, ``a = tan(α/2)``,
        ``k_per_m = 2π|V0/c|/Δx``; NaN where undefined.

    Examples
    --------
    >>> g = wave_geometry(1e-3, 0.01, 50e-6)
    >>> round(g["alpha"], 6), round(g["k_per_m"], 3)
    (0.314159, 12566.371)
    """
    v0_over_c = v0_m_s / c_m_s if (c_m_s and math.isfinite(c_m_s)) else math.nan
    alpha = math.pi * abs(v0_over_c)
    a = math.tan(alpha / 2) if alpha < math.pi else math.nan
    k = 2 * math.pi * abs(v0_over_c) / dx_m if (dx_m and dx_m > 0) else math.nan
    return {"v0_over_c": v0_over_c, "alpha": alpha, "a": a, "k_per_m": k}


@dataclass
class SlipFit:
    """Result of fitting the theory's slip profile to an observed one.

    Attributes
    ----------
    tau_r_over_g : float
        Fitted τ_r/G (NaN when no fit).
    time_offset_s : float
        Time at which the centre of the detached zone (η = 0) passes x = x_ref.
    x_ref_m : float
        Reference position of the time offset.
    rmse : float
        Root mean square of observed − predicted u_x over Δx.
    n_points : int
        Number of samples used.
    note : str
        Why there is no fit, or "".
    tau_stderr : float
        Standard error of τ_r/G (linear least squares at the fitted offset).
    n_inside : int
        Samples taken while the detached zone covered their point (|η| < α):
        only these carry the shape, hence τ_r/G.
    rmse_ramp : float
        RMSE over the ``n_inside`` samples only (the slip ramp; the plateaus
        before and after agree with any τ_r/G); NaN when fewer than
        :data:`MIN_SAMPLES_DURING_SLIP`.
    """

    tau_r_over_g: float = math.nan
    time_offset_s: float = math.nan
    x_ref_m: float = math.nan
    rmse: float = math.nan
    n_points: int = 0
    note: str = ""
    tau_stderr: float = math.nan
    n_inside: int = 0
    rmse_ramp: float = math.nan


class _SlipModel:
    """u_x/Δx of the theory as a function of τ_r/G at fixed ν, V0/c, σ_r/G.

    The singular integral equations are linear in their loads, so
    ``u_x(τ) = u_x(0) + τ (u_x(1) − u_x(0))`` exactly; two solutions serve a
    whole fit. The identity is checked once at τ = 0.5 and, if it failed (a
    future nonlinear model), every τ is solved for directly.
    """

    def __init__(self, nu: float, v0_over_c: float, sigma_r_over_g: float):
        from theory import solve

        self._solve = lambda tau: solve(nu=nu, v0_over_c=v0_over_c, tau_r_over_g=tau, sigma_r_over_g=sigma_r_over_g)
        self.sol0 = self._solve(0.0)
        self.sol1 = self._solve(1.0)
        eta = np.linspace(-0.9, 0.9, 7) * self.sol0.params.alpha
        mid = self._solve(0.5).ux_over_dx_eta(eta)
        lin = 0.5 * (self.sol0.ux_over_dx_eta(eta) + self.sol1.ux_over_dx_eta(eta))
        self.linear = bool(np.allclose(mid, lin, atol=1e-9))
        self._cache: dict[float, Any] = {}

    def solution(self, tau: float):
        if tau not in self._cache:
            self._cache[tau] = self._solve(tau)
        return self._cache[tau]

    def predict(self, tau: float, t_s, x_m, **kw) -> np.ndarray:
        if self.linear:
            u0 = predict_slip(self.sol0, t_s, x_m, **kw)
            u1 = predict_slip(self.sol1, t_s, x_m, **kw)
            return u0 + tau * (u1 - u0)
        return predict_slip(self.solution(tau), t_s, x_m, **kw)


def predict_slip(
    sol: Any, t_s: np.ndarray, x_m: np.ndarray, *, c_m_s: float, k_per_m: float,
    time_offset_s: float, x_ref_m: float, alpha: float,
) -> np.ndarray:
    """The theory's u_x/Δx at times ``t_s`` and positions ``x_m``.

    ``η = k((x − x_ref) − c (t − t_offset))`` so that the centre of the
    detached zone passes ``x_ref`` at ``t_offset``; η is clipped to [−π, π]
    (u_x is flat outside the detached zone |η| < α). ``t_s``, ``x_m`` and
    ``time_offset_s`` broadcast (e.g. many offsets as a column at once).
    """
    eta = k_per_m * ((np.asarray(x_m, float) - x_ref_m) - c_m_s * (np.asarray(t_s, float) - time_offset_s))
    eta = np.clip(eta, -math.pi, math.pi)
    out = np.empty_like(eta)
    inside = np.abs(eta) < alpha
    if np.any(inside):
        out[inside] = np.asarray(sol.ux_over_dx_eta(eta[inside]), dtype=float)
    if np.any(~inside):
        # outside the detached zone u_x is flat: 0 before the wave, Δx after it (paper, Eq. slipBC);
        # 'before' is η > α for c > 0 (the wave comes from smaller x) and η < −α for c < 0
        before = np.sign(c_m_s) * eta[~inside] > 0
        out[~inside] = np.where(before, 0.0, 1.0)
    return out


def _half_crossing_times(profile: pd.DataFrame, dx_m: float) -> tuple[np.ndarray, np.ndarray]:
    """For each observation point, the time its slip crosses Δx/2 (linear interpolation)."""
    xs, ts = [], []
    for x, grp in profile.groupby("x_m", sort=True):
        g = grp.sort_values("t_s")
        u = g["ux_m"].to_numpy(float) / dx_m
        t = g["t_s"].to_numpy(float)
        above = np.nonzero(u >= 0.5)[0]
        if above.size == 0 or above[0] == 0:
            continue
        i = above[0]
        u0, u1 = u[i - 1], u[i]
        frac = (0.5 - u0) / (u1 - u0) if u1 != u0 else 0.0
        xs.append(float(x))
        ts.append(float(t[i - 1] + frac * (t[i] - t[i - 1])))
    return np.asarray(xs), np.asarray(ts)


def fit_slip_profile(
    profile: pd.DataFrame | None,
    *,
    c_m_s: float,
    dx_m: float,
    v0_m_s: float,
    nu: float,
    sigma_r_over_g: float = 0.0,
    sliding_sign: int = +1,
    tau_fixed: float | None = None,
) -> SlipFit:
    """Fit τ_r/G and a time offset so that the theory's u_x matches the observed u_x(t).

    With ``tau_fixed`` (e.g. τ_r/G from the force trace) only the time offset
    is fitted: the result is the theory's *prediction* at that stress and its
    residual, reported even when the slip is not resolved during the wave.

    Parameters
    ----------
    profile : DataFrame or None
        Observed slip: columns ``t_s, x_m, ux_m`` (u_x measured from the
        position before the wave, positive along V0), one or more observation
        points x (image coordinate).
    c_m_s, dx_m, v0_m_s : float
        Signed wave speed, unit slip, sliding speed (SI).
    nu, sigma_r_over_g : float
        Poisson's ratio and remote normal stress over G for ``theory.solve``.
    sliding_sign : {+1, -1}
        Direction of V0 in the image; the theory's x runs along V0.
    tau_fixed : float, optional
        Keep τ_r/G at this value and fit the time offset only.

    Returns
    -------
    SlipFit
        The fit (τ_r/G bounded to [0, 4/π)); ``note`` says why when there is none.
    """
    from scipy.optimize import least_squares, minimize_scalar

    if profile is None or len(profile) == 0:
        return SlipFit(note="no slip profile observed")
    need = {"t_s", "x_m", "ux_m"}
    if not need.issubset(profile.columns):
        return SlipFit(note=f"slip profile lacks columns {sorted(need - set(profile.columns))}")
    prof = profile[["t_s", "x_m", "ux_m"]].astype(float)
    prof = prof[np.isfinite(prof).all(axis=1)].copy()
    prof["x_m"] = prof["x_m"] * (1 if sliding_sign >= 0 else -1)  # along V0, as in the theory
    geo = wave_geometry(v0_m_s, c_m_s, dx_m)
    if not (math.isfinite(geo["alpha"]) and geo["alpha"] < math.pi and math.isfinite(geo["k_per_m"])):
        return SlipFit(n_points=len(prof), note="|V0/c| ≥ 1 or Δx unknown: no theory wave")
    if len(prof) < 4:
        return SlipFit(n_points=len(prof), note="too few slip samples to fit")
    u_rel = prof["ux_m"].to_numpy() / dx_m
    n_during = int(np.sum((u_rel > 0.05) & (u_rel < 0.95)))
    if n_during < MIN_SAMPLES_DURING_SLIP and tau_fixed is None:
        # only the plateaus before and after the wave: they fix the timing, not the shape (τ_r/G)
        return SlipFit(n_points=len(prof), note=f"slip not resolved while the wave passes ({n_during} samples "
                                                f"between 5% and 95% of Δx, need {MIN_SAMPLES_DURING_SLIP})")
    xs, ts = _half_crossing_times(prof, dx_m)
    if xs.size == 0:
        return SlipFit(n_points=len(prof), note="observed slip never reaches Δx/2")
    # reference: the mean observation point; offset guess from the half-slip crossings
    x_ref = float(np.mean(xs))
    t_guess = float(np.mean(ts - (xs - x_ref) / c_m_s))
    duration = dx_m / abs(c_m_s)  # time the detached zone takes to pass a point
    t = prof["t_s"].to_numpy()
    x = prof["x_m"].to_numpy()
    u_obs = prof["ux_m"].to_numpy() / dx_m
    v0_over_c, alpha, k = geo["v0_over_c"], geo["alpha"], geo["k_per_m"]
    try:
        model = _SlipModel(nu, v0_over_c, sigma_r_over_g)
    except ValueError as exc:  # the theory refuses these parameters
        return SlipFit(n_points=len(prof), note=f"theory: {' '.join(str(exc).split())}")

    hi = TAU_MAX * (1 - 1e-6)
    lo_t, hi_t = t_guess - 2 * duration, t_guess + 2 * duration
    kw = dict(c_m_s=c_m_s, k_per_m=k, x_ref_m=x_ref, alpha=alpha)

    if model.linear:
        # u = u0 + τ (u1 − u0): for a given time offset the best τ is a clipped linear least squares,
        # so only the offset is searched (a grid, then a bounded scalar refinement)
        def best_tau(t_off: float) -> tuple[float, np.ndarray]:
            u0 = predict_slip(model.sol0, t, x, time_offset_s=t_off, **kw)
            d = predict_slip(model.sol1, t, x, time_offset_s=t_off, **kw) - u0
            dd = float(d @ d)
            if tau_fixed is not None:
                tau = float(tau_fixed)
            else:
                tau = float(np.clip((d @ (u_obs - u0)) / dd, 0.0, hi)) if dd > 0 else 0.0
            return tau, u0 + tau * d - u_obs

        def cost(t_off: float) -> float:
            return float(np.sum(best_tau(t_off)[1] ** 2))

        grid = np.linspace(lo_t, hi_t, 81)
        # the grid in two calls of the theory (one per solution), every offset at once; then per offset
        # the same arithmetic as best_tau/cost, so the costs are bit-identical to calling cost(g)
        g_col = grid[:, None]
        u0_all = predict_slip(model.sol0, t[None, :], x[None, :], time_offset_s=g_col, **kw)
        u1_all = predict_slip(model.sol1, t[None, :], x[None, :], time_offset_s=g_col, **kw)
        costs = []
        for u0, u1 in zip(u0_all, u1_all):
            d = u1 - u0
            dd = float(d @ d)
            if tau_fixed is not None:
                tau = float(tau_fixed)
            else:
                tau = float(np.clip((d @ (u_obs - u0)) / dd, 0.0, hi)) if dd > 0 else 0.0
            costs.append(float(np.sum((u0 + tau * d - u_obs) ** 2)))
        del u0_all, u1_all
        i = int(np.argmin(costs))
        step = grid[1] - grid[0]
        res = minimize_scalar(cost, bounds=(max(lo_t, grid[i] - step), min(hi_t, grid[i] + step)),
                              method="bounded", options={"xatol": duration * 1e-6})
        t_best = float(res.x) if res.fun <= costs[i] else float(grid[i])
        tau_best, resid = best_tau(t_best)
        d = (predict_slip(model.sol1, t, x, time_offset_s=t_best, **kw)
             - predict_slip(model.sol0, t, x, time_offset_s=t_best, **kw))
        sensitivity = float(np.sqrt(d @ d))
    else:
        def residual(params: np.ndarray) -> np.ndarray:
            tau_ = float(params[0]) if tau_fixed is None else float(tau_fixed)
            return model.predict(tau_, t, x, time_offset_s=float(params[1]), **kw) - u_obs

        best = None
        for tau0 in (0.1 * hi, 0.5 * hi, 0.9 * hi):  # several starts: the residual need not be convex
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = least_squares(residual, x0=[tau0, t_guess], bounds=([0.0, lo_t], [hi, hi_t]),
                                  x_scale=[0.2, max(duration, 1e-12) * 0.2], max_nfev=200)
            if best is None or r.cost < best.cost:
                best = r
        tau_best, t_best, resid = float(best.x[0]), float(best.x[1]), best.fun
        if tau_fixed is not None:
            tau_best = float(tau_fixed)
        h = 1e-3
        d = (model.predict(tau_best + h, t, x, time_offset_s=t_best, **kw)
             - model.predict(tau_best, t, x, time_offset_s=t_best, **kw)) / h
        sensitivity = float(np.sqrt(d @ d))
    n = len(prof)
    rmse = float(np.sqrt(np.mean(resid ** 2)))
    eta = k * ((x - x_ref) - c_m_s * (t - t_best))
    in_ramp = np.abs(eta) < alpha
    n_inside = int(np.sum(in_ramp))
    rmse_ramp = float(np.sqrt(np.mean(resid[in_ramp] ** 2))) if n_inside >= MIN_SAMPLES_DURING_SLIP else math.nan
    se = rmse * math.sqrt(n / max(n - 2, 1)) / sensitivity if sensitivity > 0 else math.inf
    if tau_fixed is not None:
        note = ("" if n_inside >= MIN_SAMPLES_DURING_SLIP else
                f"no RMSE: {n_inside} slip samples inside the slip ramp (need {MIN_SAMPLES_DURING_SLIP})")
        return SlipFit(tau_r_over_g=tau_best, time_offset_s=t_best, x_ref_m=x_ref, rmse=rmse, n_points=n,
                       n_inside=n_inside, rmse_ramp=rmse_ramp, note=note)
    if n_inside < MIN_SAMPLES_DURING_SLIP or not se <= MAX_TAU_STDERR:
        dt = float(np.median(np.diff(np.unique(t)))) if np.unique(t).size > 1 else math.nan
        return SlipFit(time_offset_s=t_best, x_ref_m=x_ref, n_points=n, n_inside=n_inside, tau_stderr=se,
                       note=(f"slip not resolved while the wave passes: it crosses a point in "
                             f"{1e3 * duration:.3g} ms, samples every {1e3 * dt:.3g} ms, {n_inside} inside the "
                             f"detached zone (need {MIN_SAMPLES_DURING_SLIP})"
                             + (f", τ_r/G ± {se:.2g}" if math.isfinite(se) else "")))
    return SlipFit(
        tau_r_over_g=tau_best, time_offset_s=t_best, x_ref_m=x_ref,
        rmse=rmse, n_points=n, tau_stderr=se, n_inside=n_inside, rmse_ramp=rmse_ramp,
    )


def verdict(v0_over_c: float, tau_r_over_g: float, nu: float, sigma_r_over_g: float = 0.0,
            tip_zone: float | None = None) -> dict[str, Any]:
    """Admissibility of a wave on its branch and its margin to the existence boundary.

    Returns
    -------
    dict
        ``admissible`` (bool or None), ``max_abs_v0_over_c`` (the boundary at this
        τ_r/G), ``margin`` (as ``theory.existence.margin``: > 0 inside the
        admissible region), ``note``.
    """
    out: dict[str, Any] = {"admissible": None, "max_abs_v0_over_c": math.nan, "margin": math.nan, "note": ""}
    if not (math.isfinite(v0_over_c) and math.isfinite(tau_r_over_g)):
        out["note"] = "no τ_r/G available" if math.isfinite(v0_over_c) else "V0/c unknown"
        return out
    try:
        from theory import existence
    except ImportError as exc:  # pragma: no cover - theory not installed
        out["note"] = f"theory.existence unavailable ({exc})"
        return out
    kw = dict(nu=nu, sigma_r_over_g=sigma_r_over_g)
    if tip_zone is not None:
        kw["tip_zone"] = float(tip_zone)
    branch = "+" if v0_over_c > 0 else "-"
    try:
        out["max_abs_v0_over_c"] = float(existence.max_abs_v0_over_c(tau_r_over_g, branch=branch, **kw))
        out["admissible"] = bool(existence.is_admissible(v0_over_c, tau_r_over_g, **kw))
        out["margin"] = float(existence.margin(v0_over_c, tau_r_over_g, **kw))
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
    from .verdict import gap_and_tip, tip_zone_of, uncertain_verdict

    rows = []
    profiles = slip_profiles or {}
    force = tau_r_over_g_force or {}
    force_se = tau_r_over_g_force_stderr or {}
    iterator = waves.itertuples(index=False)
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(iterator, total=len(waves), desc="theory link", unit="wave", leave=False)
    for w in iterator:
        wave_id = getattr(w, "wave_id")
        c = float(getattr(w, "c_m_s"))
        dx_m = float(getattr(w, "dx_um")) * 1e-6
        geo = wave_geometry(v0_m_s, c, dx_m)
        notes = []
        fit = fit_slip_profile(profiles.get(wave_id), c_m_s=c, dx_m=dx_m, v0_m_s=v0_m_s, nu=nu,
                               sigma_r_over_g=sigma_r_over_g, sliding_sign=sliding_sign) if math.isfinite(geo["v0_over_c"]) else SlipFit(note="V0 unknown")
        if fit.note:
            notes.append(f"fit: {fit.note}")
        tau_force = float(force.get(wave_id, math.nan))
        if wave_id in force and not math.isfinite(tau_force):
            notes.append("force: the trace has no sample in the stick phase before this wave")
        if math.isfinite(tau_force):
            tau_used, source = tau_force, "force"
            tau_se = float(force_se.get(wave_id, math.nan))
        elif math.isfinite(fit.tau_r_over_g):
            tau_used, source = fit.tau_r_over_g, "fit"
            tau_se = math.hypot(fit.tau_stderr, TAU_FIT_SYSTEMATIC_STDERR)
        else:
            tau_used, source, tau_se = math.nan, "none", math.nan
        # the theory's prediction at the τ_r/G used (from the force trace: an independent test of the theory)
        pred = fit if source == "fit" else SlipFit()
        if source == "force" and wave_id in profiles:
            pred = fit_slip_profile(profiles.get(wave_id), c_m_s=c, dx_m=dx_m, v0_m_s=v0_m_s, nu=nu,
                                    sigma_r_over_g=sigma_r_over_g, sliding_sign=sliding_sign, tau_fixed=tau_force)
            if pred.note:
                notes.append(f"prediction: {pred.note}")
        elif source == "fit" and fit.n_inside < MIN_SAMPLES_DURING_SLIP:
            notes.append(f"no RMSE: {fit.n_inside} slip samples inside the slip ramp (need {MIN_SAMPLES_DURING_SLIP})")
        c_se = float(getattr(w, "c_stderr_m_s", math.nan))
        rows.append({
            "v0_m_s": v0_m_s,
            **geo,
            "tau_r_over_g_fit": fit.tau_r_over_g,
            "tau_r_over_g_fit_stderr": fit.tau_stderr if math.isfinite(fit.tau_r_over_g) else math.nan,
            "fit_time_offset_s": fit.time_offset_s,
            "tau_r_over_g_force": tau_force,
            "tau_r_over_g_used": tau_used,
            "tau_source": source,
            "slip_profile_rmse": pred.rmse_ramp,
            "slip_fit_rmse": fit.rmse,
            "slip_profile_points": max(fit.n_points, pred.n_points),
            "v0_over_c_stderr": _v0_over_c_stderr(v0_m_s, v0_stderr_m_s, c, c_se),
            "tau_r_over_g_force_stderr": float(force_se.get(wave_id, math.nan)),
            "tau_r_over_g_used_stderr": tau_se,
            "slip_ramp_points": pred.n_inside if source == "force" else fit.n_inside,
            "_notes": notes,
            "_dx_m": dx_m,
            "_fit_note": bool(fit.note),
            "_fit": {"fit": fit, "prediction": pred},
        })
    for r in rows:
        notes = r.pop("_notes")
        fit_note = r.pop("_fit_note")
        dx_m = r.pop("_dx_m")
        # each wave with its own tip rule δ = 2ℓ/Δx
        delta = tip_zone_of(dx_m, tip_length_m)
        v = verdict(r["v0_over_c"], r["tau_r_over_g_used"], nu, sigma_r_over_g, tip_zone=delta)
        tm = tau_admissible_max(r["v0_over_c"], nu, sigma_r_over_g, tip_zone=delta)
        if v["note"] and not (fit_note and r["tau_source"] == "none"):  # the fit's note already says why
            # in the order of the per-wave code: fit note, force note, verdict note, prediction note
            at = len(notes) - (1 if notes and notes[-1].startswith("prediction: ") else 0)
            notes.insert(at, v["note"])
        u = uncertain_verdict(r["v0_over_c"], r["tau_r_over_g_used"], v0_over_c_stderr=r["v0_over_c_stderr"],
                              tau_r_over_g_stderr=r["tau_r_over_g_used_stderr"], nu=nu,
                              sigma_r_over_g=sigma_r_over_g, tip_zone=delta) if v["admissible"] is not None or \
            math.isfinite(r["tau_r_over_g_used"]) else None
        r.update(gap_and_tip(r["v0_over_c"], r["tau_r_over_g_used"], delta, dx_m, nu, sigma_r_over_g))
        if u is None:
            cls, p, mar, mar_se = ("no" if v["admissible"] is False else "undecided"), math.nan, v["margin"], math.nan
        else:
            cls, p, mar, mar_se = u.admissible, u.p_admissible, u.margin, u.margin_stderr
        r.update({"max_abs_v0_over_c": v["max_abs_v0_over_c"], "tau_r_over_g_admissible_max": tm,
                  "admissible": cls, "p_admissible": p, "margin": mar, "margin_stderr": mar_se,
                  "link_note": "; ".join(notes)})
    extra = pd.DataFrame(rows, index=waves.index) if rows else pd.DataFrame(columns=[*LINK_COLUMNS, "_fit"], index=waves.index)
    out = waves.copy()
    for col in LINK_COLUMNS:
        out[col] = extra[col] if col in extra else pd.Series(dtype=object)
    out.attrs["fits"] = {wid: f for wid, f in zip(waves["wave_id"].tolist(), extra["_fit"].tolist())} if rows else {}
    return out
