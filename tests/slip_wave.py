"""A rendered '+' wave of known unit slip, measured up to its geometry (shared by the slip tests).

Rendered by :mod:`pipeline.synth` (its truth: the unit slip it imposed), then the
mask model, the space-time pass and the wave detection of the pipeline, once per
test session.
"""
from functools import lru_cache

import numpy as np

from pipeline.measure import ArrayRecording


class CountingRecording(ArrayRecording):
    """An ArrayRecording that records the frames read through ``rows`` (in ``asked``)."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.asked = []

    def rows(self, r0, r1, frames=None):
        self.asked.extend([] if frames is None else [int(f) for f in frames])
        return super().rows(r0, r1, frames)


@lru_cache(maxsize=1)
def rendered_wave() -> dict:
    """cfg, truth, frames, rec (a CountingRecording), times, mm, gains, geometry g, covered."""
    from pipeline.masks import build_mask_model
    from pipeline.slip import WaveGeometry, coverage
    from pipeline.spacetime import stream_spacetime
    from pipeline.synth import SynthConfig, WaveSpec, render
    from pipeline.waves import detect_waves

    cfg = SynthConfig(width=512, height=64, n_frames=90, frame_interval_s=2e-4, seed=5,
                      waves=[WaveSpec("+", 0.08, 40e-6, t_start_s=6e-4)])
    frames, truth = render(cfg)
    rec = CountingRecording(frames, cfg.pixel_size_m, cfg.frame_interval_s)
    times = np.arange(cfg.n_frames) * cfg.frame_interval_s
    mm = build_mask_model(rec)
    st = stream_spacetime(rec, mm, times, progress=False)
    tracks, _ = detect_waves(st.channel.darkness, times, [(l.name, l.darkness) for l in st.lines])
    g = WaveGeometry.from_track(tracks[0])
    return dict(cfg=cfg, truth=truth, frames=frames, rec=rec, times=times, mm=mm, gains=st.gain, g=g,
                covered=coverage([g], times, frames.shape[2]))
