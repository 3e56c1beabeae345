"""Hand-made space–time diagrams with known motion, shared by the tests of pipeline.waves."""
import numpy as np


def moving_box(n, w, v_px_frame, width, x0, noise=0.01, seed=0, blur=False):
    """A dark box of ``width`` px moving ``v_px_frame`` px per frame from ``x0`` (frame 0),
    on Gaussian noise; ``blur``: smeared over the frame's motion (exposure = interval),
    its integrated darkness kept."""
    rng = np.random.default_rng(seed)
    D = rng.normal(0, noise, (n, w))
    x = np.arange(w)
    for i in range(n):
        c = x0 + v_px_frame * i
        if blur:  # box smeared over the frame's motion
            lo, hi = c - width / 2 - abs(v_px_frame) / 2, c + width / 2 + abs(v_px_frame) / 2
            D[i] += np.clip(np.minimum(x + 0.5 - lo, hi - (x - 0.5)), 0, 1) * width / (width + abs(v_px_frame))
        else:
            D[i] += np.clip(np.minimum(x + 0.5 - (c - width / 2), (c + width / 2) - (x - 0.5)), 0, 1)
    return D


def slow_and_fast(v_fast=-25.0, seed=12, n=240, w=512, width=12.0):
    """A slow wave (1.5 px/frame) and a fast, motion-blurred one, float32. At -25 px/frame
    the fast one is kept from the difference pass (its speed check reads the kept
    difference diagram and the line differences); at -40 from the plain pass (its speed
    is combined with the frame-to-frame shift in those same diagrams)."""
    rng = np.random.default_rng(seed)
    x = np.arange(w)
    D = rng.normal(0, 0.01, (n, w))
    for i in range(n):
        c = -10.0 + 1.5 * i
        D[i] += np.clip(np.minimum(x + 0.5 - (c - 6.0), (c + 6.0) - (x - 0.5)), 0, 1) * 0.5
        c = w + 10.0 + v_fast * (i - 100)
        lo, hi = c - width / 2 - abs(v_fast) / 2, c + width / 2 + abs(v_fast) / 2
        D[i] += np.clip(np.minimum(x + 0.5 - lo, hi - (x - 0.5)), 0, 1) * width / (width + abs(v_fast))
    return D.astype(np.float32)
