"""Wave coverage and window planning (pipeline/slip/windows.py) against their definitions.

Reference for :func:`coverage`: the definition written frame by frame and column by
column — a column is covered in a frame when the frame is no earlier than two frames
before the wave's first sighting, no later than its last sighting plus the time the
zone needs to cross its own width and wake, and the column lies within the zone's
half-width, guard and motion blur of the centre law, or in the wake behind it.
"""
import numpy as np
import pytest

from pipeline.slip import WaveGeometry, WindowPlan, coverage, window_plan


def _covered_by_definition(geoms, times, width, guard_px=4.0, wake_px=None, exposure_s=0.0):
    cov = np.zeros((times.size, width), bool)
    for g in geoms:
        wake = max(2.0 * g.half_width, 12.0) if wake_px is None else wake_px
        t_end = times[min(g.frame_last, times.size - 1)] + (wake + 2 * g.half_width) / abs(g.v)
        for i, t in enumerate(times):
            if i < g.frame_first - 2 or t > t_end:
                continue
            xc = g.x0 + g.v * (t - g.t_ref)
            reach = g.half_width + guard_px + abs(g.v) * exposure_s / 2
            lo, hi = xc - reach, xc + reach
            if g.v > 0:
                lo -= wake               # the wake trails behind the zone
            else:
                hi += wake
            for x in range(width):
                if lo <= x <= hi:
                    cov[i, x] = True
    return cov


@pytest.mark.parametrize("seed", range(6))
def test_coverage_is_its_definition(seed):
    rng = np.random.default_rng(seed)
    n, width = 120, 80
    times = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))
    if seed == 5:
        times = rng.permutation(times)                  # not increasing: every frame checked
    geoms = []
    for _ in range(int(rng.integers(1, 6))):
        v = float(rng.choice([-1, 1]) * rng.uniform(1e3, 2e5))
        f_first = int(rng.integers(0, n))
        f_last = min(n - 1, f_first + int(rng.integers(0, 40)))
        geoms.append(WaveGeometry(x0=float(rng.uniform(0, width)), v=v, t_ref=float(times[f_first]),
                                  half_width=float(rng.uniform(1, 20)), x_seen_min=0.0, x_seen_max=width,
                                  frame_first=f_first, frame_last=f_last))
    for kw in ({}, {"wake_px": 3.0, "exposure_s": 1e-4}, {"guard_px": 0.0}):
        np.testing.assert_array_equal(coverage(geoms, times, width, **kw),
                                      _covered_by_definition(geoms, times, width, **kw))


@pytest.mark.parametrize("v", [2e4, -2e4])
def test_window_plan_frames_bracket_the_passage(v):
    # each window's frame before is before the zone (plus guard) reaches it, its frame
    # after is after the zone and its wake left it (both branches)
    times = np.arange(300) * 1e-4
    hw, guard, wake = 3.0, 4.0, 12.0
    g = WaveGeometry(x0=0.0 if v > 0 else 200.0, v=v, t_ref=0.005, half_width=hw, x_seen_min=0.0,
                     x_seen_max=200.0, frame_first=50, frame_last=150)
    plans = window_plan(g, times, 200, 40, guard, wake)
    assert plans and all(isinstance(p, WindowPlan) and p.xb - p.xa == 40 for p in plans)
    assert [p.xa for p in plans] == sorted(p.xa for p in plans)
    for p in plans:
        x_in = [p.xa - hw - guard, p.xb + hw + guard]                 # zone (leading edge) arrives
        x_out = [p.xb + hw + wake, p.xa - hw - wake]                  # zone and wake gone
        t_in = g.t_ref + (x_in[0 if v > 0 else 1] - g.x0) / v
        t_out = g.t_ref + (x_out[0 if v > 0 else 1] - g.x0) / v
        assert times[p.i_before] < t_in and times[p.i_after] > t_out
