"""Linking segments into tracks: every zone of known motion becomes one track, fast
jumps included; fragments are joined and a bent track is split where it bends."""
import numpy as np

from pipeline.waves import Segment, WaveTrack, link_segments
from pipeline.waves.linking import merge_fragments, split_track, track_centre


def _segment(f, c, width, dt=2e-4, w=300):
    lo, hi = c - width / 2, c + width / 2
    return Segment(f, f * dt, lo if lo > 0 else np.nan, hi if hi < w else np.nan, c, 1.0, width)


def test_zones_of_known_motion_become_one_track_each():
    # six zones (speeds -5.7..3.1 px/frame, widths 4-20 px, partly out of view: NaN
    # edges); the two fast ones cross each other in opposite directions (the
    # constant-velocity prediction tells them apart) while the slow ones, which never
    # cross, are not in view (two zones overlapping at similar speeds are ambiguous); 10 % of frames
    # missed (at most 2 in a row: within max_gap_frames), plus noise segments away from
    # them: each zone's segments are one track, in frame order, none mixed
    rng = np.random.default_rng(0)
    w, n_frames = 300, 200
    zones = [(20.0, 0.3, 8.0, 60, 200), (280.0, -0.3, 12.0, 60, 200), (160.0, 0.0, 6.0, 60, 200),
             (-10.0, 3.1, 20.0, 0, 45), (300.0, -5.7, 10.0, 0, 45), (130.0, -0.1, 4.0, 100, 200)]
    per, owner = [], {}
    for f in range(n_frames):
        segs = []
        for z, (x0, v, width, f0, f1) in enumerate(zones):
            c = x0 + v * f + rng.normal(0, 0.2)
            if not (f0 <= f < f1 and -width < c < w + width) or (f % 10 == 3 and z % 2 == 0):
                continue
            s = _segment(f, c, width)
            owner[id(s)] = z
            segs.append(s)
        if f % 17 == 0:         # a noise spot, away from every zone (else it is a fair catch)
            c = rng.uniform(0, w)
            while any(abs(c - (x0 + v * f)) < 30 for x0, v, *_ in zones):
                c = rng.uniform(0, w)
            segs.append(_segment(f, c, 3.0))
        segs.sort(key=lambda q: q.x_mass)
        per.append(segs)
    tracks = link_segments(per, 150.0)
    by_zone = {}
    for tr in tracks:
        zs = {owner.get(id(s)) for s in tr.segments}
        assert len(zs) == 1, zs                     # no track mixes two zones or noise
        z = zs.pop()
        if z is not None:
            by_zone.setdefault(z, []).append(tr)
            assert np.all(np.diff(tr.frames) > 0)
    assert sorted(by_zone) == list(range(len(zones)))
    assert all(len(v) == 1 for v in by_zone.values())


def test_one_point_track_takes_a_far_jump_of_a_fast_wave():
    # 150 px per frame: the second point is within max_jump_px, then the prediction holds
    per = [[_segment(f, 20.0 + 150.0 * f, 30.0, w=1000)] for f in range(6)]
    tracks = link_segments(per, 500.0)
    assert [len(t.segments) for t in tracks] == [6]
    assert [len(t.segments) for t in link_segments(per, 100.0)] == [1] * 6     # beyond the jump


def test_fragments_with_a_gap_are_joined():
    # a zone at 2 px/frame missed in frames 10-13 (beyond the linker's gap of 2): two
    # fragments the straight line through the first predicts -> one track
    a = WaveTrack(segments=[_segment(f, 10.0 + 2 * f, 8.0) for f in range(10)])
    b = WaveTrack(segments=[_segment(f, 10.0 + 2 * f, 8.0) for f in range(14, 30)])
    far = WaveTrack(segments=[_segment(f, 200.0, 8.0) for f in range(14, 20)])
    out = merge_fragments([a, b, far])
    assert len(out) == 2 and [s.frame for s in out[0].segments] == list(range(10)) + list(range(14, 30))


def test_split_track_cuts_where_the_motion_changes():
    # 15 frames still at x = 50 (a mark), then moving at 4 px/frame: cut at frame 15
    segs = [_segment(f, 50.0 if f < 15 else 50.0 + 4 * (f - 14), 6.0) for f in range(40)]
    parts = split_track(WaveTrack(segments=segs))
    assert [p.segments[0].frame for p in parts] == [0, 15]
    assert split_track(WaveTrack(segments=segs[:5])) is None      # too short to cut


def test_track_centre_of_partly_seen_segments():
    # mid-edges when seen whole; one edge and half the width hint; else the centroid
    s = Segment(0, 0.0, 10.0, 20.0, 14.0, 1.0, 10.0)
    assert track_centre(s, 99.0) == 15.0
    assert track_centre(Segment(0, 0.0, np.nan, 20.0, 17.0, 1.0, 5.0), 8.0) == 16.0
    assert track_centre(Segment(0, 0.0, 10.0, np.nan, 12.0, 1.0, 5.0), 8.0) == 14.0
    assert track_centre(Segment(0, 0.0, np.nan, np.nan, 12.0, 1.0, 5.0), 8.0) == 12.0
