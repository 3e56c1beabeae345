"""The existence diagram (theory.existence) of both branches with the measured waves."""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..link import TAU_MAX
from ._layout import BRANCH_COLOR, DPI, VERDICT_COLOR, Z95, finite, grid, suptitle

__all__ = ["figure_existence", "draw"]

def _boundary(ax, b: pd.DataFrame, b_gap: pd.DataFrame, branch: str, y_lo: float) -> None:
    """One branch's admissible region, its slip boundary, the slip-only (overlapping) part and τr/G = 4/π."""
    col = "v0_over_c_plus" if branch == "+" else "v0_over_c_minus"
    bound = np.abs(b[col].to_numpy(float))
    color = BRANCH_COLOR[branch]
    ax.fill_between(b["tau_r_over_g"], y_lo * 1e-3, np.maximum(bound, y_lo * 1e-3), color=color, alpha=0.18,
                    label="admissible")
    ax.plot(b["tau_r_over_g"], np.where(bound > 0, bound, np.nan), color=color, lw=1.6, label="boundary (slip)")
    both = np.abs(b_gap[col].to_numpy(float))
    if np.any(np.abs(both - bound) > 1e-9):
        # admitted by the slip condition, but the zone would overlap the indenter
        floor = y_lo * 1e-3
        ax.fill_between(b["tau_r_over_g"], np.maximum(both, floor), np.maximum(bound, floor),
                        where=bound > both, facecolor="none", edgecolor="0.35", hatch="///", lw=0,
                        label="slip only: zone would overlap")
    ax.axvline(TAU_MAX, color="k", ls="--", lw=1, label="τr/G = 4/π")


def _place_waves(ax, sel: pd.DataFrame, y_lo: float) -> None:
    """Each wave once, at the τ_r/G its verdict uses, with 95 % error bars (a grey bar without
    τ_r/G); the labels of waves at the same place as one label ("0,2,4")."""
    bars: list[tuple[float, float]] = []
    labels: dict[tuple[float, float], list[str]] = {}
    for w in sel.to_dict("records"):
        vv = abs(float(w.get("v0_over_c", math.nan)))
        if not (math.isfinite(vv) and vv > 0):
            continue
        tau, tmax = w.get("tau_r_over_g_used"), w.get("tau_r_over_g_admissible_max")
        if finite(tau):
            mcol = VERDICT_COLOR.get(w.get("admissible"), "0.4")
            se_t = float(w["tau_r_over_g_used_stderr"]) if finite(w.get("tau_r_over_g_used_stderr")) else 0.0
            se_v = float(w["v0_over_c_stderr"]) if finite(w.get("v0_over_c_stderr")) else 0.0
            # on the log axis the lower bar stops above zero
            lo_v = min(Z95 * se_v, vv * (1 - 1e-3))
            ax.errorbar([tau], [vv], xerr=[[min(Z95 * se_t, float(tau))], [Z95 * se_t]],
                        yerr=[[lo_v], [Z95 * se_v]], fmt="s" if w.get("tau_source") == "force" else "o",
                        color=mcol, mfc=mcol if w.get("tau_source") == "force" else "none", mec=mcol,
                        ms=7, mew=1.6, elinewidth=1.1, capsize=2.5, zorder=4)
            x_lab = float(tau)
        elif finite(tmax):
            # no τ_r/G: the range of τ_r/G for which the theory admits this |V0/c|
            bars.append((float(tmax), vv))
            x_lab = float(tmax)
        else:
            x_lab = 0.0
        # waves closer than ~1 % of the axes share a label
        key = (round(x_lab / 0.0135), round(math.log10(vv) * 100 / max(1e-9, -math.log10(y_lo))))
        labels.setdefault(key, [(x_lab, vv)]).append(str(w.get("wave_id")))
    if bars:
        xy = np.array(bars, float)
        seg_x = np.column_stack([np.zeros(len(xy)), xy[:, 0], np.full(len(xy), np.nan)]).ravel()
        seg_y = np.repeat(xy[:, 1], 3)
        ax.plot(seg_x, seg_y, "-", color="0.45", lw=2.5, alpha=0.7, zorder=3)
        ax.plot(xy[:, 0], xy[:, 1], "|", color="0.2", ms=12, mew=2, zorder=3, ls="none")
    for (pos, *ids) in labels.values():
        text = ",".join(ids) if len(ids) <= 6 else f"{','.join(ids[:3])},…,{ids[-1]} ({len(ids)})"
        right = pos[0] > 0.75   # near the right edge the label goes to the left of its point
        ax.annotate(text, pos, textcoords="offset points", xytext=(-6 if right else 5, 4), fontsize=7,
                    ha="right" if right else "left")


