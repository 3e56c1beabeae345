"""pipeline.figures.figure_existence: every measured point is coloured by where it lies.

The colour of each marker is compared with theory.existence.is_admissible at
that marker's own (τ_r/G, V0/c) — the domain itself, computed independently of
the figure. The case that used to be wrong: a wave admissible at its force
τ_r/G whose slip-fit τ_r/G lies outside the domain (its circle was drawn green).
"""
import matplotlib.colors as mcolors
import numpy as np
import pandas as pd

from pipeline.figures import figure_existence
from theory import existence


def _markers(fig):
    """(kind, x, y, colour) of every data marker of the '+' panel."""
    out = []
    for line in fig.axes[0].get_lines():
        x, y = (np.asarray(a, float) for a in line.get_data())
        if line.get_marker() not in ("o", "s") or x.size == 0:
            continue
        colour = line.get_markeredgecolor() if line.get_marker() == "o" else line.get_color()
        for xi, yi in zip(x, y):
            out.append((line.get_marker(), xi, yi, mcolors.to_hex(colour)))
    return out


def test_each_point_coloured_by_its_own_admissibility():
    nu = 0.46
    v = 0.05
    edge = existence.tau_max_over_g(v, nu=nu)  # largest admissible τ_r/G at this V0/c
    waves = pd.DataFrame({
        "wave_id": [0, 1], "branch": ["+", "+"], "v0_over_c": [v, 2 * v],
        # wave 0: admissible by force, its slip fit outside; wave 1: the reverse
        "tau_r_over_g_force": [edge - 0.2, edge + 0.05],
        "tau_r_over_g_fit": [edge + 0.05, edge - 0.3],
        "admissible": [True, False],
        "tau_r_over_g_admissible_max": [np.nan, np.nan],
    })
    pts = _markers(figure_existence(waves, nu=nu))
    assert len(pts) == 4
    green, red = mcolors.to_hex("green"), mcolors.to_hex("red")
    for kind, x, y, colour in pts:
        expected = green if existence.is_admissible(y, x, nu=nu) else red
        assert colour == expected, (kind, x, y)
    assert {c for _, _, _, c in pts} == {green, red}
