"""Observed against predicted slip profiles u_x(t)/Δx, one panel per wave."""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, MaxNLocator

from ..link import predict_slip, wave_geometry
from ._layout import DPI, finite, grid, message, suptitle

__all__ = ["figure_slip_profiles", "predicted_profile", "observation_points", "draw"]

_MAX_SLIP_PANELS = 12


#: observation points of one slip panel named one by one in its legend; more are coloured by x
_MAX_SLIP_LEGEND = 6


def predicted_profile(w: Mapping[str, Any], fit: Any, t_s: np.ndarray, x_m: np.ndarray, *, nu: float,
                      sigma_r_over_g: float, sliding_sign: int, tau_column: str = "tau_r_over_g_fit") -> np.ndarray | None:
    """The theory's u_x/Δx for one wave at ``w[tau_column]`` and the fit's time offset, or None.

    ``t_s`` and ``x_m`` are arrays of the same shape (any number of observation
    points at once: the theory is solved once per call).
    """
    from theory import solve

    tau = w.get(tau_column)
    if fit is None or not finite(tau) or not finite(getattr(fit, "time_offset_s", math.nan)):
        return None
    c = float(w["c_m_s"])
    geo = wave_geometry(float(w["v0_m_s"]), c, float(w["dx_um"]) * 1e-6)
    sol = solve(nu=nu, v0_over_c=geo["v0_over_c"], tau_r_over_g=float(tau), sigma_r_over_g=sigma_r_over_g)
    return predict_slip(sol, t_s, np.asarray(x_m, float) * (1 if sliding_sign >= 0 else -1), c_m_s=c,
                        k_per_m=geo["k_per_m"], time_offset_s=fit.time_offset_s, x_ref_m=fit.x_ref_m,
                        alpha=geo["alpha"])


def _curves(w, fit, points, n: int, tau_column: str, kw) -> list[np.ndarray] | None:
    """Predicted u_x/Δx on ``n`` times spanning each observation point's samples, all points
    in one call of :func:`predicted_profile` (one theory solution per wave)."""
    if fit is None or not points:
        return None
    tt = np.concatenate([np.linspace(t.min(), t.max(), n) for _, t, _ in points])
    xx = np.repeat([x for x, _, _ in points], n)
    u = predicted_profile(w, fit, tt, xx, tau_column=tau_column, **kw)
    return None if u is None else np.split(u, len(points))


