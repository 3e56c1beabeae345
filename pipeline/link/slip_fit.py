"""τ_r/G and a time offset fitted to an observed slip profile, and the theory's wave geometry.

The theory's ``u_x/Δx`` as a function of ``η = k(x − c t)`` (``theory.solve``)
has a shape that depends on τ_r/G: bounded least squares over
``τ_r/G ∈ [0, 4/π)`` and a time offset. The singular integral equations are
linear in their loads, so for a given offset the best τ_r/G is a clipped linear
least squares and only the offset is searched; the fit needs samples while the
detached zone passes (the slip ramp), and says why when there are too few.

Examples
--------
>>> g = wave_geometry(1e-3, 0.01, 50e-6)
>>> round(g["alpha"], 6), round(g["k_per_m"], 3)
(0.314159, 12566.371)
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["TAU_MAX", "MIN_SAMPLES_DURING_SLIP", "MAX_TAU_STDERR", "wave_geometry", "SlipFit", "predict_slip",
           "fit_slip_profile"]

#: τ_r/G above which no wave exists on either branch (paper, Fig. bifDig).
TAU_MAX = 4.0 / math.pi

#: Fewer observed slip samples than this strictly between 5 % and 95 % of Δx: no τ_r/G fit.
MIN_SAMPLES_DURING_SLIP = 3

#: Largest standard error of a fitted τ_r/G that is still reported (the range is 0..4/π).
MAX_TAU_STDERR = 0.2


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

    Examples
    --------
    >>> from theory import solve
    >>> sol = solve(nu=0.5, v0_over_c=0.1, tau_r_over_g=0.5)
    >>> u = predict_slip(sol, np.array([-1.0, 0.0, 1.0]), np.zeros(3), c_m_s=0.01, k_per_m=1e4,
    ...                  time_offset_s=0.0, x_ref_m=0.0, alpha=0.1 * np.pi)
    >>> u[[0, 2]].tolist()      # before the wave, after it (a + wave comes from smaller x)
    [0.0, 1.0]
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


@dataclass(frozen=True)
class _Observed:
    """An observed slip profile ready for the fit: along V0, in units of Δx, with the wave's geometry."""

    t: np.ndarray            # sample times (s)
    x: np.ndarray            # observation points along V0 (m)
    u_obs: np.ndarray        # u_x/Δx
    x_ref: float             # the mean observation point (m)
    t_guess: float           # offset guess from the half-slip crossings (s)
    duration: float          # time the detached zone takes to pass a point (s)
    c_m_s: float
    v0_over_c: float
    alpha: float
    k_per_m: float

    @property
    def kw(self) -> dict[str, float]:
        """The keywords of :func:`predict_slip` that do not change during the fit."""
        return dict(c_m_s=self.c_m_s, k_per_m=self.k_per_m, x_ref_m=self.x_ref, alpha=self.alpha)


def _observe(profile: pd.DataFrame | None, *, c_m_s: float, dx_m: float, v0_m_s: float, sliding_sign: int,
             tau_fixed: float | None) -> "_Observed | SlipFit":
    """The profile as the fit uses it, or a :class:`SlipFit` whose ``note`` says why there is no fit."""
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
    return _Observed(t=prof["t_s"].to_numpy(), x=prof["x_m"].to_numpy(), u_obs=prof["ux_m"].to_numpy() / dx_m,
                     x_ref=x_ref, t_guess=float(np.mean(ts - (xs - x_ref) / c_m_s)), duration=dx_m / abs(c_m_s),
                     c_m_s=c_m_s, v0_over_c=geo["v0_over_c"], alpha=geo["alpha"], k_per_m=geo["k_per_m"])


