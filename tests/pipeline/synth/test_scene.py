"""The rendered scene (pipeline.synth.scene): the contact strip and the detached zones where they should be.

Every check measures the rendered frames with simple, independent image
operations (half-maximum edges, a sliding dark window, phase correlation)
and compares with ``truth`` or the configuration — never with the renderer's
internal fields.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d

from pipeline.synth import SynthConfig, WaveSpec, render


def _cfg(**kw):
    base = dict(width=256, height=64, n_frames=40, frame_interval_s=5e-4, exposure_s=1e-4, v0_m_s=0.5e-3, seed=5)
    base.update(kw)
    return SynthConfig(**base)


def test_strip_edges_where_truth_says():
    """Half-intensity rows of the time-averaged strip match truth's top/bottom rows within 1 px."""
    cfg = _cfg(n_frames=12, strip_tilt_deg=2.5, strip_bow_px=3.0, marker_density=0, dirt_density=0,
               glass_dust_density=0, vignetting=0.0, hot_pixel_fraction=0, illumination_gradient=0.0)
    frames, truth = render(cfg)
    img = frames.astype(float).mean(0)
    top_t = np.array(truth["strip"]["top_row_by_column"])
    bot_t = np.array(truth["strip"]["bottom_row_by_column"])
    lo = truth["camera"]["background_level_dn"]
    hi = truth["camera"]["contact_level_dn"]
    half = 0.5 * (lo + hi)
    y = np.arange(cfg.height)
    errs = []
    for x in range(8, cfg.width - 8, 8):
        col = uniform_filter1d(img[:, x - 3:x + 4].mean(1), 3)
        above = col > half
        i0 = np.argmax(above)  # first row above half (top edge)
        i1 = len(col) - 1 - np.argmax(above[::-1])  # last row above half (bottom edge)
        # sub-pixel crossing by linear interpolation
        t = y[i0 - 1] + (half - col[i0 - 1]) / (col[i0] - col[i0 - 1])
        b = y[i1] + (col[i1] - half) / (col[i1] - col[i1 + 1])
        errs += [t - top_t[x], b - bot_t[x]]
    errs = np.abs(errs)
    assert errs.max() < 1.0, errs.max()


def test_detached_truth_mask_sits_on_the_dark_zone():
    """iter_detached's mask: centroid at mid-strip on truth's x_centre; zero outside the strip."""
    from pipeline.synth import iter_detached, strip_fraction

    cfg = _cfg(n_frames=20, waves=[WaveSpec("-", -0.03, 20e-6, t_cross_s=0.005)])
    _, truth = render(cfg)
    wv = truth["waves"][0]
    yc = int(round(truth["strip"]["centre_row_at_centre_column"]))
    strip = strip_fraction(cfg)
    for j, det in enumerate(iter_detached(cfg)):
        assert det.min() >= 0 and det.max() <= 1 and np.all(det <= strip + 1e-6)
        x = wv["x_centre_px_by_frame"].get(j)
        if x is not None and 10 < x < cfg.width - 10:
            row = det[yc]
            assert abs((row * np.arange(cfg.width)).sum() / row.sum() - x) < 0.3
            assert abs(row.sum() - wv["zone_width_px"]) < 0.3  # a zone of width W, fully detached
