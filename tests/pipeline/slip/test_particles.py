"""Unit slip and profiles from marker particles (pipeline/slip/particles.py).

References: blobs drawn at known positions and moved by a known step; scipy.ndimage's
per-label sums for the blob centroids; marker_profile over every marker for its
geometric pre-selection of the markers the zone reaches.
"""
import numpy as np
from scipy import ndimage

from pipeline.masks import Channel, MaskModel, smooth
from pipeline.measure import ArrayRecording
from pipeline.slip import SlipWindow, detect_particles, particle_step


def _mm(h, w):
    ch = Channel(5.0, 0.0, h - 5.0, 0.0, width=w, height=h)
    C = np.full((h, w), 1000.0, np.float32)
    B = np.full((h, w), 100.0, np.float32)
    return MaskModel(C, B, C.copy(), 0.5, ch, np.ones((h, w), bool))


def test_particle_step_from_blobs():
    h, w = 40, 120
    mm = _mm(h, w)
    yy, xx = np.mgrid[0:h, 0:w]

    def img(offset):
        out = np.full((h, w), 1000.0, np.float32)
        for (x0, y0) in ((20, 12), (50, 25), (80, 18)):
            out[(xx - x0 - offset) ** 2 + (yy - y0) ** 2 <= 9] = 150.0
        return out

    win = SlipWindow(xa=0, xb=w, rows=(0, h), frames_before=[1], frames_after=[9], before=img(0.0), after=img(7.0))
    step, se, tracks = particle_step([win], mm, max_slip_px=30, slope=0.0)
    assert abs(step - 7.0) < 0.1
    assert set(tracks.columns) >= {"track_id", "frame", "x_px", "y_px"}
    assert tracks["track_id"].nunique() == 3


def test_detect_particles_equals_ndimage_sums():
    # reference: scipy.ndimage.sum per label for area and weighted centroids
    h, w = 50, 90
    mm = _mm(h, w)
    rng = np.random.default_rng(2)
    img = np.full((h, w), 1000.0, np.float32) + rng.normal(0, 20, (h, w)).astype(np.float32)
    yy, xx = np.mgrid[0:h, 0:w]
    for (x0, y0, r) in ((20, 12, 3), (50, 25, 2.2), (80, 18, 4), (1, 30, 3), (40, 40, 1.5)):
        img[(xx - x0) ** 2 + (yy - y0) ** 2 <= r * r] = 150.0
    got = detect_particles(img, mm, 0, 0)
    n = (smooth(img, 1.0, 1.0) - 100.0) / 900.0
    lab, nlab = ndimage.label(n < 0.55)
    idx = np.arange(1, nlab + 1)
    wgt = np.clip(0.55 - n, 0, None)
    m = ndimage.sum(wgt, lab, idx)
    cy = ndimage.sum(wgt * yy, lab, idx) / m
    cx = ndimage.sum(wgt * xx, lab, idx) / m
    area = ndimage.sum(np.ones_like(n), lab, idx)
    ref = []
    for k, (ys, xs) in enumerate(ndimage.find_objects(lab)):
        if 3 <= area[k] <= 600 and not (ys.start == 0 or xs.start == 0 or ys.stop == h or xs.stop == w):
            ref.append((cx[k], cy[k]))
    np.testing.assert_allclose(got, np.array(ref), atol=1e-9)
    assert len(got) == 4        # of 5 blobs, the one on the border is left out


def test_marker_preselection_keeps_the_marker_profile():
    # reference: marker_profile over every marker (no geometry) on a synthetic wave with
    # markers; skipping the markers the zone never reaches must not change the output
    from pipeline.masks import build_mask_model
    from pipeline.slip import FrameCache, WaveGeometry, coverage, marker_profile, measure_slip, particles_with_step
    from pipeline.spacetime import stream_spacetime
    from pipeline.synth import SynthConfig, WaveSpec, render
    from pipeline.waves import detect_waves
    cfg = SynthConfig(width=256, height=96, n_frames=90, frame_interval_s=2e-4, seed=7, marker_density=4.0,
                      waves=[WaveSpec("+", 0.05, 40e-6, t_start_s=6e-4)])
    frames, truth = render(cfg)
    rec = ArrayRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s)
    times = np.arange(cfg.n_frames) * cfg.frame_interval_s
    mm = build_mask_model(rec)
    st = stream_spacetime(rec, mm, times, progress=False)
    tracks, _ = detect_waves(st.channel.darkness, times, [(l.name, l.darkness) for l in st.lines])
    g = WaveGeometry.from_track(tracks[0])
    covered = coverage([g], times, frames.shape[2])
    ra, rb = mm.channel.row_range(margin=0)
    cache = FrameCache(rec, mm, ra, rb, gains=st.gain)
    sl = measure_slip(rec, mm, g, times, covered, cache)
    wins = sl.windows
    _, _, tdf = particle_step(wins, mm, 40.0, mm.channel.slope)
    follow = tdf if len(tdf) else particles_with_step(wins, mm, sl.dx_px, mm.channel.slope)
    mid = wins[len(wins) // 2]
    all_markers = marker_profile(cache, mm, follow, mid, times, cfg.pixel_size_m)
    selected = marker_profile(cache, mm, follow, mid, times, cfg.pixel_size_m, geom=g)
    assert len(all_markers) > 0
    assert selected.reset_index(drop=True).equals(all_markers.reset_index(drop=True))