def _best_tau(d: np.ndarray, u0: np.ndarray, u_obs: np.ndarray, tau_fixed: float | None) -> float:
    """The τ_r/G of least squares for u = u0 + τ d, clipped to [0, 4/π) (``tau_fixed`` if given)."""
    if tau_fixed is not None:
        return float(tau_fixed)
    dd = float(d @ d)
    return float(np.clip((d @ (u_obs - u0)) / dd, 0.0, TAU_MAX * (1 - 1e-6))) if dd > 0 else 0.0


def _fit_linear(model: _SlipModel, obs: _Observed, tau_fixed: float | None) -> tuple[float, float, np.ndarray, float]:
    """(τ_r/G, offset, residual, sensitivity) when u = u0 + τ (u1 − u0): for a given time offset
    the best τ is a clipped linear least squares, so only the offset is searched (a grid, then a
    bounded scalar refinement)."""
    from scipy.optimize import minimize_scalar

    t, x, u_obs, kw = obs.t, obs.x, obs.u_obs, obs.kw
    lo_t, hi_t = obs.t_guess - 2 * obs.duration, obs.t_guess + 2 * obs.duration

    def fit_at(t_off: float) -> tuple[float, np.ndarray]:
        u0 = predict_slip(model.sol0, t, x, time_offset_s=t_off, **kw)
        d = predict_slip(model.sol1, t, x, time_offset_s=t_off, **kw) - u0
        tau = _best_tau(d, u0, u_obs, tau_fixed)
        return tau, u0 + tau * d - u_obs

    grid = np.linspace(lo_t, hi_t, 81)
    # the grid in two calls of the theory (one per solution), every offset at once; then per offset
    # the same arithmetic as fit_at, so the costs are bit-identical to calling it per offset
    u0_all = predict_slip(model.sol0, t[None, :], x[None, :], time_offset_s=grid[:, None], **kw)
    u1_all = predict_slip(model.sol1, t[None, :], x[None, :], time_offset_s=grid[:, None], **kw)
    costs = []
    for u0, u1 in zip(u0_all, u1_all):
        d = u1 - u0
        tau = _best_tau(d, u0, u_obs, tau_fixed)
        costs.append(float(np.sum((u0 + tau * d - u_obs) ** 2)))
    del u0_all, u1_all
    i = int(np.argmin(costs))
    step = grid[1] - grid[0]
    res = minimize_scalar(lambda t_off: float(np.sum(fit_at(t_off)[1] ** 2)),
                          bounds=(max(lo_t, grid[i] - step), min(hi_t, grid[i] + step)),
                          method="bounded", options={"xatol": obs.duration * 1e-6})
    t_best = float(res.x) if res.fun <= costs[i] else float(grid[i])
    tau_best, resid = fit_at(t_best)
    d = (predict_slip(model.sol1, t, x, time_offset_s=t_best, **kw)
         - predict_slip(model.sol0, t, x, time_offset_s=t_best, **kw))
    return tau_best, t_best, resid, float(np.sqrt(d @ d))


def _fit_nonlinear(model: _SlipModel, obs: _Observed, tau_fixed: float | None) -> tuple[float, float, np.ndarray, float]:
    """(τ_r/G, offset, residual, sensitivity) by bounded least squares in both, from several starts."""
    from scipy.optimize import least_squares

    t, x, u_obs, kw = obs.t, obs.x, obs.u_obs, obs.kw
    hi = TAU_MAX * (1 - 1e-6)
    lo_t, hi_t = obs.t_guess - 2 * obs.duration, obs.t_guess + 2 * obs.duration

    def residual(params: np.ndarray) -> np.ndarray:
        tau_ = float(params[0]) if tau_fixed is None else float(tau_fixed)
        return model.predict(tau_, t, x, time_offset_s=float(params[1]), **kw) - u_obs

    best = None
    for tau0 in (0.1 * hi, 0.5 * hi, 0.9 * hi):  # several starts: the residual need not be convex
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = least_squares(residual, x0=[tau0, obs.t_guess], bounds=([0.0, lo_t], [hi, hi_t]),
                              x_scale=[0.2, max(obs.duration, 1e-12) * 0.2], max_nfev=200)
        if best is None or r.cost < best.cost:
            best = r
    tau_best, t_best, resid = float(best.x[0]), float(best.x[1]), best.fun
    if tau_fixed is not None:
        tau_best = float(tau_fixed)
    h = 1e-3
    d = (model.predict(tau_best + h, t, x, time_offset_s=t_best, **kw)
         - model.predict(tau_best, t, x, time_offset_s=t_best, **kw)) / h
    return tau_best, t_best, resid, float(np.sqrt(d @ d))


