"""Space–time diagrams: values against hand-made recordings, streaming reads, exact times."""
import numpy as np

from pipeline.masks import build_mask_model
from pipeline.measure import ArrayRecording
from pipeline.spacetime import stream_spacetime


def _strip_recording(n=30, h=40, w=96, top=12, bottom=28, zone=None):
    """Light strip rows top:bottom on a dark background; optional dark zone (frame -> (x0, x1))."""
    rng = np.random.default_rng(0)
    a = np.full((n, h, w), 300.0)
    a[:, top:bottom] = 2300.0
    if zone:
        for i, (x0, x1) in zone.items():
            a[i, top:bottom, x0:x1] = 300.0
    a += rng.normal(0, 20, a.shape)
    return a.clip(0, 4095).astype(np.uint16)


class CountingRecording(ArrayRecording):
    """Records which rows and frames were read (to check the streaming pass)."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.row_reads = []

    def rows(self, r0, r1, frames=None):
        self.row_reads.append((r0, r1, None if frames is None else list(np.asarray(frames))))
        return super().rows(r0, r1, frames)


def test_detached_fraction_and_darkness_of_a_known_zone():
    # a zone covering the whole strip height in columns 40:50 of frames 10..14:
    # exact detached fraction 1 there and 0 elsewhere (compared with the construction)
    frames = _strip_recording(zone={i: (40, 50) for i in range(10, 15)})
    rec = ArrayRecording(frames, 2.8e-6, 1e-3)
    mm = build_mask_model(rec)
    st = stream_spacetime(rec, mm, np.arange(30) * 1e-3, progress=False, workers=1)
    ch = st.channel
    assert ch.detached.shape == (30, 96)
    assert np.all(ch.detached[12, 42:48] > 0.95)
    assert np.all(ch.detached[12, :35] < 0.05) and np.all(ch.detached[5] < 0.05)
    assert abs(float(np.median(ch.darkness[12, 42:48])) - 1.0) < 0.1
    assert abs(float(np.median(ch.darkness[5]))) < 0.1
    # raw intensity along P2 equals the pixel values averaged across the line width
    p2 = st.lines[1]
    assert abs(float(np.median(p2.intensity[5])) - 2300) < 30
    assert abs(float(np.median(p2.intensity[12, 42:48])) - 300) < 30


def test_reads_only_channel_rows_once_and_threads_agree():
    frames = _strip_recording(n=70, h=64, top=20, bottom=36, zone={i: (30, 45) for i in range(20, 30)})
    rec = CountingRecording(frames, 2.8e-6, 1e-3)
    mm = build_mask_model(rec)
    t = np.arange(70) * 1e-3
    st2 = stream_spacetime(rec, mm, t, progress=False, workers=2, chunk_frames=16)
    reads = list(rec.row_reads)
    # every frame exactly once, only a band of rows around the channel
    seen = sorted(f for _, _, fr in reads for f in fr)
    assert seen == list(range(70))
    r0, r1 = reads[0][:2]
    assert r0 >= 10 and r1 <= 46
    st1 = stream_spacetime(rec, mm, t, progress=False, workers=1)
    np.testing.assert_allclose(st1.channel.darkness, st2.channel.darkness, atol=1e-6)
    np.testing.assert_allclose(st1.lines[0].intensity, st2.lines[0].intensity, atol=1e-3)


def test_lines_follow_the_tilt_and_times_pass_through():
    frames = _strip_recording(n=8)
    # shear the strip: 2 px per 96 columns, as a tilted strip
    for x in range(96):
        frames[:, :, x] = np.roll(frames[:, :, x], int(round(2 * x / 95)), axis=1)
    times = np.cumsum(np.r_[0, np.full(7, 1e-3)]) + np.r_[0, 0, 0, 2e-3, 2e-3, 2e-3, 2e-3, 2e-3]  # a gap
    rec = ArrayRecording(frames, 2.8e-6, 1e-3, frame_times_s=times)
    mm = build_mask_model(rec)
    st = stream_spacetime(rec, mm, times, progress=False)
    assert abs(st.lines[1].rows[-1] - st.lines[1].rows[0] - 2.0) < 0.7
    np.testing.assert_array_equal(st.times_s, times)
