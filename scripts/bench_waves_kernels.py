"""CPU time of the hand-written kernels of pipeline.waves against the library calls
whose values they give (docs/scaling.md, "Kernels of pipeline.waves").

    python scripts/bench_waves_kernels.py

CPU seconds (``time.process_time``, best of 5; OpenCV limited to one thread), so
that other load on the machine moves the figures little.
"""
from __future__ import annotations

import time

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter1d, median_filter
from scipy.optimize import least_squares

from pipeline.waves import column_percentile, find_segments_block, fit_line, running_median_x, smooth_x


def best(fn, repeat: int = 5) -> float:
    out = np.inf
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        out = min(out, time.process_time() - c0)
    return out


def soft_l1_scipy(t, x):
    tt = t - t.mean()
    v0, a0 = np.polyfit(tt, x, 1)
    r0 = x - (a0 + v0 * tt)
    scale = max(1.4826 * np.median(np.abs(r0 - np.median(r0))), 0.15)
    return least_squares(lambda p: p[0] + p[1] * tt - x, [a0, v0], loss="soft_l1", f_scale=scale)


def main() -> None:
    cv2.setNumThreads(1)
    rng = np.random.default_rng(0)
    D = rng.normal(0, 0.01, (2000, 640)).astype(np.float32)
    D16 = D.astype(np.float16)
    t = np.arange(40) * 2e-4
    xs = [5.0 + 3000.0 * t + rng.standard_t(2, t.size) for _ in range(200)]
    P = [D[:256]] + [gaussian_filter1d(D[:256], s, axis=1, mode="nearest") for s in (2.0, 6.0, 16.0)]
    for k in range(4):
        P[k][:, 100:130] += 0.5
    lv = [0.06, 0.03, 0.02, 0.01]
    rows = [
        ("smooth_x, 2000 x 640, sigma 6", lambda: smooth_x(D, 6.0),
         "gaussian_filter1d", lambda: gaussian_filter1d(D, 6.0, axis=1, mode="nearest")),
        ("running_median_x, 2000 x 640, 31 px", lambda: running_median_x(D, 31),
         "median_filter (1, 31)", lambda: median_filter(D, size=(1, 31), mode="nearest")),
        ("column_percentile, 2000 x 640 float16, q 25", lambda: column_percentile(D16, 25.0),
         "np.percentile axis 0", lambda: np.percentile(D16.astype(np.float32), 25.0, axis=0)),
        ("fit_line, 200 fits of 40 points", lambda: [fit_line(t, x) for x in xs],
         "least_squares soft_l1", lambda: [soft_l1_scipy(t, x) for x in xs]),
        ("find_segments_block, 256 frames x 4 scales", lambda: find_segments_block(P, lv, range(256), t[:1].repeat(256)),
         "per frame (256 calls)", lambda: [find_segments_block([p[i:i + 1] for p in P], lv, [i], [0.0])
                                            for i in range(256)]),
    ]
    print(f"{'kernel':46s} {'CPU s':>7s}   {'reference':24s} {'CPU s':>7s}  ratio")
    for name, fn, ref_name, ref in rows:
        a, b = best(fn), best(ref)
        print(f"{name:46s} {a:7.3f}   {ref_name:24s} {b:7.3f}  {b / a:5.1f}x")


if __name__ == "__main__":
    main()