def _fit_result(obs: _Observed, tau_best: float, t_best: float, resid: np.ndarray, sensitivity: float,
                tau_fixed: float | None) -> SlipFit:
    """The :class:`SlipFit` of a fit: RMSE over all samples and over the slip ramp, the standard
    error of τ_r/G, and no τ_r/G (a note) when the ramp holds too few samples or the error is large."""
    t, x = obs.t, obs.x
    n = len(t)
    rmse = float(np.sqrt(np.mean(resid ** 2)))
    eta = obs.k_per_m * ((x - obs.x_ref) - obs.c_m_s * (t - t_best))
    in_ramp = np.abs(eta) < obs.alpha
    n_inside = int(np.sum(in_ramp))
    rmse_ramp = float(np.sqrt(np.mean(resid[in_ramp] ** 2))) if n_inside >= MIN_SAMPLES_DURING_SLIP else math.nan
    se = rmse * math.sqrt(n / max(n - 2, 1)) / sensitivity if sensitivity > 0 else math.inf
    if tau_fixed is not None:
        note = ("" if n_inside >= MIN_SAMPLES_DURING_SLIP else
                f"no RMSE: {n_inside} slip samples inside the slip ramp (need {MIN_SAMPLES_DURING_SLIP})")
        return SlipFit(tau_r_over_g=tau_best, time_offset_s=t_best, x_ref_m=obs.x_ref, rmse=rmse, n_points=n,
                       n_inside=n_inside, rmse_ramp=rmse_ramp, note=note)
    if n_inside < MIN_SAMPLES_DURING_SLIP or not se <= MAX_TAU_STDERR:
        dt = float(np.median(np.diff(np.unique(t)))) if np.unique(t).size > 1 else math.nan
        return SlipFit(time_offset_s=t_best, x_ref_m=obs.x_ref, n_points=n, n_inside=n_inside, tau_stderr=se,
                       note=(f"slip not resolved while the wave passes: it crosses a point in "
                             f"{1e3 * obs.duration:.3g} ms, samples every {1e3 * dt:.3g} ms, {n_inside} inside the "
                             f"detached zone (need {MIN_SAMPLES_DURING_SLIP})"
                             + (f", τ_r/G ± {se:.2g}" if math.isfinite(se) else "")))
    return SlipFit(tau_r_over_g=tau_best, time_offset_s=t_best, x_ref_m=obs.x_ref,
                   rmse=rmse, n_points=n, tau_stderr=se, n_inside=n_inside, rmse_ramp=rmse_ramp)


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

    Examples
    --------
    >>> fit_slip_profile(None, c_m_s=0.01, dx_m=40e-6, v0_m_s=5e-4, nu=0.5).note
    'no slip profile observed'
    """
    obs = _observe(profile, c_m_s=c_m_s, dx_m=dx_m, v0_m_s=v0_m_s, sliding_sign=sliding_sign, tau_fixed=tau_fixed)
    if isinstance(obs, SlipFit):
        return obs
    try:
        model = _SlipModel(nu, obs.v0_over_c, sigma_r_over_g)
    except ValueError as exc:  # the theory refuses these parameters
        return SlipFit(n_points=len(obs.t), note=f"theory: {' '.join(str(exc).split())}")
    fit = _fit_linear if model.linear else _fit_nonlinear
    return _fit_result(obs, *fit(model, obs, tau_fixed), tau_fixed)
