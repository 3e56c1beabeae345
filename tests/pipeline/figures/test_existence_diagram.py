"""pipeline.figures.figure_existence: each wave once, at its verdict's τ_r/G, with 95 % error bars.

Compared with the waves table it is drawn from: one marker per wave at
(τ_r/G used, |V0/c|), coloured by its verdict class, its bars spanning
±1.96 standard errors in both coordinates; and a marker's class must agree
with theory.existence at the marker's own point when its errors are tiny.
"""
import matplotlib.colors as mcolors
import numpy as np
import pandas as pd
import pytest

from pipeline.figures import figure_existence
from theory import existence

CLASS_COLOUR = {"yes": "green", "no": "red", "marginal": "#e69500"}


def _markers(ax):
    out = []
    for line in ax.get_lines():
        x, y = (np.asarray(a, float) for a in line.get_data())
        if line.get_marker() not in ("o", "s") or x.size != 1:
            continue
        out.append((line.get_marker(), float(x[0]), float(y[0]), mcolors.to_hex(line.get_markeredgecolor())))
    return out


def _bars(ax):
    segs = []
    for coll in ax.collections:
        for seg in getattr(coll, "get_segments", lambda: [])():
            segs.append(np.asarray(seg, float))
    return segs


def test_each_wave_once_with_its_error_bars():
    nu = 0.46
    v = 0.05
    edge = float(existence.tau_max_over_g(v, nu=nu))
    waves = pd.DataFrame({
        "wave_id": [0, 1, 2], "branch": ["+", "+", "+"], "v0_over_c": [v, 2 * v, 0.02],
        "tau_r_over_g_used": [edge - 0.3, edge + 0.05, edge], "tau_source": ["force", "fit", "fit"],
        "tau_r_over_g_used_stderr": [1e-4, 1e-4, 0.1], "v0_over_c_stderr": [1e-4, 2e-3, 1e-3],
        "admissible": ["yes", "no", "marginal"],
        "tau_r_over_g_admissible_max": [np.nan, np.nan, np.nan],
    })
    ax = figure_existence(waves, nu=nu).axes[0]
    pts = _markers(ax)
    assert len(pts) == 3                      # each wave once (force and fit are not both drawn)
    for (kind, x, y, colour), w in zip(sorted(pts, key=lambda p: p[1]),
                                       waves.sort_values("tau_r_over_g_used").to_dict("records")):
        assert x == pytest.approx(w["tau_r_over_g_used"]) and y == pytest.approx(w["v0_over_c"])
        assert colour == mcolors.to_hex(CLASS_COLOUR[w["admissible"]])
        assert kind == ("s" if w["tau_source"] == "force" else "o")
        if w["admissible"] != "marginal":     # tiny errors: the class is the theory's at the point
            assert (w["admissible"] == "yes") == existence.is_admissible(y, x, nu=nu)
    # the marginal wave's horizontal bar spans ±1.96 σ of τ_r/G
    wide = [s for s in _bars(ax) if np.ptp(s[:, 0]) > 0.1]
    assert len(wide) == 1 and np.ptp(wide[0][:, 0]) == pytest.approx(2 * 1.96 * 0.1, rel=1e-6)
