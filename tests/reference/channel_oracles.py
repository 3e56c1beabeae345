"""Scalar oracles for pipeline.channel: one column at a time, in plain loops."""
import numpy as np


def longest_run(col: np.ndarray) -> tuple[int, int]:
    """(start, stop) of the longest run of True in a 1-D bool array ((0, 0) if none; ties: first)."""
    best, start, run_start = (0, 0), None, None
    for i, v in enumerate(list(col) + [False]):
        if v and run_start is None:
            run_start = i
        if not v and run_start is not None:
            if i - run_start > best[1] - best[0]:
                best = (run_start, i)
            run_start = None
    return best


def crossing(profile: np.ndarray, i_inside: int, step: int, level: float) -> float:
    """Sub-pixel position where ``profile`` falls below ``level`` walking from ``i_inside``
    (the last index when the walk reaches the border); float32 arithmetic on a float32 profile."""
    n = profile.size
    i = i_inside
    while 0 <= i + step < n and profile[i + step] >= level:
        i += step
    j = i + step
    if not 0 <= j < n:
        return float(i)
    a, b = profile[i], profile[j]
    frac = (a - level) / (a - b) if a != b else np.float32(0.5)
    return float(i + step * np.clip(frac, 0.0, 1.0))