def observation_points(prof: pd.DataFrame, dx: float) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(x, t, u_x/Δx) of each observation point, x ascending, t ascending (as a groupby by x
    then a sort by t, without their per-group cost); samples without x are left out.

    Examples
    --------
    >>> p = pd.DataFrame({"x_m": [2.0, 1.0, 2.0], "t_s": [0.2, 0.5, 0.1], "ux_m": [4.0, 1.0, 2.0]})
    >>> [(x, t.tolist(), u.tolist()) for x, t, u in observation_points(p, 2.0)]
    [(1.0, [0.5], [0.5]), (2.0, [0.1, 0.2], [1.0, 2.0])]
    """
    x = prof["x_m"].to_numpy(float)
    t = prof["t_s"].to_numpy(float)
    u = prof["ux_m"].to_numpy(float) / dx
    keep = ~np.isnan(x)
    x, t, u = x[keep], t[keep], u[keep]
    order = np.lexsort((t, x))
    x, t, u = x[order], t[order], u[order]
    cuts = np.flatnonzero(np.diff(x)) + 1
    return [(float(xs[0]), ts, us) for xs, ts, us in zip(np.split(x, cuts), np.split(t, cuts), np.split(u, cuts))
            if xs.size]


def _panel(ax, w: Mapping[str, Any], prof: pd.DataFrame, pair: Any, kw: dict, n_line: int = 400) -> None:
    """One wave's panel: its observation points (dots) and the theory's curves at them."""
    wid = w["wave_id"]
    dx = float(w["dx_um"]) * 1e-6
    fit = pair.get("fit") if isinstance(pair, Mapping) else pair
    pred = pair.get("prediction") if isinstance(pair, Mapping) else None
    points = observation_points(prof, dx)
    many = len(points) > _MAX_SLIP_LEGEND
    if many:
        from matplotlib import colormaps

        cmap = colormaps["viridis"]
        colors = [cmap(v) for v in np.linspace(0.0, 0.9, len(points))]
    else:
        colors = [f"C{j % 10}" for j in range(len(points))]
    if w.get("tau_source") == "force":
        # the prediction at the force trace's τ_r/G (solid) and the free fit (dashed)
        styles = [(_curves(w, pred, points, n_line, "tau_r_over_g_force", kw), "-", 1.2),
                  (_curves(w, fit, points, n_line, "tau_r_over_g_fit", kw), "--", 0.9)]
    else:
        styles = [(_curves(w, fit, points, n_line, "tau_r_over_g_fit", kw), "-", 1.2)]
    if many:
        # one scatter and one line collection per style instead of an artist per point and curve
        from matplotlib.collections import LineCollection

        ax.scatter(np.concatenate([t for _, t, _ in points]) * 1e3, np.concatenate([u for _, _, u in points]),
                   s=9, marker=".", linewidths=1.0, edgecolors="face",   # as plot(".", ms=3)
                   c=np.repeat(np.asarray(colors), [len(t) for _, t, _ in points], axis=0))
        for curves, ls, lw in styles:
            if curves is not None:
                segs = [np.column_stack([np.linspace(t.min(), t.max(), n_line) * 1e3, cu])
                        for (_, t, _), cu in zip(points, curves)]
                ax.add_collection(LineCollection(segs, colors=colors, linewidths=lw,
                                                 linestyles="-" if ls == "-" else "--"))
        ax.autoscale_view()
    else:
        for j, (x, t, u) in enumerate(points):
            ax.plot(t * 1e3, u, ".", color=colors[j], ms=3, label=f"x = {x * 1e3:.3g} mm")
            tt = np.linspace(t.min(), t.max(), n_line)
            for curves, ls, lw in styles:
                if curves is not None:
                    ax.plot(tt * 1e3, curves[j], ls, color=colors[j], lw=lw)
    # fewer ticks: each tick is an artist, and twelve panels draw many
    ax.xaxis.set_major_locator(MaxNLocator(5))
    if many:
        xs = [p[0] for p in points]
        ax.text(0.98, 0.04, f"{len(points)} points, x = {min(xs) * 1e3:.3g}–{max(xs) * 1e3:.3g} mm\n"
                            "(colour: dark → light with x)",
                transform=ax.transAxes, ha="right", va="bottom", fontsize=6,
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.8", alpha=0.85))
    fmt = lambda v: f"{v:.3g}" if finite(v) else "–"  # noqa: E731
    if w.get("tau_source") == "force":
        head = (f"τr/G force {fmt(w.get('tau_r_over_g_force'))} (RMSE {fmt(w.get('slip_profile_rmse'))} Δx), "
                f"fit {fmt(w.get('tau_r_over_g_fit'))}")
    else:
        head = f"τr/G fit {fmt(w.get('tau_r_over_g_fit'))}, RMSE {fmt(w.get('slip_profile_rmse'))} Δx"
    ax.set_title(f"wave {wid} ({w.get('branch', '?')}): {head}", fontsize=8, y=1.0)
    ax.set_xlabel("t (ms)")
    ax.set_ylim(-0.15, 1.2)
    ax.yaxis.set_major_locator(FixedLocator([0.0, 0.25, 0.5, 0.75, 1.0]))
    if ax.get_subplotspec().is_first_col():
        ax.set_ylabel("u_x / Δx")
    else:
        ax.tick_params(labelleft=False)
    if not many and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6, loc="lower right")


def figure_slip_profiles(waves: pd.DataFrame, profiles: Mapping[Any, pd.DataFrame], *, fits: Mapping[Any, Any],
                         nu: float, sigma_r_over_g: float = 0.0, sliding_sign: int = 1) -> Figure:
    """Observed u_x(t)/Δx (dots, one colour per observation point) and the theory's (lines).

    A panel with more than a few observation points colours them by x
    (viridis) and names their range instead of each one.

    Examples
    --------
    >>> fig = figure_slip_profiles(pd.DataFrame(), {}, fits={}, nu=0.5)
    >>> fig.axes[0].texts[0].get_text()
    'No slip profile was observed.'
    """
    ids = [wid for wid in (waves["wave_id"].tolist() if len(waves) else [])
           if wid in profiles and profiles[wid] is not None and len(profiles[wid])]
    shown = ids[:_MAX_SLIP_PANELS]
    n = len(shown)
    if n == 0:
        return message(Figure(figsize=(6, 2.5), dpi=DPI), "No slip profile was observed.")
    ncol = min(n, 3)
    nrow = math.ceil(n / ncol)
    fig = Figure(figsize=(4.2 * ncol, 3.2 * nrow), dpi=DPI)
    # one u_x/Δx scale for all panels: its tick labels on the left column only (fewer texts to draw)
    axes = grid(fig, nrow, ncol, left=0.65, right=0.15, bottom=0.5, top=0.6, wgap=0.3, hgap=0.75).ravel()
    by_id = {w["wave_id"]: w for w in waves.to_dict("records")}
    kw = dict(nu=nu, sigma_r_over_g=sigma_r_over_g, sliding_sign=sliding_sign)
    for ax, wid in zip(axes, shown):
        _panel(ax, by_id[wid], profiles[wid], fits.get(wid) or {}, kw)
    for ax in axes[n:]:
        ax.axis("off")
    extra = f" (first {_MAX_SLIP_PANELS} of {len(ids)} waves)" if len(ids) > _MAX_SLIP_PANELS else ""
    suptitle(fig, "Slip profiles: observed (dots) vs theory (lines: at the force trace's τr/G when given, dashed: "
                  f"free fit; else the fit){extra}")
    return fig


def draw(result: Any) -> Figure:
    """The slip profiles of an analysis result (the registry's draw function)."""
    p = result.parameters
    return figure_slip_profiles(result.waves, getattr(result.measurement, "slip_profiles", None) or {},
                                fits=p.get("_fits", {}), nu=p.get("nu", 0.5),
                                sigma_r_over_g=p.get("sigma_r_over_g", 0.0), sliding_sign=p.get("sliding_sign", 1))
