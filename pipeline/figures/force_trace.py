"""The shear-force trace with the wave events and the stick-phase means."""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ._layout import BRANCH_COLOR, DPI, grid, message

__all__ = ["figure_force_trace", "draw"]

def figure_force_trace(trace, waves: pd.DataFrame, *, shear_modulus_pa: float | None,
                       contact_area_m2: float | None) -> Figure:
    """Shear force against time with the wave events shaded and each stick-phase mean marked.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.forcetrace import ForceTrace
    >>> trace = ForceTrace(np.linspace(0, 1, 11), np.linspace(0, 1, 11))
    >>> waves = pd.DataFrame({"wave_id": [0], "branch": ["+"], "t_first_s": [0.5], "t_last_s": [0.6]})
    >>> figure_force_trace(trace, waves, shear_modulus_pa=None, contact_area_m2=None).axes[0].get_ylabel()
    'F (N)'
    """
    fig = Figure(figsize=(9.0, 3.8), dpi=DPI)
    if trace is None:
        return message(fig, "No shear-force trace was given.")
    ax = grid(fig, 1, 1, left=0.8, right=0.2, bottom=0.55, top=0.35)[0, 0]
    norm = (shear_modulus_pa * contact_area_m2) if (shear_modulus_pa and contact_area_m2) else None
    y = trace.force_n / norm if norm else trace.force_n
    ax.plot(trace.time_s, y, color="k", lw=0.9)
    if len(waves) and {"t_first_s", "t_last_s"}.issubset(waves.columns):
        prev = trace.time_s[0]
        for _, w in waves.sort_values("t_first_s").iterrows():
            color = BRANCH_COLOR.get(w.get("branch"), "gray")
            ax.axvspan(w["t_first_s"], max(w["t_last_s"], w["t_first_s"]), color=color, alpha=0.35, lw=0)
            ax.text(w["t_first_s"], 0.98, f" {w.get('wave_id')}{w.get('branch', '')}",
                    transform=ax.get_xaxis_transform(), fontsize=8, va="top", color="k")
            tf = w.get("tau_r_over_g_force")
            if isinstance(tf, float) and math.isfinite(tf) and norm:
                # stick-phase mean: τ/G = F/(G A)
                sign = 1.0 if np.nanmean(trace.force_n) >= 0 else -1.0
                ax.hlines(sign * tf, max(prev, trace.time_s[0]), w["t_first_s"], colors=color, linestyles=":",
                          lw=2.5, zorder=3)
            prev = max(prev, w["t_last_s"])
    ax.set_xlabel("t (s)")
    ax.set_ylabel("F / (G A)" if norm else "F (N)")
    ax.set_title("Shear force; wave events shaded (+ blue, − orange), stick-phase means dotted", fontsize=10, y=1.0)
    return fig


def draw(result: Any) -> Figure:
    """The force-trace figure of an analysis result (the registry's draw function)."""
    p = result.parameters
    return figure_force_trace(result.force_trace, result.waves, shear_modulus_pa=p.get("shear_modulus_pa"),
                              contact_area_m2=p.get("contact_area_m2"))
