"""pipeline.figures.slip_profiles: the per-point split of a slip profile, compared with
pandas' groupby by x followed by a sort by t (an independent route)."""
import numpy as np
import pandas as pd

from pipeline.figures.slip_profiles import observation_points


def test_points_equal_groupby_then_sort():
    rng = np.random.default_rng(2)
    x = rng.choice([3e-4, 1e-4, 2e-4, np.nan], 200)
    prof = pd.DataFrame({"t_s": rng.permutation(200) * 1e-4, "x_m": x, "ux_m": rng.random(200) * 4e-5})
    got = observation_points(prof, 4e-5)
    want = [(float(xv), g.sort_values("t_s")["t_s"].to_numpy(), g.sort_values("t_s")["ux_m"].to_numpy() / 4e-5)
            for xv, g in prof.groupby("x_m", sort=True)]
    assert [p[0] for p in got] == [w[0] for w in want]
    for (_, t, u), (_, tw, uw) in zip(got, want):
        np.testing.assert_array_equal(t, tw)
        np.testing.assert_array_equal(u, uw)