def _legend(ax) -> None:
    """The legend of the left panel: the regions, the markers and the verdict colours."""
    if not any("overlap" in str(h.get_label()) for h in ax.collections):
        ax.fill_between([], [], [], facecolor="none", edgecolor="0.35", hatch="///", lw=0,
                        label="slip only: zone would overlap")
    ax.plot([], [], "s", color="k", label="τr/G from force (95 % bars)")
    ax.plot([], [], "o", mfc="none", mec="k", label="τr/G from slip fit")
    ax.plot([], [], "-", color="0.45", lw=2.5, label="no τr/G: admissible range")
    for cls, word in (("yes", "admissible"), ("no", "not admissible"), ("marginal", "marginal")):
        ax.plot([], [], "o", color=VERDICT_COLOR[cls], label=word)
    ax.legend(loc="lower left", fontsize=7, ncol=2)


def figure_existence(waves: pd.DataFrame, *, nu: float, sigma_r_over_g: float = 0.0) -> Figure:
    """Existence diagram (theory.existence) of both branches with the measured waves placed on it.

    One panel per branch, |V0/c| on a log axis (measured waves have |V0/c| ≪ 1):
    a wave is admissible below its branch's boundary. Each wave once, at the
    τ_r/G of its verdict (squares: force trace; circles: slip fit) with 95 %
    error bars in both coordinates, coloured by its verdict class; a grey bar
    spans the τ_r/G for which a wave without τ_r/G would be admissible.

    Parameters
    ----------
    waves : DataFrame
        The linked waves (waves.csv's columns; none needed for the boundaries alone).
    nu, sigma_r_over_g : float
        Poisson's ratio and remote normal stress over G of the boundaries.

    Examples
    --------
    >>> [ax.get_title() for ax in figure_existence(pd.DataFrame(), nu=0.5).axes]
    ['Schallamach (+) branch', 'separation (−) branch']
    """
    from theory import existence

    fig = Figure(figsize=(10.0, 4.6), dpi=DPI)
    axes = grid(fig, 1, 2, left=0.75, right=0.2, bottom=0.55, top=0.6, wgap=0.3, sharey=True)[0]
    tau = np.unique(np.concatenate([np.linspace(0.0, TAU_MAX, 121), TAU_MAX - np.geomspace(1e-4, 0.3, 60)]))
    b = existence.boundary(tau, nu=nu, sigma_r_over_g=sigma_r_over_g)
    # the gap (non-interpenetration) boundary beside it: below it on the gap side the zone stays open
    b_gap = existence.boundary(tau, nu=nu, sigma_r_over_g=sigma_r_over_g, condition="both")
    v = np.abs(waves["v0_over_c"].to_numpy(float)) if len(waves) and "v0_over_c" in waves else np.array([])
    v = v[np.isfinite(v) & (v > 0)]
    y_lo = min(1e-3, 0.3 * v.min()) if v.size else 1e-3
    for ax, branch in ((axes[0], "+"), (axes[1], "-")):
        _boundary(ax, b, b_gap, branch, y_lo)
        sel = waves[waves["branch"] == branch] if len(waves) and "branch" in waves else waves.iloc[0:0]
        _place_waves(ax, sel, y_lo)
        ax.set_yscale("log")
        ax.set_ylim(y_lo, 1.0)
        ax.set_xlim(0, 1.35)
        ax.set_xlabel("τr / G")
        name = "Schallamach (+)" if branch == "+" else "separation (−)"
        ax.set_title(f"{name} branch", fontsize=10, y=1.0)
    axes[0].set_ylabel("|V0 / c|")
    _legend(axes[0])
    suptitle(fig, f"Existence of ± detachment waves (theory, ν = {nu:g}, σr/G = {sigma_r_over_g:g}) "
                  "with the measured waves")
    return fig


def draw(result: Any) -> Figure:
    """The existence diagram of an analysis result (the registry's draw function)."""
    p = result.parameters
    return figure_existence(result.waves, nu=p.get("nu", 0.5), sigma_r_over_g=p.get("sigma_r_over_g", 0.0))
